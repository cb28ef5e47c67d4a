"""Each model's characteristic dynamic, on constructed scenes (inputs and messages by hand)."""
import numpy as np
import pytest

import endocrine
from endocrine import Messages
from conftest import ROOT



def ctl(path, **kw):
    return endocrine.compile_model(ROOT / path, **kw)


@pytest.mark.parametrize("model", ["models/ch3/system1.endo", "models/ch3/system2.endo", "models/ch3/fixed_d.endo"])
def test_ch3_neighbour_on_the_left_turns_right(model):
    """Robot 0 hears robot 1, on its left, transmitting a larger H_total: H_L rises, the left
    wheel drives and the right stands: the robot turns right, away from it."""
    c = ctl(model)
    st = c.init(2)
    st.EP[int(st.off[c.layout.E[0].index]), 1] = 300.0           # robot 1 transmitted H_total = 300
    msgs = Messages.from_lists([[(1, 100.0, +0.8)], []])          # 1 m away, to the left
    out = c.step(st, {"obstacle": [0, 0], **({"swarm_size": [2, 2]} if "system2" in model else {})}, msgs)
    h_l, h_r = st.hormone("H_L"), st.hormone("H_R")
    assert h_l[0] > h_r[0]
    assert (out["left_wheel"][0], out["right_wheel"][0]) == (1.0, 0.0)
    # and mirrored: a neighbour on the right turns it left
    st = c.init(2)
    st.EP[int(st.off[c.layout.E[0].index]), 1] = 300.0
    out = c.step(st, {"obstacle": [0, 0], **({"swarm_size": [2, 2]} if "system2" in model else {})},
                 Messages.from_lists([[(1, 100.0, -0.8)], []]))
    assert (out["left_wheel"][0], out["right_wheel"][0]) == (0.0, 1.0)


def test_ch3_system2_threshold_falls_with_contacts():
    c = ctl("models/ch3/system2.endo", target="reference")
    lows = []
    for n in (0, 4):
        st = c.init(n + 1)
        per = [[(j, 200.0, 0.1) for j in range(1, n + 1)]] + [[] for _ in range(n)]
        c.step(st, {"obstacle": np.zeros(n + 1), "swarm_size": np.full(n + 1, 5)}, Messages.from_lists(per))
        lows.append(st)
    # with 4 of 5 robots in contact the threshold is 300 - 200 * 4/5 = 140; with none, 300:
    # a robot at a wall maps in the first case only if H_total < threshold, which we can read
    # back through the state machine after raising H_total to 200 by hand
    c2 = ctl("models/ch3/system2.endo")
    for n, expect in ((0, "mapping"), (4, "dispersion")):
        st = c2.init(n + 1)
        st.F[int(st.off[c2.layout.F[0].index])] = 110.0       # H_L
        st.F[int(st.off[c2.layout.F[1].index])] = 110.0       # H_R
        per = [[(j, 300.0, 0.1) for j in range(1, n + 1)]] + [[] for _ in range(n)]
        out = c2.step(st, {"obstacle": np.ones(n + 1), "swarm_size": np.full(n + 1, 5)}, Messages.from_lists(per))
        assert c2.layout.states[out["state"][0]] == expect


def sleep_inputs(**kw):
    base = {k: [0] for k in ("avoiding", "collision", "delivered", "item_visible", "holding", "at_nest")}
    base.update({k: [v] for k, v in kw.items()})
    return base


def test_ch4_avoiding_robot_returns_then_sleeps_until_sleep_below_hunger():
    c = ctl("models/ch4/sleep.endo")
    st = c.init(1)
    names = c.layout.states
    for _ in range(26):                                    # H_A passes H_h's settling point 5 on tick 26
        out = c.step(st, sleep_inputs(avoiding=1))
    assert names[out["state"][0]] == "retreat"
    for _ in range(300):                                   # keeps avoiding on the way home
        out = c.step(st, sleep_inputs(avoiding=1))
    out = c.step(st, sleep_inputs(at_nest=1))
    assert names[out["state"][0]] == "rest"
    ticks = 0
    while names[out["state"][0]] == "rest":
        sleep_before, hunger_before = st.hormone("sleep")[0], st.hormone("hunger")[0]
        out = c.step(st, sleep_inputs(at_nest=1))
        ticks += 1
        assert ticks < 20000
    # it left the rest on the tick sleep fell below hunger, not before
    assert st.hormone("sleep")[0] < st.hormone("hunger")[0]
    assert sleep_before >= hunger_before
    assert ticks > 100


def test_ch4_timer_baseline_counts_ticks():
    c = ctl("models/ch4/timer.endo", params={"Th_A": 10, "Th_S": 25})
    st = c.init(1)
    names = c.layout.states
    states = [names[c.step(st, {"avoiding": [1], "collision": [0], "delivered": [0], "item_visible": [0],
                                "holding": [0], "at_nest": [0]})["state"][0]] for _ in range(12)]
    # guards read a memory's start-of-tick value: avoid_ticks is 11 > 10 at the start of tick 12
    assert states[:11] == ["search"] * 11 and states[11] == "retreat"
    states = [names[c.step(st, {"avoiding": [0], "collision": [0], "delivered": [0], "item_visible": [0],
                                "holding": [0], "at_nest": [1]})["state"][0]] for _ in range(30)]
    assert states.count("rest") == 26 and states[-1] == "search"


