"""The simulator: geometry, collisions, energy, metrics, events, determinism, bad input."""
import json
import math
from pathlib import Path

import numpy as np
import pytest

import endocrine
from endocrine.sim import engine as E
from endocrine.sim.runner import Simulation
from endocrine.sim.scenario import Scenario, ScenarioError, load, scaled
from conftest import ROOT, run_cli, stable_model

IDLE = """model idle "stand still" host foraging
states { rest: idle }
initial rest
"""
WALKER = """model walker "random walk forever" host foraging
states { search: random_walk }
initial search
"""



def controller(text, tmp_path, name="m.endo"):
    return endocrine.compile_model(stable_model(text, name))


def box_scenario(**over) -> Scenario:
    data = {"name": "box", "ticks": 500, "sample_every": 50, "boundary": {"rect": [0, 0, 3, 3]},
            "regions": [{"name": "nest", "kind": "nest", "rect": [0, 0, 3, 0.6]}],
            "robots": {"count": 30, "start": [0.1, 0.1, 2.9, 2.9]}, "sensors": {"rab": 0.0}}
    data.update(over)
    return Scenario.model_validate(data)


# ---- geometry ----------------------------------------------------------------------------
def test_line_of_sight_blocked_by_a_wall(tmp_path):
    sc = box_scenario(walls=[{"name": "w", "points": [[1.5, 0.5], [1.5, 2.5]]}], robots={"count": 2, "start": [0.1, 0.1, 2.9, 2.9]})
    sim = Simulation(controller(IDLE, tmp_path), sc)
    R, _, _ = sim._replicate_arrays(0, 0)
    assert not E.clear_boxed(sim.W.walls, R.wall_on, sim.W.wall_box, sim.W.los_walls, 1.0, 1.5, 2.0, 1.5)      # through the wall
    assert E.clear_boxed(sim.W.walls, R.wall_on, sim.W.wall_box, sim.W.los_walls, 1.0, 1.5, 1.4, 1.5)          # short of it
    assert E.clear_boxed(sim.W.walls, R.wall_on, sim.W.wall_box, sim.W.los_walls, 1.0, 2.7, 2.0, 2.7)          # above its end
    R.wall_on[-1] = False
    assert E.clear_boxed(sim.W.walls, R.wall_on, sim.W.wall_box, sim.W.los_walls, 1.0, 1.5, 2.0, 1.5)          # removed


def test_message_bearing_sign_and_distance(tmp_path):
    text = 'model m host foraging_areas\nemit x = 1\nlet n = count(m in received)\n'
    sc = box_scenario(robots={"count": 3, "start": [0.1, 0.1, 2.9, 2.9]}, sensors={"rab": 5.0},
                      regions=[{"name": "nest", "kind": "nest", "rect": [0, 0, 3, 0.6]},
                               {"name": "a", "kind": "area", "rect": [0, 2, 3, 3], "floor": "wood"}])
    sim = Simulation(controller(text, tmp_path), sc)
    R, _, _ = sim._replicate_arrays(0, 0)
    R.x[:3] = [1.0, 1.0, 2.0]
    R.y[:3] = [1.0, 2.0, 1.0]
    R.th[:3] = [0.0, 0.0, 0.0]                # robot 0 faces +x
    E.sense(sim.W, sim.S, R, 0, True)
    got = {int(R.msg_src[j]): (R.msg_dist[j], R.msg_bear[j]) for j in range(R.msg_off[0], R.msg_off[1])}
    assert got[1][0] == pytest.approx(100.0) and got[1][1] == pytest.approx(math.pi / 2)    # to the left: +
    assert got[2][0] == pytest.approx(100.0) and got[2][1] == pytest.approx(0.0)
    R.y[1] = 0.0
    E.sense(sim.W, sim.S, R, 1, True)
    got = {int(R.msg_src[j]): R.msg_bear[j] for j in range(R.msg_off[0], R.msg_off[1])}
    assert got[1] == pytest.approx(-math.pi / 2)                                            # to the right: -


