"""The Chapter 5 trace plots of docs/fidelity/ch5.md, from real simulations with fixed seeds.

    python docs/fidelity/make_ch5.py            # writes docs/images/fidelity/ch5_*.png

1. ch5_outperformed.png: the constructed scene of tests/test_dynamics_ch5.py (three fast robots
   and one slow robot, all starting for area 0; seed 1): the slow robot's preferences and the
   area it works in, beside a fast robot's, under the default reading and with H_x clamped at
   H_sat (the reading `clamp_at_hsat`).
2. ch5_two_area_robot.png: Experiment 5.1 (ch5/two_area, 14 robots, seed 1), robot 7 (a grass
   wheel), under the default and under the model and engine as they were before issue 24.
"""
from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import endocrine  # noqa: E402
from endocrine.lab.experiment import scenario_with  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))
from test_dynamics_ch5 import scene  # noqa: E402

OUT = ROOT / "docs/images/fidelity"
HIBAS = ROOT / "models/ch5/hibas.endo"
BEFORE = {"estim_exploring": 0, "tie": 0, "pref_max": 100, "pref_init": 0}
#: and the engine before issue 24: messages passed through robots
BEFORE_SET = {"sensors.rab_occluded_by_robots": False}


def panel(ax, tr, robot, title, areas=("area 0", "area 1")):
    x = tr.sel(robot=robot)
    t = x["time"].values
    for k, name in enumerate(areas):
        ax.plot(t, x[f"preference[{k}]"].values, lw=1, label=f"H_x, {name}")
    ax.plot(t, x["collision_h"].values, lw=0.6, color="#999999", label="H_c")
    top = max(110.0, float(np.nanmax([x[f"preference[{k}]"].values.max() for k in range(len(areas))])) * 1.05)
    tgt = x["output:target_area"].values
    ax.fill_between(t, 0, top, where=tgt == 1, color="#ffcc80", alpha=0.35, lw=0, label=f"heading to / in {areas[1]}")
    picks = t[x["input:picked_up"].values > 0]
    ax.plot(picks, np.full(picks.shape, top * 0.97), "v", ms=4, color="k", label="item picked up")
    ax.set_ylim(0, top)
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("time (s)")


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    ctl = endocrine.compile_model(HIBAS)
    fig, axes = plt.subplots(2, 2, figsize=(11, 6.5), sharex=True)
    for row, (label, params) in enumerate((("default", {}), ("H_x clamped at H_sat = 100", {"pref_max": 100}))):
        tr = endocrine.run(ctl, scene(), seed=1, params={"tie": 0, **params}, trace=[0, 3]).trace
        panel(axes[row, 0], tr, 3, f"slow robot (3 cm/s in area 0), {label}")
        panel(axes[row, 1], tr, 0, f"a fast robot, {label}")
    axes[0, 0].legend(fontsize=7, loc="upper left")
    fig.suptitle("Constructed scene (tests/test_dynamics_ch5.py), seed 1: all start for area 0", fontsize=10)
    fig.tight_layout()
    fig.savefig(OUT / "ch5_outperformed.png", dpi=110)
    plt.close(fig)

    fig, axes = plt.subplots(2, 1, figsize=(11, 6.5), sharex=True)
    for ax, (label, params, sets) in zip(axes, (("default", {}, {}), ("before issue 24", BEFORE, BEFORE_SET))):
        tr = endocrine.run(ctl, scenario_with("ch5/two_area", sets), seed=1, params=params, trace=[7]).trace
        panel(ax, tr, 7, f"two_area, robot 7 (grass wheel; area 0 = grass, area 1 = wood), {label}",
              areas=("grass", "wood"))
    axes[0].legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    fig.savefig(OUT / "ch5_two_area_robot.png", dpi=110)
    plt.close(fig)
    print("wrote", OUT / "ch5_outperformed.png", OUT / "ch5_two_area_robot.png")


if __name__ == "__main__":
    main()