def hibas_inputs(n, **kw):
    base = {k: np.zeros(n) for k in ("collision", "picked_up", "floor", "in_area", "item_visible", "holding",
                                     "delivered", "at_nest")}
    base.update({k: np.asarray(v, float) for k, v in kw.items()})
    return base


def test_ch5_food_in_an_area_makes_it_preferred():
    c = ctl("models/ch5/hibas.endo")
    st = c.init(1, families={"area": 3})
    for t in range(400):                       # picks up items in area 2, now and then
        c.step(st, hibas_inputs(1, picked_up=[t % 40 == 0], floor=[2], in_area=[1]))
    pref = st.hormone("preference")[0]
    # the others only decay from their initial value (pref_init = 10, docs/fidelity/ch5.md)
    assert pref.argmax() == 2 and pref[2] > 10 and pref[0] == pref[1] == pytest.approx(10 * 0.999 ** 400)
    # on its next departure from the nest it chooses area 2
    names = c.layout.states
    st.I[int(st.off[c.layout.I[0].index])] = names.index("carry")
    out = c.step(st, hibas_inputs(1, delivered=[1], at_nest=[1]))
    assert names[out["state"][0]] == "outbound" and out["target_area"][0] == 2


def test_ch5_outperformed_robot_prefers_another_area():
    """Robot 0 works in area 0; robots 1-3, in the same area, transmit a larger preference for
    it: E_stim raises robot 0's preference for the *other* areas until one overtakes area 0."""
    c = ctl("models/ch5/hibas.endo")
    n = 4
    st = c.init(n, families={"area": 2})
    F_pref = int(st.off[c.layout.F[1].index])            # preference rows
    st.F[F_pref, 0] = 5.0                                  # robot 0 prefers area 0 a little
    per = [[(1, 100.0, 0.0), (2, 100.0, 0.5), (3, 100.0, -0.5)], [], [], []]
    msgs = Messages.from_lists(per)
    e_pref = int(st.off[c.layout.E[0].index])
    for t in range(200):
        st.EP[e_pref, 1:] = 50.0                           # neighbours: preference[0] = 50
        st.EP[e_pref + 1, 1:] = 0.0
        c.step(st, hibas_inputs(n, floor=[0] * n, in_area=[1] * n), msgs)
    pref = st.hormone("preference")[0]
    assert pref[1] > pref[0]


def speed_inputs(**kw):
    base = {k: [0.0] for k in ("collision", "demand", "at_nest", "item_visible", "holding", "delivered")}
    base.update({k: [v] for k, v in kw.items()})
    return base


def test_ch6_speed_rises_when_demand_is_unmet_and_falls_with_collisions():
    c = ctl("models/ch6/speed.endo")
    st, free = c.init(1), c.init(1)
    for s_ in (st, free):                                   # both leave the nest with an unmet demand
        c.step(s_, speed_inputs(at_nest=1, demand=0.01))
    speeds = [c.step(st, speed_inputs(demand=-1.0))["speed"][0] for _ in range(300)]   # outside: the trip's demand counts
    for _ in range(300):
        c.step(free, speed_inputs(demand=-1.0))
    assert speeds[0] == 35.0 and speeds[-1] > 36.0 and speeds == sorted(speeds)
    for _ in range(200):                                     # now one of them keeps colliding
        c.step(st, speed_inputs(collision=1))
        c.step(free, speed_inputs())
    assert st.hormone("return_h")[0] > 50
    assert st.hormone("speed_h")[0] < 0.5 * free.hormone("speed_h")[0]


def test_ch6_static_and_engineered_speed():
    s = ctl("models/ch6/static_speed.endo")
    st = s.init(1)
    assert s.step(st, speed_inputs(at_nest=1, demand=0.5))["speed"][0] == 35.0
    e = ctl("models/ch6/adaptive_speed.endo")
    st = e.init(1)
    e.step(st, speed_inputs())                                         # away from the nest
    out = e.step(st, speed_inputs(at_nest=1, demand=0.1))              # returns: 35 + 1 + 2
    assert out["speed"][0] == pytest.approx(38.0)
    out = e.step(st, speed_inputs(at_nest=1, demand=0.1))              # still there: no change
    assert out["speed"][0] == pytest.approx(38.0)


def test_amalgamation_is_built_from_the_single_modules():
    m = endocrine.load_model(ROOT / "models/ch6/amalgamation.endo")
    files = {f.rsplit("/", 1)[-1] for f in m.files}
    assert {"hibas.endo", "sleep.endo", "speed.endo", "amalgamation.endo"} <= files
    hormones = {h.name: h.span.file.rsplit("/", 1)[-1] for h in m.hormones}
    assert hormones["preference"] == "hibas.endo" and hormones["sleep"] == "sleep.endo"
    assert hormones["speed_h"] == "speed.endo"