def test_rab_blocked_by_walls(tmp_path):
    text = 'model m host foraging_areas\nemit x = 1\n'
    sc = box_scenario(robots={"count": 2, "start": [0.1, 0.1, 2.9, 2.9]}, sensors={"rab": 5.0},
                      walls=[{"name": "w", "points": [[1.5, 0.0], [1.5, 3.0]]}])
    sim = Simulation(controller(text, tmp_path), sc)
    R, _, _ = sim._replicate_arrays(0, 0)
    R.x[:2], R.y[:2] = [1.0, 2.0], [1.0, 1.0]
    E.sense(sim.W, sim.S, R, 0, True)
    assert R.msg_off[2] == 0


@pytest.mark.parametrize("occluded", [True, False])
def test_rab_blocked_by_robots(tmp_path, occluded):
    # three robots in a row, 1 m apart: the middle one's body is on the line between the outer
    # two, which hear each other only when robots do not occlude (sensors.rab_occluded_by_robots)
    text = 'model m host foraging_areas\nemit x = 1\n'
    sc = box_scenario(robots={"count": 4, "start": [0.1, 0.1, 2.9, 2.9]},
                      sensors={"rab": 5.0, "rab_occluded_by_robots": occluded})
    sim = Simulation(controller(text, tmp_path), sc)
    assert sim.settings.rab_robots == int(occluded)
    R, _, _ = sim._replicate_arrays(0, 0)
    R.x[:4], R.y[:4] = [0.5, 1.5, 2.5, 1.5], [1.5, 1.5, 1.5, 2.5]
    heard = lambda R: [sorted(int(R.msg_src[k]) for k in range(R.msg_off[i], R.msg_off[i + 1])) for i in range(4)]
    E.sense(sim.W, sim.S, R, 0, True)
    if occluded:
        assert heard(R) == [[1, 3], [0, 2, 3], [1, 3], [0, 1, 2]]     # 0 and 2 hear 1 and 3, not each other
    else:
        assert heard(R) == [[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]]
    # the same from both ends without the n x n table of lines of sight
    R2 = R._replace(los_pair=np.zeros((0, 0), np.uint8))
    E.sense(sim.W, sim.S, R2, 1, True)
    assert heard(R2) == heard(R)
    # moved off the line by more than its radius (0.085 m), the middle robot blocks nothing;
    # by less, it still does
    R.y[1] = 1.5 + 0.09
    E.sense(sim.W, sim.S, R, 2, True)
    assert 2 in heard(R)[0]
    R.y[1] = 1.5 + 0.08
    E.sense(sim.W, sim.S, R, 3, True)
    assert (2 in heard(R)[0]) == (not occluded)
    # a robot beyond the sender, or behind the receiver, blocks nothing
    R.x[:4], R.y[:4] = [0.5, 1.5, 2.5, 0.2], [1.5, 1.5, 1.5, 1.5]
    E.sense(sim.W, sim.S, R, 4, True)
    h = heard(R)
    assert 1 in h[0] and 0 in h[1] and 0 in h[3] and 1 in h[2]
    assert (2 in h[0]) == (3 in h[1]) == (1 in h[3]) == (not occluded)     # one robot between them



def _messages(R):
    return [sorted((int(R.msg_src[k]), R.msg_dist[k], R.msg_bear[k]) for k in range(R.msg_off[i], R.msg_off[i + 1]))
            for i in range(len(R.x))]


def test_shared_line_of_sight_gives_the_messages_of_testing_both_ways(tmp_path):
    # robots scattered among walls, so that many pairs are blocked: the messages found with the
    # n x n table of lines of sight (each pair tested once) are those found testing every pair
    # from both ends (the table left out, as for swarms too large for it)
    text = 'model m host foraging_areas\nemit x = 1\n'
    walls = [{"points": [[0.8, 0.4], [0.8, 2.0]]}, {"points": [[1.6, 1.0], [2.6, 1.0]]},
             {"points": [[1.2, 2.4], [2.4, 2.6]]}]
    sc = box_scenario(robots={"count": 25, "start": [0.1, 0.1, 2.9, 2.9]}, sensors={"rab": 2.0}, walls=walls)
    sim = Simulation(controller(text, tmp_path), sc)
    for k in range(3):
        R, _, _ = sim._replicate_arrays(k, 5)
        assert R.los_pair.shape == (25, 25)
        E.sense(sim.W, sim.S, R, 0, True)
        shared = _messages(R)
        R2 = R._replace(los_pair=np.zeros((0, 0), np.uint8))
        E.sense(sim.W, sim.S, R2, 0, True)
        both = _messages(R2)
        assert shared == both
        heard = sum(len(m) for m in shared)
        assert 0 < heard < 25 * 24            # some pairs hear each other, some are blocked


