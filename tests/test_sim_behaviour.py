"""The simulator's robots on constructed scenes, one per chapter (issue: robots that behave like
the thesis' foot-bots), and the one host declaration."""
import math

import numpy as np
import pytest

import endocrine
from endocrine.sim import engine as E
from endocrine.sim import host
from endocrine.sim.runner import Simulation
from endocrine.sim.scenario import Scenario, load
from conftest import ROOT


def compiled(text, tmp_path, name="m.endo"):
    p = tmp_path / name
    p.write_text(text)
    return endocrine.compile_model(p)


def placed(sim, where):
    """Run replicate 0 with robots put by hand: ``where(R)`` edits the replicate's arrays."""
    orig = sim._replicate_arrays

    def patched(k, seed):
        R, st, cap = orig(k, seed)
        where(R)
        return R, st, cap
    sim._replicate_arrays = patched
    return sim


def scene(**over) -> Scenario:
    data = {"name": "scene", "ticks": 600, "sample_every": 50, "boundary": {"rect": [0, 0, 10, 10]},
            "robots": {"count": 2, "start": [0.1, 0.1, 9.9, 9.9]}, "sensors": {"rab": 0.0}}
    data.update(over)
    return Scenario.model_validate(data)


# ---- one host declaration ----------------------------------------------------------------
@pytest.mark.parametrize("name", host.profile_names())
def test_profiles_are_generated_from_the_host_declaration(name):
    """The profile the checker reads is the text sim/host.py generates (`python -m endocrine.sim.host --write`)."""
    from endocrine.lang.profiles import PROFILE_DIR, load_profile
    assert (PROFILE_DIR / f"{name}.toml").read_text() == host.profile_toml(name)
    prof = load_profile(name)
    offered = host.offers(name)
    assert set(prof.inputs) == offered["inputs"] and set(prof.outputs) == offered["outputs"]
    assert set(prof.behaviours) == offered["behaviours"]
    for k, v in prof.inputs.items():          # every input the checker accepts is an engine row
        assert k in E.HOST_INPUTS and v.type == next(d.type for d in host.INPUTS if d.name == k)
    if prof.messages:
        assert prof.messages.max_neighbours == host.MAX_NEIGHBOURS
        assert prof.messages.distance[1] == host.RAB_RANGE_CM


def test_engine_slots_are_the_declared_names():
    assert E.HOST_INPUTS[E.I_COLLISION] == "collision" and E.HOST_INPUTS[E.I_AT_NEST] == "at_nest"
    assert E.BEHAVIOURS[E.B_IDLE] == "idle" and E.BEHAVIOURS[E.B_WALL_FOLLOW] == "wall_follow"
    assert E.HOST_OUTPUTS[E.O_SPEED] == "speed"


def test_a_stale_profile_is_detected(tmp_path):
    """The drift check compares text: an edited profile no longer equals the declaration."""
    text = host.profile_toml("foraging").replace("range = [0.0, 60.0]", "range = [0.0, 90.0]")
    assert text != host.profile_toml("foraging")


# ---- Chapter 3: dispersion through the hormones ----------------------------------------
def cluster(R):
    """Six robots in a tight ring in the middle of an empty 10 m box, facing outwards."""
    for i in range(6):
        a = 2 * math.pi * i / 6
        R.x[i], R.y[i], R.th[i] = 5 + 0.3 * math.cos(a), 5 + 0.3 * math.sin(a), a + 0.4


