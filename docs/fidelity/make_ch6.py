"""Chapter 6's designed dynamics as trace plots (docs/fidelity/ch6.md), from real simulations.

    python docs/fidelity/make_ch6.py

writes docs/images/fidelity/ch6_speed.png (one robot of the speed system, the analogue of the
thesis' Figure 6.4, at item targets 100 and 150 in the square arena), ch6_speed_crowded.png
(the crowded box of tests/test_dynamics_ch6.py) and ch6_sleep.png (one robot of the new sleep
system). Seeds are fixed; the numbers printed are quoted in ch6.md."""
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
OUT = ROOT / "docs" / "images" / "fidelity"
sys.path.insert(0, str(ROOT / "tests"))


def trace(model, scenario, robots=None, ticks=None, seed=1, params=None, which=(0,)):
    res = endocrine.run(str(ROOT / model), scenario, robots=robots, ticks=ticks, seed=seed, trace=list(which),
                        params=params or {})
    tr = res.trace
    df = tr if hasattr(tr, "columns") else tr.to_dataframe().reset_index()
    return res, {r: g.sort_values("tick").reset_index(drop=True) for r, g in df.groupby("robot")}


def speed_panel(ax, g, title):
    t = g["tick"].to_numpy()
    ax.plot(t, g["speed_h"], color="C0", label="H_s (speed hormone)")
    ax.plot(t, g["return_h"], color="C2", label="H_r (return hormone)")
    ax.plot(t, g["output:speed"], color="C3", lw=0.8, label="commanded speed (cm/s)")
    ax2 = ax.twinx()
    ax2.plot(t, g["memory:trip_demand"], color="k", lw=0.8, ls="--", label="D read at the nest (items/tick)")
    ax2.axhline(0, color="0.6", lw=0.5)
    late = g["memory:trip_demand"].to_numpy()[t > 50]
    top = max(0.02, 1.1 * float(np.abs(late).max())) if late.size else 0.02
    ax2.set_ylim(-top, top)
    ax2.set_ylabel("D (items per tick)")
    nest = g["input:at_nest"].to_numpy() == 1
    ax.fill_between(t, 0, 100, where=nest, color="0.85", step="mid", label="in the nest")
    ax.set_ylim(0, 105)
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("tick (0.1 s)")
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, fontsize=6, loc="upper left")


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(2, 1, figsize=(9, 7))
    for ax, target in zip(axes, (100, 150)):
        res, tr = trace("models/ch6/speed.endo", scenario_with("ch6/square", {"demand.target_items": target}), seed=1)
        g = tr[0]
        print(f"square, target {target}: {int(res.final.items_delivered[0])} items by tick {int(res.final.stop_tick[0])}; "
              f"robot 0 H_s max {g['speed_h'].max():.1f}, H_r max {g['return_h'].max():.1f}, "
              f"speed max {g['output:speed'].max():.1f} cm/s")
        speed_panel(ax, g, f"Speed system, robot 0, square arena, 20 robots, item target {target} (seed 1)")
    fig.tight_layout()
    fig.savefig(OUT / "ch6_speed.png", dpi=110)
    plt.close(fig)

    from test_dynamics_ch6 import _crowded
    res, tr = trace("models/ch6/speed.endo", _crowded(600, 20), robots=8, ticks=2500, seed=3, which=range(8))
    # the two robots that leave the nest most often (the test's scene: items 20, target 600)
    trips = {r: int(((g["input:at_nest"].to_numpy()[:-1] == 1) & (g["input:at_nest"].to_numpy()[1:] == 0)).sum())
             for r, g in tr.items()}
    show = sorted(trips, key=lambda r: -trips[r])[:2]
    print("crowded box, trips per robot:", trips)
    fig, axes = plt.subplots(2, 1, figsize=(9, 7))
    for ax, r in zip(axes, show):
        speed_panel(ax, tr[r], f"Speed system, robot {r}, crowded 4 m box, 8 robots, behind schedule (seed 3)")
        print(f"crowded box, robot {r}: H_s max {tr[r]['speed_h'].max():.1f}, H_r max {tr[r]['return_h'].max():.1f}")
    fig.tight_layout()
    fig.savefig(OUT / "ch6_speed_crowded.png", dpi=110)
    plt.close(fig)

    res, tr = trace("models/ch6/sleep.endo", "ch6/square", robots=10, ticks=3000, seed=2, which=(0,))
    g = tr[0]
    t = g["tick"].to_numpy()
    fig, ax = plt.subplots(figsize=(9, 4))
    ax.plot(t, g["avoidance"], color="C1", label="H_A (avoidance)")
    ax.plot(t, g["hunger"], color="C2", label="H_h (hunger)")
    ax.plot(t, g["sleep"], color="C0", label="H_sigma (sleep)")
    st = g["state"].astype(str).to_numpy()
    for name, col in (("rest", "0.8"), ("retreat", "#f4c7c3")):
        ax.fill_between(t, 0, ax.get_ylim()[1], where=st == name, color=col, step="mid", label=f"state {name}")
    ax.set_xlabel("tick (0.1 s)")
    ax.set_title("New sleep system (Eq. 6.8, 6.9), robot 0, square arena, 10 robots, target 100 (seed 2)", fontsize=9)
    ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(OUT / "ch6_sleep.png", dpi=110)
    plt.close(fig)
    print("sleep robot 0: states", {s: int((st == s).sum()) for s in np.unique(st)})


if __name__ == "__main__":
    main()