def test_line_of_sight_skips_a_convex_boundary_only(tmp_path):
    sim = Simulation(controller(IDLE, tmp_path), box_scenario(walls=[{"points": [[1.0, 1.0], [2.0, 1.0]]}]))
    assert list(sim.W.wall_group[sim.W.los_walls]) == [-1]           # the rectangle's four edges are skipped
    notch = {"polygon": [[0, 0], [3, 0], [3, 3], [1.5, 1.5], [0, 3]]}   # a notch: not convex
    sim = Simulation(controller(IDLE, tmp_path), box_scenario(boundary=notch, regions=[], robots={
        "count": 2, "start": [0.2, 0.2, 2.8, 1.0]}))
    assert len(sim.W.los_walls) == len(sim.W.walls) == 5
    R, _, _ = sim._replicate_arrays(0, 0)
    from endocrine.sim.engine.core import clear_boxed as _clear_boxed
    W = sim.W
    assert not _clear_boxed(W.walls, R.wall_on, W.wall_box, W.los_walls, 0.5, 2.2, 2.5, 2.2)   # across the notch
    assert _clear_boxed(W.walls, R.wall_on, W.wall_box, W.los_walls, 0.5, 0.5, 2.5, 0.5)       # below it


# ---- collisions --------------------------------------------------------------------------
@pytest.mark.slow
def test_bodies_never_overlap(tmp_path):
    # proximity 2 cm: avoidance nearly off, so bodies bump all the time and only the
    # collision rule keeps them apart
    sc = box_scenario(ticks=3000, boundary={"rect": [0, 0, 4, 4]}, robots={"count": 40, "start": [0.1, 0.1, 3.9, 3.9]},
                      sensors={"rab": 0.0, "avoid_range": 0.02, "contact_range": 0.02})
    sim = Simulation(controller(WALKER, tmp_path), sc)
    r = sim.run_replicate(0, 3, path_every=1)
    P = r.paths[:3000]
    rad = sc.robots.radius
    d = np.hypot(P[:, :, None, 0] - P[:, None, :, 0], P[:, :, None, 1] - P[:, None, :, 1])
    d[:, np.arange(40), np.arange(40)] = np.inf
    assert d.min() >= 2 * rad - 1e-9
    assert P[:, :, 0].min() >= rad - 1e-9 and P[:, :, 0].max() <= 4 - rad + 1e-9
    assert P[:, :, 1].min() >= rad - 1e-9 and P[:, :, 1].max() <= 4 - rad + 1e-9
    moved = np.hypot(np.diff(P[:, :, 0], axis=0), np.diff(P[:, :, 1], axis=0))
    assert moved.sum() > 40 * 3000 * 0.01 * 0.1          # they really move (10% of the ticks at least)
    assert (d.min(axis=(1, 2)) < 2 * rad + 0.011).mean() > 0.25  # and some pair is in contact in over a quarter of ticks


# ---- energy ------------------------------------------------------------------------------
@pytest.mark.slow
def test_energy_of_standing_still(tmp_path):
    """Idle robots outside the nest stand still from the first tick (in the nest they would
    first drive on, away from its entrance)."""
    ctl = controller(IDLE, tmp_path)
    sim = Simulation(ctl, box_scenario(ticks=400, robots={"count": 5, "start": [0.1, 1.0, 2.9, 2.9]}))
    r = sim.run_replicate(0, 0)
    assert r.energy == pytest.approx(5 * 400 * 0.1 * 1.0)          # 1 unit per second each (table)
    sim = Simulation(ctl, box_scenario(ticks=400, robots={"count": 5, "start": [0.1, 1.0, 2.9, 2.9]},
                                       energy={"model": "polynomial"}))
    r = sim.run_replicate(0, 0)
    assert r.energy == pytest.approx(5 * 400 * 0.1 * 2 * 0.05)      # P(0) = 0.05 W per wheel


