"""Chapter 4's designed dynamics, on a constructed scene (issue 24, item 2).

The text (methods.md 4.3.1, the discussion of Figure 4.2): "several item collections can be
seen to gradually build the average value of the hunger hormone. This provides the robot with a
slight resistance to entering the sleep state as several brief periods of avoidance behaviour
are unable to trigger behaviour change by raising the avoidance hormone value above that of the
hunger hormone. However, with enough time spent in the avoidance behaviour ..., the avoidance
hormone is able to build above the hunger hormone. At which point the robot enters the sleep
state ... and the robot waits for the built up sleep hormone to decay below the hunger hormone
value before searching for items again."

The scene (docs/fidelity/make_ch4.py, SCENE): one robot, a 3 m x 4 m box with the nest at the
top, six items just below the nest around a short wall, and a field of short walls further down.
The picture of seed 3 is docs/images/fidelity/ch4_designed.png.
"""
import sys

import numpy as np
import pytest

from conftest import ROOT

sys.path.insert(0, str(ROOT / "docs" / "fidelity"))
import make_ch4  # noqa: E402


def episode(seed, params=None):
    sim, r, cols = make_ch4.traced(make_ch4.SLEEP, make_ch4.scene(), 1, 0, seed, params or {})
    names = sim.ctl.layout.states
    tr = r.trace[: r.stop_tick, 0]
    state = np.array([names[int(s)] for s in tr[:, -1]])
    col = {c: tr[:, cols.index(c)] for c in ("avoidance", "hunger", "sleep", "input:avoiding", "input:delivered")}
    return state, col


def check_designed(state, h):
    """The assertions of the designed dynamics; an AssertionError says which one fails."""
    A, Hh, HS = h["avoidance"], h["hunger"], h["sleep"]
    searching = np.isin(state, ["search", "approach"])
    counted = (h["input:avoiding"] > 0) & searching
    back = np.flatnonzero(state == "retreat")
    assert len(back), "the robot never returned to the nest"
    t_r = back[0]
    deliveries = np.flatnonzero(h["input:delivered"] > 0)
    before = deliveries[deliveries < t_r]
    # several collections first, none followed by sleep
    assert len(before) >= 4, f"only {len(before)} collections before the first return (tick {t_r})"
    assert not (state[:t_r] == "rest").any(), "the robot slept before its first return"
    # brief avoidance while collecting: A was on, H_A rose, and stayed below H_h while searching
    assert counted[: before[-1]].sum() >= 10, "no avoidance while collecting: the scene tests nothing"
    assert (A[: t_r][searching[: t_r]] <= Hh[: t_r][searching[: t_r]]).all()
    # prolonged avoidance: after the last collection the robot avoids more than between any
    # two collections, and H_A builds above H_h: the robot returns
    gaps = [counted[a:b].sum() for a, b in zip(np.r_[0, before[:-1]], before)]
    assert counted[before[-1]: t_r].sum() > max(gaps), "the return did not follow a longer period of avoidance"
    assert A[t_r] > Hh[t_r]
    # home, then asleep until H_S < H_h
    rest = np.flatnonzero(state[t_r:] == "rest")
    assert len(rest), "the returning robot never rested"
    t_s = t_r + rest[0]
    assert (state[t_r:t_s] == "retreat").all()
    woke = np.flatnonzero(state[t_s:] != "rest")
    assert len(woke), "the robot never woke"
    t_w = t_s + woke[0]
    assert (HS[t_s:t_w] >= Hh[t_s:t_w]).all(), "the robot left the rest state with H_S >= H_h"
    assert HS[t_w] < Hh[t_w]
    assert state[t_w] == "search"
    assert t_w - t_s > 1000, f"a rest of {t_w - t_s} ticks after a prolonged avoidance"
    return t_r, t_s, t_w


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_collections_let_brief_avoidance_pass_then_prolonged_avoidance_sends_the_robot_to_sleep(seed):
    check_designed(*episode(seed))


@pytest.mark.parametrize("seed, params, why", [
    (3, {"sleep_check_after_deposit": True}, "slept before its first return"),
    (1, {"gamma_h": 0.0}, "only 3 collections"),
    (3, {"gamma_A": 2.0}, "only 3 collections"),
])
def test_the_check_fails_where_the_dynamics_break(seed, params, why):
    """The same assertions fail where a reading or a parameter breaks the design: deposits that
    pass the sleep check (the robot sleeps between collections), collections that build no
    resistance, an avoidance hormone that brief avoidance already lifts above hunger."""
    with pytest.raises(AssertionError, match=why):
        check_designed(*episode(seed, params))


def sleep_inputs(**kw):
    base = {k: [0] for k in ("avoiding", "collision", "delivered", "item_visible", "holding", "at_nest")}
    base.update({k: [v] for k, v in kw.items()})
    return base


@pytest.mark.parametrize("hunger_init, first_return", [(5, 26), (0, 1)])
def test_some_small_obstacle_detection_is_allowed_before_returning(hunger_init, first_return):
    """"To allow some small obstacle detection prior to returning to the nest ... the alpha term
    in H_h is present to provide a higher settling value than in H_A": a searching robot that
    avoids on every tick returns once H_A = 0.2 (1 - 0.999^t) / 0.001 passes H_h. From H_h's
    settling point (5, the default) that takes 26 ticks; from H_h(0) = 0 the first tick."""
    import endocrine
    c = endocrine.compile_model(make_ch4.SLEEP, params={"hunger_init": hunger_init})
    st = c.init(1)
    names = c.layout.states
    for t in range(1, 40):
        if names[c.step(st, sleep_inputs(avoiding=1))["state"][0]] == "retreat":
            break
    assert t == first_return