@pytest.mark.parametrize("ties", [True, False])
def test_ch3_cluster_disperses_through_its_hormones(ties):
    """With ties stimulating (the revised Decision) the cells of a deployed cluster build up
    hormone on the side facing the others and one wheel stops (the robots turn); read literally,
    every cell sits at its settling point 2 / (1 - 0.94) = 33.3 and both wheels always drive."""
    ctl = endocrine.compile_model(ROOT / "models/ch3/system1.endo", params={"ties_stimulate": ties})
    sc = scene(robots={"count": 6, "start": [4, 4, 6, 6]}, sensors={"rab": 5.0}, ticks=300)
    sim = placed(Simulation(ctl, sc), cluster)
    r = sim.run_replicate(0, 0, trace_ids=range(6), path_every=1)
    cols = sim.trace_columns()
    hl, hr = r.trace[:, :, cols.index("H_L")], r.trace[:, :, cols.index("H_R")]
    lw, rw = r.trace[:, :, cols.index("output:left_wheel")], r.trace[:, :, cols.index("output:right_wheel")]
    one_wheel = (lw != rw).mean()
    P = r.paths[:300]
    spread = lambda k: np.mean([math.hypot(P[k, i, 0] - P[k, j, 0], P[k, i, 1] - P[k, j, 1])
                                for i in range(6) for j in range(i)])
    if ties:
        assert np.abs(hl - hr).max() > 5.0 and hl.max() > 40.0        # the hormones move
        assert one_wheel > 0.2                                         # and steer
        assert spread(299) > spread(0) + 1.0                           # the cluster spreads
    else:
        assert (hl == hr).all() and (hl == hl[:, :1]).all()        # every cell of every robot alike
        assert np.allclose(hl[-1], 2 / 0.06, atol=0.01)           # at the settling point
        assert one_wheel == 0.0


def test_ch3_start_region_grows_to_the_largest_protocol_swarm():
    ctl = endocrine.compile_model(ROOT / "models/ch3/system2.endo")
    sim = Simulation(ctl, load("ch3/obstacles"), robots=55, ticks=20)
    r = sim.run_replicate(0, 0, path_every=1)
    P = r.paths[0]
    d = np.hypot(P[:, None, 0] - P[None, :, 0], P[:, None, 1] - P[None, :, 1])
    d[np.arange(55), np.arange(55)] = np.inf
    assert np.isfinite(P[:, 0]).sum() == 55 and d.min() >= 2 * 0.085 - 1e-9
    with pytest.raises(ValueError, match="fits .* robots without overlap, not 100000"):
        Simulation(ctl, load("ch3/obstacles"), robots=100_000, ticks=20)


# ---- Chapter 4: the nest entrance stays open ------------------------------------------------
NEST_MODEL = """model nest_test "a carrier going home; a returner that rests" host foraging
input at_nest: bool
input holding: bool
states { home: go_home, rest: idle }
initial home
home -> rest when at_nest and not holding
"""


def test_ch4_returning_robot_passes_a_resting_one_and_deposits(tmp_path):
    """Robot 1 (empty) reaches the nest first, right in the carrier's path; it drives on into the
    nest before it stops, so robot 0, carrying an item, gets in and deposits it."""
    ctl = compiled(NEST_MODEL, tmp_path)
    sc = scene(boundary={"rect": [0, 0, 4, 6]}, regions=[{"name": "nest", "kind": "nest", "rect": [0, 4.5, 4, 6]}],
               items={"count": 1, "place": [[1.9, 1.0, 2.1, 1.2]]}, robots={"count": 2, "start": [0.2, 0.2, 3.8, 4.0]},
               ticks=600)

    def where(R):
        R.x[0], R.y[0], R.th[0] = 2.0, 2.5, math.pi / 2
        R.x[1], R.y[1], R.th[1] = 2.0, 4.0, math.pi / 2
        R.carry[0] = 0
        R.item_state[0] = 1
    sim = placed(Simulation(ctl, sc), where)
    r = sim.run_replicate(0, 0, path_every=1)
    assert r.delivered == 1 and r.jam["carrying_end"] == 0
    rest_y = r.paths[-2, 1, 1]
    assert rest_y >= 4.5 + sc.nest.rest_depth - 0.05          # the resting robot cleared the entrance
    assert r.jam["blocked_pct"] < 20


def test_ch4_no_jam_in_a_twenty_robot_nest():
    """The Chapter 4 sleep system, 20 robots, the whole 1500 s: few robots carry an item at the
    end and robots are seldom blocked (before the rewrite: 20-40% carrying, queued at the nest)."""
    ctl = endocrine.compile_model(ROOT / "models/ch4/sleep.endo")
    r = Simulation(ctl, load("ch4/octagon"), robots=20).run_replicate(0, 1)
    assert r.jam["carrying_end_pct"] <= 15
    assert r.jam["blocked:carry"] <= 40          # carriers mostly move (hard turns count as blocked)
    assert r.delivered >= 20


