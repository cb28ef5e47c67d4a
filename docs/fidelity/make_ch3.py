"""Chapter 3's designed dynamics, one robot's trace (docs/fidelity.md, Chapter 3).

    python docs/fidelity/make_ch3.py      # writes docs/images/fidelity/ch3_*.png

Two robots a metre apart, both heading north, in an empty 10 m box with avoidance off
(avoid_range 1 cm): the scene of tests/test_dynamics_ch3.py. Left: robot 0's cells (its
neighbour is on its right); right: both paths, under the default reading (ties stimulate)
and read literally.
"""
import math
from pathlib import Path

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import endocrine  # noqa: E402
from endocrine.sim.runner import Simulation  # noqa: E402
from endocrine.sim.scenario import Scenario  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "docs" / "images" / "fidelity"


def pair_run(params):
    ctl = endocrine.compile_model(ROOT / "models/ch3/fixed_d.endo", params=params)
    sc = Scenario.model_validate({"name": "pair", "ticks": 200, "sample_every": 50,
                                  "boundary": {"rect": [0, 0, 10, 10]},
                                  "robots": {"count": 2, "start": [1, 1, 9, 9]},
                                  "sensors": {"avoid_range": 0.01, "contact_range": 0.01, "rab": 5.0}})
    sim = Simulation(ctl, sc)
    orig = sim._replicate_arrays

    def placed(k, seed):
        R, st, cap = orig(k, seed)
        R.x[0], R.y[0], R.th[0] = 5.0, 5.0, math.pi / 2
        R.x[1], R.y[1], R.th[1] = 6.0, 5.0, math.pi / 2
        return R, st, cap
    sim._replicate_arrays = placed
    r = sim.run_replicate(0, 0, trace_ids=(0, 1), path_every=1)
    cols = sim.trace_columns()
    return r, {c: r.trace[:, 0, cols.index(c)] for c in ("H_L", "H_R", "output:left_wheel", "output:right_wheel")}


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.2), constrained_layout=True)
    for params, style, label in (({}, "-", "ties stimulate (default)"), ({"ties_stimulate": False}, ":", "read literally")):
        r, c = pair_run(params)
        t = range(len(c["H_L"]))
        ax.plot(t, c["H_L"], style, color="#1b9e77", label=f"H_L, {label}")
        ax.plot(t, c["H_R"], style, color="#d95f02", label=f"H_R, {label}")
        P = r.paths[:200]
        for i, col in ((0, "#7570b3"), (1, "#e7298a")):
            bx.plot(P[:, i, 0], P[:, i, 1], style, color=col, label=f"robot {i}, {label}")
            bx.plot(P[0, i, 0], P[0, i, 1], "o", color=col)
    ax.set_xlabel("tick (0.1 s)")
    ax.set_ylabel("hormone value")
    ax.set_title("Robot 0's cells: its neighbour is on its right")
    ax.legend(fontsize=8)
    bx.set_aspect("equal")
    bx.set_xlabel("x (m)")
    bx.set_ylabel("y (m)")
    bx.set_title("Paths over 20 s (dots: start, both heading north)")
    bx.legend(fontsize=8, loc="upper left")
    fig.savefig(OUT / "ch3_pair.png", dpi=110)
    print("wrote", OUT / "ch3_pair.png")


if __name__ == "__main__":
    main()