@pytest.mark.slow
def test_energy_of_driving(tmp_path):
    """A lone robot in a big empty arena drives straight: 8 units per second (table)."""
    sc = box_scenario(ticks=100, boundary={"rect": [0, 0, 40, 40]}, robots={"count": 1, "start": [19, 19, 21, 21]},
                      random_walk={"turn_probability": 0.0})
    r = Simulation(controller(WALKER, tmp_path), sc).run_replicate(0, 0)
    assert r.energy == pytest.approx(100 * 0.1 * 8.0)


# ---- metrics -----------------------------------------------------------------------------
def test_mapped_points_fifteen_cm_rule(tmp_path):
    sim = Simulation(controller(IDLE, tmp_path), box_scenario())
    R, _, _ = sim._replicate_arrays(0, 0)
    R2 = R._replace(map_x=np.zeros(100), map_y=np.zeros(100), map_next=np.zeros(100, np.int64))

    def rec(x, y):
        return E.record_point(sim.S, sim.W.bbox[0], sim.W.bbox[1], R2.map_head, R2.map_next, R2.map_x, R2.map_y,
                              R2.counters, x, y)
    assert rec(1.0, 1.0)
    assert not rec(1.1, 1.0)      # 10 cm from a counted point
    assert not rec(1.0, 1.149)
    assert rec(1.2, 1.0)          # 20 cm from the first
    assert rec(2.0, 2.0)
    assert R2.counters[E.CT_NMAP] == 3


def test_two_robots_never_carry_one_item():
    """Robots act in turn: two that reach one item in the same tick do not both take it (before
    2026-12-25 both did, and replicates 1 and 2 of seed 1 delivered 101 of the octagon's 100 items)."""
    from endocrine._resources import models_dir
    from endocrine.lab.experiment import _simulation
    from endocrine.sim.engine import data as D
    from endocrine.sim.runner import runner_module
    sim = _simulation(str(models_dir() / "ch4/timer.endo"), "ch4/octagon", 20, 15000)
    kernel = runner_module(sim.ctl)
    races = 0
    for rep in (1, 2):
        R, st, _ = sim._replicate_arrays(rep, 1)
        A = sim.loop_args(st)
        for t in range(15000):
            before = int((R.item_state == D.ITEM_FREE).sum())
            wanted = np.count_nonzero((R.vis_item >= 0) & (R.carry < 0))
            if E.run(kernel, sim.W, sim.S, R, A, t, t + 1) < t + 1:
                break
            held = R.carry[R.carry >= 0]
            assert len(held) == len(set(held.tolist())), f"replicate {rep}, tick {t}: an item carried twice"
            assert (R.item_state == D.ITEM_CARRIED).sum() == len(held)
            races += wanted > 1 and before > int((R.item_state == D.ITEM_FREE).sum())
        assert R.counters[D.CT_DELIVERED] == (R.item_state == D.ITEM_DELIVERED).sum() <= 100
    assert races > 0


@pytest.mark.slow
def test_energy_efficiency_definition(tmp_path):
    ctl = controller(IDLE, tmp_path)
    sc = box_scenario(ticks=100, sample_every=100, items={"count": 10, "place": [[0.2, 1.0, 2.8, 2.8]]},
                      robots={"count": 2, "start": [0.1, 0.65, 2.9, 0.95]})     # outside the nest: no settling
    r = Simulation(ctl, sc).run_replicate(0, 0)
    e_c = 2 * 100 * 0.1
    assert r.samples[-1][E.METRICS.index("energy_efficiency")] == pytest.approx((0 - e_c) / (10 * 2000))


# ---- events ------------------------------------------------------------------------------
def test_wall_removal_and_floor_swap_at_their_tick():
    ctl = endocrine.compile_model(ROOT / "models/ch4/sleep.endo")
    sim = Simulation(ctl, load("ch4/octagon_dynamic"))
    R, _, _ = sim._replicate_arrays(0, 0)
    divider = [k for k, g in enumerate(sim.W.wall_group) if g == sim.wall_groups["divider"]]
    for t in range(4998, 5002):
        E.apply_events(sim.W, sim.S, R, t, sim.events, sim.start_rect)
        assert R.wall_on[divider].all() == (t < 5000)
    ctl5 = endocrine.compile_model(ROOT / "models/ch5/hibas.endo")
    sim = Simulation(ctl5, load("ch5/two_area_swap"))
    R, _, _ = sim._replicate_arrays(0, 0)
    before = R.area_floor.copy()
    E.apply_events(sim.W, sim.S, R, 999, sim.events, sim.start_rect)
    assert (R.area_floor == before).all()
    E.apply_events(sim.W, sim.S, R, 1000, sim.events, sim.start_rect)
    assert (R.area_floor == before[::-1]).all()


