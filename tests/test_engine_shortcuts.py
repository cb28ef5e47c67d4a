"""The engine's shortcuts give the answers of the tests they skip.

* The camera keeps its last answer while :func:`camera_holds` says the search would give it
  again (the robot has not driven far enough for another item to be nearer); here a robot
  drives through a field of items and walls, items are picked up as it goes, and at every step
  the kept answer is compared with a search from scratch.
* ``act`` takes a move as free without :func:`free_in` when sensing's clearance less the step
  and the longest step made since leaves a margin: that rests on ``near_obst_d`` (capped at the
  avoidance range) never exceeding the true clearance, checked here against a brute-force
  distance to every wall and robot over whole runs.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from endocrine._resources import models_dir
from endocrine.lab.experiment import _simulation
from endocrine.sim import engine as E
from endocrine.sim.engine import data as D
from endocrine.sim.runner import runner_module


def _grid(xs, ys, free, x0, y0, cell, nx, ny):
    start = np.zeros(nx * ny + 1, dtype=np.int64)
    items = np.zeros(max(len(xs), 1), dtype=np.int64)
    E.build_grid(x0, y0, xs, ys, free, cell, nx, ny, start, items)
    return start, items


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_the_kept_camera_answer_is_the_searchs_answer(seed):
    rng = np.random.default_rng(seed)
    x0, y0, size = -4.0, -4.0, 8.0
    cam, cell = 2.0, 1.0
    nx = ny = int(size / cell)
    ni = 120
    ix, iy = rng.uniform(x0, x0 + size, ni), rng.uniform(y0, y0 + size, ni)
    state = np.full(ni, D.ITEM_FREE, dtype=np.int64)
    # a few short walls that block the line of sight (and one that is switched off)
    walls = np.array([[-1.0, -1.0, 1.0, -1.0], [2.0, 0.0, 2.0, 3.0], [-3.0, 1.0, -1.5, 2.5], [0.0, 2.0, 1.0, 3.5]])
    wall_on = np.array([True, True, True, False])
    wbox = np.stack([np.minimum(walls[:, 0], walls[:, 2]), np.minimum(walls[:, 1], walls[:, 3]),
                     np.maximum(walls[:, 0], walls[:, 2]), np.maximum(walls[:, 1], walls[:, 3])], axis=1)
    los = np.arange(len(walls), dtype=np.int64)

    def search(x, y):
        start, items = _grid(ix, iy, state == D.ITEM_FREE, x0, y0, cell, nx, ny)
        return E.nearest_item(start, items, ix, iy, state, walls, wall_on, wbox, los, cell, nx, ny, x0, y0, x, y, cam)

    x, y, th = 0.5, 0.3, 0.0
    best, lb = search(x, y)
    ax, ay = x, y
    kept = searched = 0
    for step in range(3000):
        th += rng.normal(0.0, 0.3)
        x = min(max(x + 0.01 * math.cos(th), x0 + 0.1), x0 + size - 0.1)
        y = min(max(y + 0.01 * math.sin(th), y0 + 0.1), y0 + size - 0.1)
        if step % 97 == 0:                  # an item is picked up: the items changed, search again
            state[rng.integers(ni)] = D.ITEM_CARRIED
            best, lb = search(x, y)
            ax, ay = x, y
            continue
        fresh, _ = search(x, y)
        if E.camera_holds(ix, iy, walls, wall_on, wbox, los, x, y, ax, ay, lb, best, cam):
            kept += 1
            assert best == fresh, f"step {step}: kept item {best}, a search finds {fresh}"
        else:
            searched += 1
            best, lb = search(x, y)
            ax, ay = x, y
            assert best == fresh
    # the shortcut is taken most of the time, and not always
    assert kept > 1000 and searched > 20, (kept, searched)


def test_the_camera_keeps_nothing_past_a_line_of_sight_search():
    """When the nearest item is behind a wall the search tests every candidate's line of sight
    and leaves no bound (NaN): the answer is kept only where it was found."""
    ix, iy = np.array([1.0, 0.0]), np.array([0.0, 1.5])
    state = np.full(2, D.ITEM_FREE, dtype=np.int64)
    walls = np.array([[0.5, -1.0, 0.5, 1.0]])
    wall_on = np.array([True])
    wbox = np.array([[0.5, -1.0, 0.5, 1.0]])
    los = np.array([0], dtype=np.int64)
    start, items = _grid(ix, iy, state == D.ITEM_FREE, -2.0, -2.0, 1.0, 4, 4)
    best, lb = E.nearest_item(start, items, ix, iy, state, walls, wall_on, wbox, los, 1.0, 4, 4, -2.0, -2.0,
                              0.0, 0.0, 2.0)
    assert best == 1 and math.isnan(lb)
    assert E.camera_holds(ix, iy, walls, wall_on, wbox, los, 0.0, 0.0, 0.0, 0.0, lb, best, 2.0)
    assert not E.camera_holds(ix, iy, walls, wall_on, wbox, los, 0.001, 0.0, 0.0, 0.0, lb, best, 2.0)


@pytest.mark.parametrize("model,scenario,robots", [("ch4/timer.endo", "ch4/octagon", 20),
                                                   ("ch3/system1.endo", "ch3/maze", 10)])
def test_sensed_clearance_never_exceeds_the_true_clearance(model, scenario, robots):
    sim = _simulation(str(models_dir() / model), scenario, robots, 1)
    kernel = runner_module(sim.ctl)
    R, st, _ = sim._replicate_arrays(0, 3)
    A = sim.loop_args(st)
    radius = sim.S[D.S_RADIUS]
    rng = sim.S[D.S_AVOID_RANGE]
    checked = near = 0
    for t in range(0, 1500):
        # where sensing sees the robots at tick t: where tick t - 1 left them (no events here)
        xs, ys, active, wall_on = R.x.copy(), R.y.copy(), R.active.copy(), R.wall_on.copy()
        E.run(kernel, sim.W, sim.S, R, A, t, t + 1)
        for i in range(robots):
            if not active[i]:
                continue
            walls_d = min((E.seg_point(*sim.W.walls[k], xs[i], ys[i])[0] for k in range(len(sim.W.walls))
                           if wall_on[k]), default=math.inf) - radius
            robots_d = min((math.hypot(xs[j] - xs[i], ys[j] - ys[i]) - 2 * radius for j in range(robots)
                            if j != i and active[j]), default=math.inf)
            true = min(walls_d, robots_d)
            sensed = min(R.near_obst_d[i], rng)
            assert sensed <= true + 1e-12, (t, i, sensed, true)
            checked += 1
            near += true < rng
    assert checked == robots * 1500 and near > 100


_SIGN_MODELS = {
    "m.bearing > 0": True,
    "0 >= m.bearing": True,
    "m.bearing != 0": True,
    "m.bearing > 0.5": False,
    "abs(m.bearing) < 1": False,
    "m.bearing * 2 > 0": False,
}


@pytest.mark.parametrize("cond,sign_only", list(_SIGN_MODELS.items()))
def test_a_bearing_is_read_for_its_sign_only_where_it_is_compared_with_0(cond, sign_only):
    from endocrine.lang.frontend import check_text
    from endocrine.lang.ir import bearing_sign_only, reads_bearing
    text = ("model t\nhost mapping\nemit present = 1\n"
            f"let n = count(m in received where {cond})\n"
            "output left_wheel = if n > 0 then 1 else 0\n"
            "states {\n    go: hormone_steer\n}\ninitial go\n")
    res = check_text(text)
    assert res.ok, [d.message for d in res.errors]
    assert reads_bearing(res.model) and bearing_sign_only(res.model) is sign_only


def _states(sim, need_msgs, ticks):
    """Positions, headings and the model's state after ``ticks`` ticks of replicate 0 (seed 5), the
    messages computed as ``need_msgs`` says."""
    R, st, _ = sim._replicate_arrays(0, 5)
    A = sim.loop_args(st)._replace(need_msgs=np.int64(need_msgs))
    E.run(runner_module(sim.ctl), sim.W, sim.S, R, A, 0, ticks)
    return np.concatenate([R.x, R.y, R.th, st.F.ravel(), st.I.ravel().astype(float)])


@pytest.mark.parametrize("model,scenario,robots,mode", [
    ("ch3/system1.endo", "ch3/maze", 10, D.MSGS_BEARING_SIGN),
    ("ch3/system2.endo", "ch3/obstacles", 30, D.MSGS_BEARING_SIGN),
    ("ch5/hibas.endo", "ch5/two_area", 20, D.MSGS_NO_BEARING)])
def test_messages_without_full_bearings_change_nothing_the_model_does(model, scenario, robots, mode):
    """The engine picks the cheaper message mode from the IR (ch3: bearings compared with 0;
    HIBAS: no bearing read); every robot ends where, and in the state, it ends with full
    bearings, bit for bit."""
    sim = _simulation(str(models_dir() / model), scenario, robots, 1)
    assert sim.message_mode == mode
    full, cheap = _states(sim, D.MSGS, 3000), _states(sim, mode, 3000)
    assert np.array_equal(full, cheap, equal_nan=True)
    assert not np.array_equal(full, _states(sim, D.MSGS, 2999), equal_nan=True)   # the comparison can fail


def test_sign_bearings_are_the_bearings_signs():
    """In MSGS_BEARING_SIGN the bearings are +1, -1 or the bearing itself, of the bearing's sign."""
    sim = _simulation(str(models_dir() / "ch3/system1.endo"), "ch3/maze", 10, 1)
    R, st, _ = sim._replicate_arrays(0, 2)
    A = sim.loop_args(st)
    E.run(runner_module(sim.ctl), sim.W, sim.S, R, A, 0, 500)
    E.sense(sim.W, sim.S, R, 500, np.int64(D.MSGS))
    k = int(R.counters[D.CT_NMSG])
    full = R.msg_bear[:k].copy()
    E.sense(sim.W, sim.S, R, 500, np.int64(D.MSGS_BEARING_SIGN))
    sign = R.msg_bear[:k]
    assert k > 20 and np.array_equal(np.sign(full), np.sign(sign))
    assert set(np.abs(sign[(sign != full)])) == {1.0}
