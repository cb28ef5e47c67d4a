"""Range-and-bearing messages: the fast paths of ``sensing.messages`` (walls and robots tested in
blocks without branches, in large swarms) decide exactly what testing each wall and robot in turn
does. Checked three ways: the block tests against the one-by-one tests on random and
boundary-exact inputs; and whole message passes, small and large (the large one takes the block
paths), on constructed scenes with occluders on and just off the lines between robots and a wall
corner, against a plain-Python reference of the rule (the same floating-point expressions)."""
import math

import numpy as np
import pytest

from endocrine.sim import engine as E
from endocrine.sim.engine import geometry as G
from endocrine.sim.engine import sensing
from endocrine.sim.runner import Simulation
from test_sim import box_scenario, controller

EMIT = 'model m host foraging_areas\nemit x = 1\n'
R_BODY = 0.085


def _robots_clear_reference(nb_x, nb_y, nb_d2, m, a, ex, ey, d2, r2):
    """The occlusion rule one robot at a time, as plain Python."""
    reach = (math.sqrt(d2) + math.sqrt(r2)) ** 2
    for b in range(m):
        if b == a or nb_d2[b] >= reach:
            continue
        kx, ky = nb_x[b], nb_y[b]
        cr = kx * ey - ky * ex
        if cr * cr >= r2 * d2:
            continue
        dot = kx * ex + ky * ey
        if dot <= 0.0:
            if nb_d2[b] < r2:
                return False
        elif dot >= d2:
            fx, fy = kx - ex, ky - ey
            if fx * fx + fy * fy < r2:
                return False
        else:
            return False
    return True


def test_robot_blocks_decide_as_one_by_one():
    rng = np.random.default_rng(3)
    r2 = R_BODY * R_BODY
    checked = blocked = 0
    for trial in range(3000):
        m = int(rng.integers(16, 70))
        # neighbours clustered about the segment so that many lie near its edges and ends
        t = rng.uniform(-0.2, 1.2, m)
        ex, ey = rng.uniform(-3, 3, 2)
        off = rng.normal(0, 0.1, m) * rng.choice([1.0, 10.0, 30.0])
        L = math.hypot(ex, ey) or 1.0
        nb_x = t * ex - off * ey / L
        nb_y = t * ey + off * ex / L
        a = int(rng.integers(0, m))
        nb_x[a], nb_y[a] = ex, ey
        if trial % 3 == 0:          # exact boundary values: on the line, at an end, at a radius
            k = int(rng.integers(0, m))
            nb_x[k], nb_y[k] = [(0.0, 0.0), (ex, ey), (R_BODY, 0.0), (ex + R_BODY, ey), (ex / 2, ey / 2)][trial % 5]
        nb_d2 = nb_x * nb_x + nb_y * nb_y
        d2 = nb_d2[a]
        want = _robots_clear_reference(nb_x, nb_y, nb_d2, m, a, ex, ey, d2, r2)
        assert sensing._robots_clear(nb_x, nb_y, nb_d2, m, a, ex, ey, d2, r2) == want
        assert sensing._robots_clear_blocks(nb_x, nb_y, nb_d2, m, a, ex, ey, d2, r2) == want, trial
        checked += 1
        blocked += not want
    assert 0.1 * checked < blocked < 0.9 * checked        # both answers were exercised


def test_wall_blocks_decide_as_clear_boxed():
    rng = np.random.default_rng(4)
    crossed = 0
    for trial in range(2000):
        nw = int(rng.integers(1, 60))
        walls = rng.uniform(0, 4, (nw, 4))
        if trial % 4 == 0:          # walls sharing an end with the segment, or along its line
            walls[0] = [1.0, 1.0, 2.0, 3.0]
            walls[-1] = [0.5, 0.5, 3.5, 3.5]
        wall_on = rng.random(nw) < 0.8
        wbox = np.stack([np.minimum(walls[:, 0], walls[:, 2]), np.minimum(walls[:, 1], walls[:, 3]),
                         np.maximum(walls[:, 0], walls[:, 2]), np.maximum(walls[:, 1], walls[:, 3])], axis=1)
        los = np.flatnonzero(rng.random(nw) < 0.9).astype(np.int64)
        lw = sensing._los_walls_of(walls, wall_on, los)
        for _ in range(5):
            ax, ay, bx, by = rng.uniform(0, 4, 4)
            if trial % 4 == 0:
                ax, ay, bx, by = 1.0, 1.0, 3.0, 3.0
            want = G.clear_boxed(walls, wall_on, wbox, los, ax, ay, bx, by)
            assert sensing._walls_clear_blocks(lw, ax, ay, bx, by) == want, trial
            crossed += not want
    assert crossed > 100


