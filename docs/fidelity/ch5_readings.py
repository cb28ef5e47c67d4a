"""Chapter 5 (HIBAS) under every reading of models/ch5/readings.toml, side by side with the
random baseline: correct categorisation at 500 s and at the end (1000 s), its mean over the
run, items delivered, and the rank-sum test against random at the end.

    python docs/fidelity/ch5_readings.py --reps 20 --out /tmp/ch5_readings.json

(the random baseline sends no messages: it runs once per scenario, under the default keys)

prints a markdown table (docs/fidelity/ch5.md quotes it). Every number comes from
``endocrine.run`` with the given seed; nothing is tuned.
"""
from __future__ import annotations

import argparse
import json
import tomllib
from pathlib import Path

import numpy as np

import endocrine
from endocrine.lab.experiment import scenario_with
from endocrine.lab.stats import compare

ROOT = Path(__file__).resolve().parents[2]
HIBAS = ROOT / "models/ch5/hibas.endo"
RANDOM = ROOT / "models/ch5/random_baseline.endo"
#: not a reading (it differs in five points): the model and the engine as they were before issue 24
#: (messages then passed through robots)
EXTRA = [{"name": "before_issue24", "params": {"estim_exploring": 0, "tie": 0, "pref_max": 100, "pref_init": 0},
          "set": {"sensors.rab_occluded_by_robots": False}}]


def summary(res) -> dict:
    s = res.series
    c = s[s.metric == "correct_pct"].pivot(index="replicate", columns="tick", values="value")
    return {"final": c[c.columns.max()].tolist(), "at500": c[5000].tolist() if 5000 in c.columns else [],
            "mean": c.mean(axis=1).tolist(), "items": res.final["items_delivered"].tolist()}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--reps", type=int, default=20)
    ap.add_argument("--seed", type=int, default=5)
    ap.add_argument("--scenarios", default="two_area,three_area")
    ap.add_argument("--only", default="", help="comma-separated reading names")
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args()
    readings = tomllib.loads((ROOT / "models/ch5/readings.toml").read_text())["reading"] + EXTRA
    if a.only:
        readings = [r for r in readings if r["name"] in a.only.split(",")]
    hib = endocrine.compile_model(HIBAS)
    rnd = endocrine.compile_model(RANDOM)
    out = {}
    for scen in a.scenarios.split(","):
        base = summary(endocrine.run(rnd, f"ch5/{scen}", trials=a.reps, seed=a.seed))
        out[(scen, "random")] = base
        for r in readings:
            sc = scenario_with(f"ch5/{scen}", r.get("set", {}))
            out[(scen, r["name"])] = summary(endocrine.run(hib, sc, trials=a.reps, seed=a.seed,
                                                           params=r.get("params", {})))
    rows = ["| scenario | reading | correct % at 500 s | correct % at 1000 s | mean correct % | items | "
            "p vs random (1000 s) | A |", "|---|---|---:|---:|---:|---:|---:|---:|"]
    for (scen, name), v in out.items():
        b = out[(scen, "random")]
        if name == "random":
            p, A = "-", "-"
        else:
            c = compare(v["final"], b["final"], name, "random", "correct_pct", True).to_json()
            p, A = ("-" if c["p"] is None else f"{c['p']:.3g}"), f"{c['A']:.2f}"
        rows.append(f"| {scen} | {name} | {np.median(v['at500']):.1f} | {np.median(v['final']):.1f} | "
                    f"{np.mean(v['mean']):.1f} | {np.median(v['items']):.0f} | {p} | {A} |")
    print("\n".join(rows))
    if a.out:
        a.out.write_text(json.dumps({f"{s}/{n}": v for (s, n), v in out.items()}, indent=1))


if __name__ == "__main__":
    main()