# ---- Chapter 6: collision means contact ----------------------------------------------------
def test_ch6_robot_in_open_space_does_not_read_collision():
    """`collision` is the proximity ring (contact_range, 10 cm): a robot 30 cm from another,
    within the 50 cm avoidance range, avoids but reads no collision; within 10 cm it does."""
    ctl = endocrine.compile_model(ROOT / "models/ch6/speed.endo")
    sc = load("ch6/square")
    sim = Simulation(ctl, sc, robots=2, ticks=5)
    R, _, _ = sim._replicate_arrays(0, 0)
    R.x[:2], R.y[:2], R.th[:2] = [7.0, 7.0 + 2 * sc.robots.radius + 0.3], [8.0, 8.0], [0.0, math.pi]
    E.sense(sim.W, sim.S, R, 1, False)
    assert R.HX[E.I_COLLISION, 0] == 0.0
    assert math.hypot(R.diff_x[0], R.diff_y[0]) > 0          # but it is in avoidance range
    R.x[1] = 7.0 + 2 * sc.robots.radius + 0.05
    E.sense(sim.W, sim.S, R, 2, False)
    assert R.HX[E.I_COLLISION, 0] == 1.0
    # and a whole run in open space: a lone robot far from every wall never reads it
    sim = placed(Simulation(ctl, sc, robots=1, ticks=100), lambda R: (R.x.__setitem__(0, 7.5), R.y.__setitem__(0, 8.0)))
    r = sim.run_replicate(0, 0, trace_ids=[0])
    assert (r.trace[:, 0, sim.trace_columns().index("input:collision")] == 0).all()


def test_blocked_time_counts_a_robot_pushing_into_a_wall(tmp_path):
    text = """model push "both wheels at full speed" host mapping
output left_wheel = 1
output right_wheel = 1
states { go: hormone_steer }
initial go
"""
    ctl = compiled(text, tmp_path)
    sc = scene(robots={"count": 1, "start": [4, 4, 6, 6]}, ticks=200)
    sim = placed(Simulation(ctl, sc), lambda R: (R.x.__setitem__(0, 9.8), R.th.__setitem__(0, 0.0)))
    r = sim.run_replicate(0, 0)
    assert r.jam["blocked_pct"] > 90


def test_a_wall_follower_lining_up_with_its_wall_turns_and_is_not_blocked(tmp_path):
    """A robot facing a wall 20 cm away starts wall following: it turns on the spot until the wall
    is on its right, then drives. Turning on the spot is its own figure; nothing refused it."""
    text = """model follow "wall following only" host mapping
states { go: wall_follow }
initial go
"""
    ctl = compiled(text, tmp_path)
    sc = scene(robots={"count": 1, "start": [4, 4, 6, 6]}, ticks=60)
    sim = placed(Simulation(ctl, sc), lambda R: (R.x.__setitem__(0, 9.7), R.y.__setitem__(0, 5.0),
                                               R.th.__setitem__(0, 0.0)))
    r = sim.run_replicate(0, 0)
    assert r.jam["turning_pct"] > 0 and r.jam["turning:go"] > 0
    assert r.jam["blocked_pct"] == 0
    assert r.jam["turning_pct"] < 100                          # it drove off along the wall


def test_metric_definitions_are_in_the_docs():
    from endocrine.sim.engine.metrics import METRIC_INFO, METRICS, metrics_markdown
    assert set(METRIC_INFO) == set(METRICS)
    assert metrics_markdown() in (ROOT / "docs/experiments.md").read_text()