@pytest.mark.slow
def test_robots_added_and_removed(tmp_path):
    sc = box_scenario(ticks=300, robots={"count": 10, "start": [0.1, 0.1, 2.9, 2.9]},
                      events=[{"at": 100, "remove_robots": 4}, {"at": 200, "add_robots": 2}])
    sim = Simulation(controller(WALKER, tmp_path), sc)
    r = sim.run_replicate(0, 0, path_every=1)
    alive = (~np.isnan(r.paths[:, :, 0])).sum(axis=1)
    assert alive[99] == 10 and alive[100] == 6 and alive[199] == 6 and alive[200] == 8


# ---- determinism -------------------------------------------------------------------------
@pytest.mark.slow
def test_same_seed_same_json_whatever_the_workers():
    args = ["run", "models/ch5/hibas.endo", "--scenario", "ch5/two_area", "--ticks", "600", "--seed", "7", "--json"]
    a = run_cli(*args, "--trials", "3", "--workers", "1")
    b = run_cli(*args, "--trials", "3", "--workers", "2")
    c = run_cli(*args, "--trials", "1", "--workers", "1")
    assert a[0] == b[0] == c[0] == 0, a[2]
    ja, jb, jc = json.loads(a[1]), json.loads(b[1]), json.loads(c[1])
    assert ja["replicates"] == jb["replicates"]
    assert ja["replicates"][0] == jc["replicates"][0]
    assert ja["replicates"][0] != ja["replicates"][1]      # replicates do differ


# ---- the command line and bad input --------------------------------------------------------
def test_run_table_and_trace(tmp_path):
    trace = tmp_path / "t.csv"
    code, out, err = run_cli("run", ROOT / "models/ch4/sleep.endo", "--scenario", "octagon", "--ticks", "300",
                             "--trace", trace, "--trace-robots", "0,1", "--render", tmp_path / "a.png")
    assert code == 0, err
    assert "items_delivered" in out and "sleep_arbitration in octagon" in out
    lines = trace.read_text().splitlines()
    assert lines[0].startswith("tick,robot,replicate,avoidance,hunger,sleep,input:avoiding") and lines[0].endswith(",state")
    assert len(lines) == 1 + 2 * 300
    assert (tmp_path / "a.png").read_bytes()[:4] == b"\x89PNG"
    code, _, err = run_cli("plot-trace", trace, "-o", tmp_path / "t.png")
    assert code == 0 and (tmp_path / "t.png").stat().st_size > 10_000
    code, _, err = run_cli("run", ROOT / "models/ch4/sleep.endo", "--scenario", "octagon", "--ticks", "200",
                           "--render", tmp_path / "a.gif")
    assert code == 0 and (tmp_path / "a.gif").read_bytes()[:6] == b"GIF89a"


def test_unknown_scenario_lists_the_available_ones():
    code, _, err = run_cli("run", "models/ch4/sleep.endo", "--scenario", "octogon")
    assert code == 1 and "unknown scenario 'octogon'" in err and "did you mean 'octagon'" in err
    assert "ch4/octagon_dynamic" in err and "ch5/two_area" in err