def _reference_messages(sim, R):
    """{receiver: sorted (sender, distance, bearing)}: every active robot in range (``rab``) with
    no wall crossing the segment (geometry.clear_boxed, uncompiled) and, when robots occlude, no
    third robot in the receiver's range with its body on it (the one-robot-at-a-time rule)."""
    S, W = sim.S, sim.W
    rab2 = sim.settings.rab ** 2
    r2 = sim.settings.radius ** 2
    occlude = bool(sim.settings.rab_robots)
    act = [i for i in range(len(R.x)) if R.active[i]]
    out = {}
    for i in act:
        xi, yi = float(R.x[i]), float(R.y[i])
        nb = []
        for j in act:
            if j != i:
                ex, ey = float(R.x[j]) - xi, float(R.y[j]) - yi
                if ex * ex + ey * ey <= rab2:
                    nb.append((j, ex, ey, ex * ex + ey * ey))
        nx_, ny_, nd2 = [e[1] for e in nb], [e[2] for e in nb], [e[3] for e in nb]
        got = []
        for a, (j, ex, ey, d2) in enumerate(nb):
            seen = G.clear_boxed(W.walls, R.wall_on, W.wall_box, W.los_walls, xi, yi, float(R.x[j]), float(R.y[j]))
            if seen and occlude:
                seen = _robots_clear_reference(nx_, ny_, nd2, len(nb), a, ex, ey, d2, r2)
            if seen:
                b = math.atan2(ey, ex) - float(R.th[i])
                while b > math.pi:
                    b -= 2 * math.pi
                while b <= -math.pi:
                    b += 2 * math.pi
                got.append((j, math.sqrt(d2) * 100.0, b))
        out[i] = sorted(got)
    return out


def _engine_messages(R):
    return {i: sorted((int(R.msg_src[k]), float(R.msg_dist[k]), float(R.msg_bear[k]))
                      for k in range(R.msg_off[i], R.msg_off[i + 1])) for i in range(len(R.x)) if R.active[i]}


def _scene(tmp_path, n, walls, occluded=True):
    sc = box_scenario(robots={"count": n, "start": [0.1, 0.1, 2.9, 2.9]},
                      sensors={"rab": 5.0, "rab_occluded_by_robots": occluded}, walls=walls)
    sim = Simulation(controller(EMIT, tmp_path), sc)
    R, _, _ = sim._replicate_arrays(0, 0)
    return sim, R


# a wall corner (an L) and a comb of 16 short walls, so that the large scene has line-of-sight
# walls enough for the wall blocks
CORNER = [{"points": [[1.0, 2.0], [1.4, 2.0], [1.4, 2.4]]}]
COMB = [{"points": [[0.2 + 0.16 * k, 0.75], [0.2 + 0.16 * k, 0.95]]} for k in range(16)]


@pytest.mark.parametrize("n", [8, 48])
def test_messages_on_a_constructed_scene_match_the_reference(tmp_path, n):
    sim, R = _scene(tmp_path, n, CORNER + COMB)
    assert len(sim.W.los_walls) >= sensing.BLOCK
    rng = np.random.default_rng(n)
    R.x[:] = rng.uniform(0.2, 2.8, n)
    R.y[:] = rng.uniform(0.2, 1.45, n)       # the others below the scene, about the comb
    R.th[:] = rng.uniform(-math.pi, math.pi, n)
    # 0 and 1 are 2.4 m apart on open floor, 2 sits on the line between them and 3 just off it (its
    # body clears the line by 1 mm); 4 sees 5 past the corner's vertex (1.4, 2.0) by 1 cm, or not
    # (the segment crosses the corner's second leg 1 cm above the vertex); 6 and 7 out of the way
    R.x[:8] = [0.3, 2.7, 1.5, 2.1, 1.0, 1.8, 2.8, 0.2]
    R.y[:8] = [2.7, 2.7, 2.7, 2.7 + R_BODY + 0.001, 1.6, 2.38, 0.3, 0.3]
    for t, (dy, blocks, y5, seen5) in enumerate([(0.0, True, 2.38, True), (0.09, False, 2.42, False),
                                                 (0.08, True, 2.4, None)]):
        R.y[2] = 2.7 + dy                  # on the line, off it by more than a radius, by less
        R.y[5] = y5                        # below the vertex, above it, through it
        E.sense(sim.W, sim.S, R, t, True)
        got, want = _engine_messages(R), _reference_messages(sim, R)
        assert got == want
        heard = {i: {s for s, _, _ in m} for i, m in got.items()}
        assert (1 in heard[0]) == (not blocks) and 2 in heard[0]       # 3 does not block it
        if seen5 is not None:
            assert (5 in heard[4]) == seen5
        if n > 30:
            # the block paths ran: every robot is in range (5 m in a 3 m box) of every other
            assert n - 1 >= sensing.BLOCKS_FROM and len(sim.W.los_walls) >= sensing.BLOCK


def test_messages_of_a_large_swarm_without_occlusion_match_the_reference(tmp_path):
    sim, R = _scene(tmp_path, 40, CORNER + COMB, occluded=False)
    rng = np.random.default_rng(11)
    R.x[:] = rng.uniform(0.2, 2.8, 40)
    R.y[:] = rng.uniform(0.2, 2.8, 40)
    E.sense(sim.W, sim.S, R, 0, True)
    assert _engine_messages(R) == _reference_messages(sim, R)