def test_metric_formulas_on_a_hand_computed_run(tmp_path):
    """One robot, put in the nest carrying one of two items: it deposits at once and then stands
    still for the whole run, so every metric can be computed by hand (docs/experiments.md)."""
    ctl = compiled(NEST_MODEL, tmp_path)
    sc = scene(boundary={"rect": [0, 0, 4, 6]}, regions=[{"name": "nest", "kind": "nest", "rect": [0, 4.0, 4, 6]}],
               items={"count": 2, "place": [[1.9, 1.0, 2.1, 1.2]]}, robots={"count": 1, "start": [0.2, 0.2, 3.8, 3.0]},
               ticks=600, sample_every=100)

    def where(R):
        R.x[0], R.y[0], R.th[0] = 2.0, 5.0, math.pi / 2        # deep in the nest: nothing to settle
        R.carry[0] = 0
        R.item_state[0] = 1
    sim = placed(Simulation(ctl, sc), where)
    r = sim.run_replicate(0, 0)
    final = dict(zip(E.METRICS, r.samples[-1]))
    S = sim.settings
    e_c = 600 * S.e_still * S.dt                 # standing still every tick (not carrying after the deposit)
    e_a = 2 * sc.items.value
    assert final["items_delivered"] == 1
    assert final["energy"] == pytest.approx(e_c)
    assert final["energy_efficiency"] == pytest.approx((1 * sc.items.value - e_c) / e_a)   # Eq. 4.6
    assert final["food_per_energy"] == pytest.approx(1 / e_c)
    assert final["target_pct"] == pytest.approx(100 * 1 / 2)     # no demand: the target is every item
    assert final["mapped_points"] == 0 and final["correct_pct"] == 0   # no walls followed, no areas
    from endocrine.sim.runner import final_metrics
    shown = final_metrics(sim, r)                # ... so they are left out of the tables: they do not apply
    assert "mapped_points" not in shown and "correct_pct" not in shown and shown["items_delivered"] == 1
    assert r.samples[0][0] == 100 and final["tick"] == 600


def test_wear_slows_the_robot_but_energy_is_charged_for_the_commanded_speed():
    """Eq. 6.10 (spec section 4): M_c multiplies the actual speed while the energy is charged for
    the commanded speed: one robot driving straight in an empty arena (no random turns, which a
    worn robot makes more slowly), worn and unworn, uses the same energy and covers less ground
    worn."""
    ctl = endocrine.compile_model(ROOT / "models/ch6/static_speed.endo")
    out = {}
    for zeta in (0.0, 1050.0):          # 150 ticks of 3.5 cm commanded: M_c ends at 0.5
        sc = scene(boundary={"rect": [0, 0, 40, 40]}, robots={"count": 1, "start": [19.9, 19.9, 20.1, 20.1],
                                                             "wear_zeta": zeta, "speed": 35.0},
                   energy={"model": "polynomial"}, random_walk={"turn_probability": 0.0}, ticks=150,
                   demand={"target_items": 10})
        r = Simulation(ctl, sc).run_replicate(0, 3, path_every=1)
        xy = r.paths[:, 0, :2]
        out[zeta] = (r.energy, float(np.nansum(np.hypot(*np.diff(xy, axis=0).T))))
    (e0, d0), (e1, d1) = out[0.0], out[1050.0]
    assert d0 == pytest.approx(150 * 0.035, rel=0.02)            # straight on at 35 cm/s
    assert d1 < 0.8 * d0
    assert e1 == pytest.approx(e0, rel=1e-6)


@pytest.mark.parametrize("scen, expected", [
    ("ch5/two_area", {"wood_wheel": {"wood"}, "grass_wheel": {"grass"}}),
    ("ch5/three_area", {"wood_wheel": {"wood"}, "grass_wheel": {"grass"}, "conceptual": {"rough"}}),
])
def test_each_wheel_type_suits_the_floor_it_is_fastest_of_the_types_on(scen, expected):
    """Spec section 3 (revised Decision): the floor a wheel suits is where that type is the
    fastest of the types; Experiment 5.3 has 5 robots of each of the three types, the conceptual
    wheel (15 cm/s everywhere) suiting rough."""
    ctl = endocrine.compile_model(ROOT / "models/ch5/hibas.endo")
    sc = load(scen)
    sim = Simulation(ctl, sc)
    assert set(sim.types) == set(expected)
    assert all(sc.robots.types[t].count == (7 if scen == "ch5/two_area" else 5) for t in expected)
    area_floors = {a.floor for a in sc.areas}          # the nest floor ties: no area has it
    for t, floors in expected.items():
        k = sim.types.index(t)
        assert {f for j, f in enumerate(sim.floors) if sim.W.type_best[k, j] and f in area_floors} == floors