def test_invalid_toml_value_names_key_line_and_range(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text(open(ROOT / "models/ch4/scenarios/octagon.toml").read().replace("avoid_range = 0.5", "avoid_range = -2"))
    with pytest.raises(ScenarioError) as e:
        load(str(p))
    line = next(k for k, l in enumerate(p.read_text().splitlines(), 1) if l.startswith("avoid_range"))
    assert f"bad.toml:{line}: sensors.avoid_range: Input should be greater than 0" in str(e.value)
    p.write_text(open(ROOT / "models/ch4/scenarios/octagon.toml").read().replace("avoid_range = 0.5", "proximity = 0.5"))
    with pytest.raises(ScenarioError, match="now two keys: avoid_range"):
        load(str(p))
    p.write_text(open(ROOT / "models/ch4/scenarios/octagon.toml").read().replace("[robots]", "[robots]\ncolour = 3"))
    with pytest.raises(ScenarioError, match="robots.colour: unknown key"):
        load(str(p))


def test_model_the_scenario_cannot_serve_is_refused():
    code, _, err = run_cli("run", "models/ch5/hibas.endo", "--scenario", "ch4/octagon")
    assert code == 1
    assert "cannot run model 'hibas'" in err and "input 'floor'" in err and "behaviour 'go_to_area'" in err


def test_unknown_param_gets_a_suggestion():
    code, _, err = run_cli("run", "models/ch4/sleep.endo", "--scenario", "ch4/octagon", "--param", "gama_A=0.3")
    assert code == 1 and "no parameter 'gama_A'" in err and "did you mean 'gamma_A'" in err
    code, _, err = run_cli("run", "models/ch4/sleep.endo", "--scenario", "ch4/octagon", "--param", "gamma_A")
    assert code == 2


def test_every_shipped_scenario_loads():
    from endocrine.sim.scenario import available
    names = available()
    assert len(names) >= 5
    for name in names:
        sc = load(name)
        assert sc.geometry, f"{name} says nowhere where its geometry comes from"


def test_constant_density_scaling():
    sc = load("ch4/octagon")
    big = scaled(sc, 40)
    assert big.robots.count == 40 and big.items.count == 400
    assert big.boundary.octagon[2] == pytest.approx(16.0)


SMOKE = {"ch3": "tests/fixtures/check/valid/wall_mapper.endo", "ch4": "models/ch4/sleep.endo",
         "ch5": "models/ch5/hibas.endo", "ch6/square": "models/ch4/sleep.endo", "ch6/funnels": "models/ch4/sleep.endo",
         "ch6/two_terrain": "models/ch5/hibas.endo", "ch6/two_terrain_funnels": "models/ch5/hibas.endo",
         "ch6/two_terrain_wear": "models/ch6/amalgamation.endo"}


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(__import__("endocrine.sim.scenario", fromlist=["available"]).available()))
def test_every_scenario_runs(name):
    model = SMOKE.get(name) or SMOKE[name.split("/")[0]]
    ctl = endocrine.compile_model(ROOT / model)
    r = Simulation(ctl, load(name), ticks=200).run_replicate(0, 0, path_every=10)
    assert r.stop_tick == 200 and r.samples.shape[0] == 2
    assert np.isfinite(r.paths[:, :, :2][~np.isnan(r.paths[:, :, 0])]).all()


def test_division_by_zero_while_running_is_a_message(tmp_path):
    """The checker cannot bound a memory that grows without limit; at run time the division
    by zero ends in a message naming the .endo location, not a traceback."""
    text = ('model div host foraging\nmemory k: float = 5 { every: k - 1 }\n'
            'let inv = 1 / k\noutput speed = clamp(inv, 0, 50)\nstates { s: random_walk }\ninitial s\n')
    p = stable_model(text, "div.endo")
    assert endocrine.check_file(p).ok
    code, _, err = run_cli("run", p, "--scenario", "ch4/octagon", "--ticks", "50")
    assert code == 1 and "div.endo:3:15: division by zero" in err and "Traceback" not in err


def test_a_model_that_only_mentions_received_in_a_doc_runs_without_range_and_bearing(tmp_path):
    """Whether a model reads messages is asked of its IR, not found in its text: a doc string
    saying "received" once made the runner refuse a scenario without range and bearing."""
    text = WALKER.replace('host foraging', 'host foraging\nparam k = 1 "items received at the nest"')
    ctl = controller(text, tmp_path)
    sc = load("ch4/octagon")
    assert not sc.has_messages
    Simulation(ctl, sc, ticks=5).run_replicate(0, 0)          # no ScenarioMismatch
    reader = controller("model r \"counts neighbours\" host mapping\nlet n = count(m in received)\n"
                        "output left_wheel = if n > 0 then 1 else 0\nstates { go: hormone_steer }\ninitial go\n",
                        tmp_path, "r.endo")
    with pytest.raises(Exception, match="range-and-bearing"):
        Simulation(reader, Scenario.model_validate({**load("ch3/obstacles").model_dump(),
                                                    "sensors": {**load("ch3/obstacles").model_dump()["sensors"], "rab": 0.0}}))
