"""How far apart must the wheels be for HIBAS to categorise? A diagnosis, not a reading: in
Experiment 5.1 (ch5/two_area) each wheel's speed on the *other* type's floor is set to a
fraction f of the suited wheel's speed there (Table 5.2 has f = 18.8/21.1 = 0.89 on grass and
24.6/30.9 = 0.80 on wood), and HIBAS (default reading) is compared with random arbitration on
correct categorisation at 500 s and 1000 s.

    python docs/fidelity/ch5_contrast.py --reps 10
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import endocrine
from endocrine.sim.scenario import load
from endocrine.lab.stats import compare

ROOT = Path(__file__).resolve().parents[2]


def scenario(f: float):
    data = load("ch5/two_area").model_dump()
    data["robots"]["types"]["wood_wheel"]["floor_speed"]["grass"] = 21.1 * f
    data["robots"]["types"]["grass_wheel"]["floor_speed"]["wood"] = 30.9 * f
    return type(load("ch5/two_area")).model_validate(data)


def correct(res, tick):
    s = res.series
    c = s[(s.metric == "correct_pct") & (s.tick == tick)]
    return c.sort_values("replicate")["value"].tolist()


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--reps", type=int, default=10)
    ap.add_argument("--seed", type=int, default=5)
    a = ap.parse_args()
    hib = endocrine.compile_model(ROOT / "models/ch5/hibas.endo")
    rnd = endocrine.compile_model(ROOT / "models/ch5/random_baseline.endo")
    print("| f | HIBAS correct % at 500 s | random | p (500 s) | A | HIBAS at 1000 s | random | p (1000 s) | A |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for f in (0.8, 0.5, 0.25):
        sc = scenario(f)
        h = endocrine.run(hib, sc, trials=a.reps, seed=a.seed)
        r = endocrine.run(rnd, sc, trials=a.reps, seed=a.seed)
        m = compare(correct(h, 5000), correct(r, 5000), "hibas", "random", "correct_pct").to_json()
        c = compare(correct(h, 10000), correct(r, 10000), "hibas", "random", "correct_pct").to_json()
        print(f"| {f:g} | {m['median_a']:.1f} | {m['median_b']:.1f} | {m['p']:.3g} | {m['A']:.2f} | "
              f"{c['median_a']:.1f} | {c['median_b']:.1f} | {c['p']:.3g} | {c['A']:.2f} |")


if __name__ == "__main__":
    main()
