"""Chapter 3's designed dynamics in single robots (issue 24 item 2; docs/fidelity.md, Chapter 3).

methods.md, 3.2.1: "each member of the swarm builds up hormone values in the cell facing the
highest concentration of robots. On deployment this caused the robots to turn away from the
cluster and disperse (this is exhibited in robot 1 and 3 in figure 3.2)"; "The cell with the
highest hormone value activating the respective cell's wheel while the other wheel remains
stationary". Avoidance is switched off here (avoid_range 1 cm), so whatever turns the robots
is their hormones."""
import math

import numpy as np
import pytest

import endocrine
from endocrine.sim.runner import Simulation
from conftest import ROOT
from test_sim_behaviour import placed, scene

QUIET = {"avoid_range": 0.01, "contact_range": 0.01, "rab": 5.0}


def run(model, where, n, ticks, params=None):
    ctl = endocrine.compile_model(ROOT / model, params=params or {})
    sc = scene(robots={"count": n, "start": [1, 1, 9, 9]}, sensors=QUIET, ticks=ticks)
    sim = placed(Simulation(ctl, sc), where)
    r = sim.run_replicate(0, 0, trace_ids=range(n), path_every=1)
    cols = sim.trace_columns()
    return r, (lambda name: r.trace[:, :, cols.index(name)])


def pair(R):
    """Robot 0 at (5, 5) and robot 1 a metre to its right, (6, 5), both heading north."""
    R.x[0], R.y[0], R.th[0] = 5.0, 5.0, math.pi / 2
    R.x[1], R.y[1], R.th[1] = 6.0, 5.0, math.pi / 2


@pytest.mark.parametrize("model", ["models/ch3/fixed_d.endo", "models/ch3/system1.endo"])
def test_the_cell_facing_a_neighbour_builds_up_and_the_robot_turns_away(model):
    r, col = run(model, pair, 2, 120)
    hl, hr = col("H_L"), col("H_R")
    # robot 0 has its neighbour on the right, robot 1 on the left: the facing cell is higher
    assert (hr[3:20, 0] > hl[3:20, 0] + 1).all() and (hl[3:20, 1] > hr[3:20, 1] + 1).all()
    # the higher cell drives its wheel, the other stands: robot 0 turns left (west), robot 1 right
    lw, rw = col("output:left_wheel"), col("output:right_wheel")
    assert (rw[3:20, 0] == 1).all() and (lw[3:20, 0] == 0).all()
    # once turned, the neighbour is behind it and the two cells take turns (the bearing flips
    # between left and right): the robot wiggles on, away from the other
    P = r.paths
    dx, dy = P[119, 0, 0] - P[30, 0, 0], P[119, 0, 1] - P[30, 0, 1]
    assert dx < -0.3 and abs(dy) < abs(dx) / 2                 # heading west, away from robot 1
    d = lambda k: math.hypot(P[k, 0, 0] - P[k, 1, 0], P[k, 0, 1] - P[k, 1, 1])
    assert d(119) > d(0) + 1.0                                 # they have moved apart


def test_read_literally_the_pair_never_steers():
    """The literal reading (ties do not stimulate; spec Decision): both cells of both robots sit
    at the settling point alpha / (1 - lambda) and the robots drive on side by side."""
    r, col = run("models/ch3/fixed_d.endo", pair, 2, 120, {"ties_stimulate": False})
    assert np.allclose(col("H_L")[-1], 2 / 0.06, atol=0.05) and (col("H_L") == col("H_R")).all()
    P = r.paths
    assert abs(math.hypot(P[119, 0, 0] - P[119, 1, 0], P[119, 0, 1] - P[119, 1, 1]) - 1.0) < 0.01


def ring(R):
    """Eight robots on a 40 cm ring in an empty 10 m box, each heading along the ring
    (tangentially): driving straight alone would not take them away from the centre."""
    for i in range(8):
        a = 2 * math.pi * i / 8
        R.x[i], R.y[i], R.th[i] = 5 + 0.4 * math.cos(a), 5 + 0.4 * math.sin(a), a + math.pi / 2


def outward(P, k0, k1):
    """Mean cosine between each robot's motion from tick k0 to k1 and the direction away from
    the swarm's centre at k0."""
    cx, cy = P[k0, :, 0].mean(), P[k0, :, 1].mean()
    c = []
    for i in range(P.shape[1]):
        mx, my = P[k1, i, 0] - P[k0, i, 0], P[k1, i, 1] - P[k0, i, 1]
        ox, oy = P[k0, i, 0] - cx, P[k0, i, 1] - cy
        c.append((mx * ox + my * oy) / (math.hypot(mx, my) * math.hypot(ox, oy) + 1e-12))
    return float(np.mean(c))


def test_a_deployed_cluster_turns_outwards_and_disperses_through_its_hormones():
    r, _ = run("models/ch3/system1.endo", ring, 8, 200)
    lit, _ = run("models/ch3/system1.endo", ring, 8, 200, {"ties_stimulate": False})
    spread = lambda P, k: np.mean([math.hypot(P[k, i, 0] - P[k, j, 0], P[k, i, 1] - P[k, j, 1])
                                   for i in range(8) for j in range(i)])
    # steered by the hormones the robots leave the centre; driving straight along the ring they
    # do not, at first (tangent lines leave a circle slowly)
    assert outward(r.paths, 0, 60) > 0.6 > outward(lit.paths, 0, 60) + 0.2
    assert spread(r.paths, 199) > spread(r.paths, 0) + 1.0
    # (robots turning on one wheel cover ground at half speed: over 20 s the straight tangents
    # of the literal reading spread the ring as far; docs/fidelity.md, Chapter 3)


def test_an_initial_value_set_by_a_parameter_follows_the_runs_parameter_vector():
    """Experiments, sweeps, readings and the GA run a compiled controller with a parameter
    vector: a hormone whose `init` is a parameter (the cells_start_settled reading) must start
    at the run's value, not the compiled default (it once did not: the reading ran the default)."""
    ctl = endocrine.compile_model(ROOT / "models/ch3/fixed_d.endo", params={"ties_stimulate": False})
    sim = Simulation(ctl, scene(robots={"count": 1, "start": [4, 4, 6, 6]}, sensors=QUIET, ticks=5))
    col = sim.trace_columns().index("H_L")
    first = lambda P: sim.run_replicate(0, 0, trace_ids=[0], P=P).trace[0, 0, col]
    assert first(None) == pytest.approx(2.0)                        # alpha + lambda * 0
    assert first(ctl.param_vector_for({"H_init": 30.0})) == pytest.approx(2 + 0.94 * 30)
