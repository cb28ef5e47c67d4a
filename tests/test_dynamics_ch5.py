"""Chapter 5's designed dynamics on a constructed scene (issue 24, item 2; docs/fidelity/ch5.md).

The thesis (Section 5.2, Figure 5.1): a robot that is out-performed by the others in its area
receives larger preference values for that area than its own, E_stim raises its preference
for the other area, and it changes area; a robot that keeps collecting receives no larger
values, its other preferences decay and it keeps its area.

The scene: two areas either side of a nest, items in both; three "fast" robots and one "slow"
robot, which is as fast as the others in area 1 but crawls in area 0. Every robot starts for
area 0 (the tie rule 'first area', to build the scene). The slow robot must move to area 1
and stay; the fast robots, collecting, must keep area 0. Without E_stim (gamma_2 = 0, the
reading that removes the comparison) the slow robot stays in area 0: the test can fail.
"""
import numpy as np
import pytest

import endocrine
from endocrine.sim.scenario import Scenario
from conftest import ROOT

HIBAS = ROOT / "models/ch5/hibas.endo"
TICKS = 4000


def scene() -> Scenario:
    return Scenario.model_validate({
        "name": "ch5_outperformed", "ticks": TICKS, "sample_every": 100, "stop": "never",
        "boundary": {"rect": [0.0, 0.0, 4.0, 10.0]},
        "regions": [
            {"name": "left", "kind": "area", "floor": "sand", "rect": [0.0, 0.0, 4.0, 4.0]},
            {"name": "nest", "kind": "nest", "rect": [0.0, 4.0, 4.0, 6.0]},
            {"name": "right", "kind": "area", "floor": "wood", "rect": [0.0, 6.0, 4.0, 10.0]}],
        "items": {"per_region": {"left": 60, "right": 60}, "respawn": True},
        "robots": {"count": 4, "start": [0.5, 4.3, 3.5, 5.7], "radius": 0.085, "speed": 20.0,
                   "types": {"fast": {"count": 3, "floor_speed": {"sand": 25.0, "wood": 25.0}},
                             "slow": {"count": 1, "floor_speed": {"sand": 3.0, "wood": 25.0}}}},
        "sensors": {"avoid_range": 0.5, "contact_range": 0.1, "camera": 2.0, "rab": 5.0}})


def areas(params: dict, seed: int):
    """The area each robot heads to or works in, every tick (robot 3 is the slow one)."""
    ctl = endocrine.compile_model(HIBAS)
    res = endocrine.run(ctl, scene(), trials=1, seed=seed, params={"tie": 0, **params}, trace=True)
    tr = res.trace
    return tr["output:target_area"].values.astype(int), tr   # (tick, robot)


@pytest.mark.parametrize("seed", [1, 2])
def test_outperformed_robot_moves_and_collecting_robots_stay(seed):
    target, tr = areas({}, seed)
    assert (target[1] == 0).all()                      # the scene: every robot starts for area 0
    slow = target[:, 3]
    moved = np.flatnonzero(slow == 1)
    assert moved.size and moved[0] < TICKS // 2, "the out-performed robot never chose area 1"
    # it builds preference for area 1 through E_stim before it moves (Figure 5.1)
    p = tr["preference[1]"].values[:, 3]
    assert p[moved[0]] > tr["preference[0]"].values[moved[0] - 1, 3]
    # and it keeps area 1 once there (nobody out-performs it there)
    assert (slow[-TICKS // 4:] == 1).mean() > 0.9
    # the robots that keep collecting keep area 0 most of the run
    for r in range(3):
        assert (target[TICKS // 4:, r] == 0).mean() > 0.75, f"fast robot {r} left area 0"


def test_without_e_stim_the_outperformed_robot_stays():
    """The same scene without E_stim (gamma_2 = 0): nothing raises the slow robot's preference
    for area 1, so it keeps going back to area 0 (the assertion above fails)."""
    target, _ = areas({"gamma_2": 0.0}, 1)
    assert (target[TICKS // 2:, 3] == 0).mean() > 0.9


def test_clamped_at_h_sat_the_collecting_slow_robot_is_not_told_apart():
    """The diagnosis of issue 24 (docs/fidelity/ch5.md): with H_x clamped at H_sat = 100 (the
    reading `clamp_at_hsat`), the slow robot still collects now and then, one item lifts H_x by
    up to ~92, and it sits at 100 beside the fast robots: nobody transmits a larger value, E_stim
    stops, and it ends the run back in area 0."""
    target, tr = areas({"pref_max": 100}, 1)
    assert (target[-TICKS // 4:, 3] == 0).mean() > 0.9
    assert (tr["preference[0]"].values[-TICKS // 4:, 3] == 100).mean() > 0.9
