"""Chapter 6's designed dynamics, per robot (methods.md Sections 6.2.2 and 6.3; the discussion of
Figure 6.4): a swarm behind schedule speeds up and collisions slow it; the new sleep system lets
brief avoidance pass after collections, sends a robot home on prolonged avoidance, and it sleeps
until H_sigma < H_h. docs/fidelity/ch6.md shows the traces these tests read."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
SPEED = ROOT / "models" / "ch6" / "speed.endo"
SLEEP = ROOT / "models" / "ch6" / "sleep.endo"


def _trace(model, scenario, robots, ticks, seed, params=None):
    import endocrine
    res = endocrine.run(str(model), scenario, robots=robots, ticks=ticks, seed=seed, trace=True, params=params or {})
    tr = res.trace
    df = tr if hasattr(tr, "columns") else tr.to_dataframe().reset_index()
    return {r: g.sort_values("tick").reset_index(drop=True) for r, g in df.groupby("robot")}


def _crowded(target, items=60):
    """Eight robots in a 4 m x 4 m box with a 1 m nest: far too few items delivered for the target
    (behind schedule), and crowded enough that the proximity ring (10 cm) fires."""
    from endocrine.lab.experiment import scenario_with
    return scenario_with("ch6/square", {"boundary.rect": [0.0, 0.0, 4.0, 4.0], "regions": [
        {"name": "nest", "kind": "nest", "rect": [0.0, 0.0, 4.0, 1.0]}],
        "items.count": items, "items.place": [[0.0, 1.0, 4.0, 4.0]], "robots.start": [0.2, 0.1, 3.8, 0.9],
        "demand.target_items": target})


def speed_facts(params=None, target=600, seed=3, items=20):
    """Per robot-tick of the speed system in the crowded box: the demand the robot left the nest
    with, H_s, its change, H_r, the commanded speed and whether it is outside the nest."""
    tr = _trace(SPEED, _crowded(target, items), 8, 2500, seed, params)
    rows = []
    for g in tr.values():
        d = g["memory:trip_demand"].to_numpy()
        hs = g["speed_h"].to_numpy()
        hr = g["return_h"].to_numpy()
        out = g["input:at_nest"].to_numpy() == 0
        rows.append((d[1:], hs[1:], np.diff(hs), hr[1:], g["output:speed"].to_numpy()[1:], out[1:]))
    return [np.concatenate(c) for c in zip(*rows)]


def collision_facts(params=None):
    d, hs, dhs, hr, speed, out = speed_facts(params)
    behind = out & (d > 0)
    busy, calm = behind & (hr > 30), behind & (hr < 1)
    return behind, busy, calm, d, hs, dhs, speed


def test_behind_schedule_speeds_up_and_collisions_slow_it():
    behind, busy, calm, d, hs, dhs, speed = collision_facts()
    assert behind.mean() > 0.4, "the constructed swarm must be behind schedule on most trips"
    # behind schedule: the speed hormone passes 10 and the robot drives faster than 35 cm/s
    assert (hs[behind] > 10).mean() > 0.8
    assert speed[behind].mean() > 40 and speed.max() > 49
    assert np.all(speed[hs < 10] == 35)
    # collisions slow it: with H_r above 30 the speed hormone falls on a good share of ticks,
    # with H_r at 0 it (almost) never does; and the swarm drives slower than without the inhibitor
    assert busy.sum() > 200 and calm.sum() > 200
    assert (dhs[busy] < 0).mean() > 0.1 and (dhs[calm] < 0).mean() < 0.02
    behind0, _, _, _, _, _, speed0 = collision_facts({"gamma_s2": 0.0})
    assert speed[behind].mean() < speed0[behind0].mean()


def test_ahead_of_schedule_keeps_the_efficient_speed():
    d, hs, dhs, hr, speed, out = speed_facts(target=20, items=60)
    assert out.sum() > 1000 and (d[out] < 0).mean() > 0.9
    trip = out & (d < 0)
    assert np.all(hs[trip] == 0) and np.all(speed[trip] == 35)


def test_speed_test_fails_without_the_collision_inhibitor():
    """The collision half of the first test can fail: with gamma_s2 = 0 collisions do not slow it."""
    behind, busy, calm, d, hs, dhs, speed = collision_facts({"gamma_s2": 0.0})
    assert busy.sum() > 200
    assert not (dhs[busy] < 0).mean() > 0.1


def sleep_episodes(params=None, seed=2):
    tr = _trace(SLEEP, "ch6/square", 20, 3000, seed, params)
    found = {"passed": 0, "returns": 0, "rests": 0, "woke_early": 0, "woke_on_time": 0, "returned_early": 0}
    for g in tr.values():
        st = g["state"].astype(str).to_numpy()
        av, hu, sl = g["avoidance"].to_numpy(), g["hunger"].to_numpy(), g["sleep"].to_numpy()
        avoiding = g["input:avoiding"].to_numpy() == 1
        for k in range(1, len(st)):
            # brief avoidance passes: avoiding while searching, hunger above avoidance
            if st[k - 1] == "search" and avoiding[k - 1] and st[k] == "search" and hu[k - 1] > 0:
                found["passed"] += 1
            if st[k - 1] == "search" and st[k] == "retreat":
                found["returns"] += 1
                found["returned_early"] += int(not av[k] > hu[k])     # the guard reads tick k's values
            if st[k - 1] != "rest" and st[k] == "rest":
                found["rests"] += 1
            if st[k - 1] == "rest" and st[k] != "rest":
                found["woke_on_time"] += int(sl[k] < hu[k])
                found["woke_early"] += int(not sl[k] < hu[k])
    return found


def test_sleep_lets_brief_avoidance_pass_and_sleeps_until_hunger_wins():
    f = sleep_episodes()
    assert f["passed"] > 100, f
    assert f["returns"] > 0 and f["returned_early"] == 0, f
    assert f["rests"] > 0 and f["woke_on_time"] > 0 and f["woke_early"] == 0, f


def test_sleep_test_fails_when_hunger_never_builds():
    """Without hunger's stimulus (gamma_h = 0) a robot goes home at nearly every avoidance: far
    fewer avoidance ticks pass in search."""
    base, broken = sleep_episodes(), sleep_episodes(params={"gamma_h": 0.0})
    assert broken["passed"] < base["passed"] / 2, (base, broken)
