"""Chapter 6's preference combinations (Section 6.4) with robots occluding messages (the default)
and without (`rab_through_robots`), side by side (small counts).

    python docs/fidelity/ch6_combinations.py [REPS] [TARGETS]    # e.g. 10 50,100,150

For each combination (preference = Chapter 5's HIBAS, + sleep, + speed, + both), item target and
reading: medians over REPS replicates (seed 6, the protocol's) of items delivered, food per
energy, the share of the target met and correct categorisation at the end; the same seeds under
both readings. These are the only Chapter 6 models that send messages. Markdown on stdout.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

import endocrine
from endocrine.lab.experiment import scenario_with

ROOT = Path(__file__).resolve().parents[2]
COMBOS = [("preference", "models/ch5/hibas.endo"), ("pref_sleep", "models/ch6/pref_sleep.endo"),
          ("pref_speed", "models/ch6/pref_speed.endo"), ("amalgamation", "models/ch6/amalgamation.endo")]
READINGS = [("default", {}), ("rab_through_robots", {"sensors.rab_occluded_by_robots": False})]


def main() -> None:
    reps = int(sys.argv[1]) if len(sys.argv) > 1 else 10
    targets = [int(x) for x in sys.argv[2].split(",")] if len(sys.argv) > 2 else [50, 100, 150]
    print(f"| target | combination | reading | items | FPE | target met | correct % |")
    print("|---:|---|---|---:|---:|---:|---:|")
    ctls = {n: endocrine.compile_model(str(ROOT / p)) for n, p in COMBOS}
    for target in targets:
        for name, _ in COMBOS:
            for rname, sets in READINGS:
                sc = scenario_with("ch6/two_terrain", {"demand.target_items": target, **sets})
                f = endocrine.run(ctls[name], sc, trials=reps, seed=6).final
                print(f"| {target} | {name} | {rname} | {np.median(f.items_delivered):g} | "
                      f"{np.median(f.food_per_energy):.4f} | {np.median(f.target_pct):.0f}% | "
                      f"{np.median(f.correct_pct):.1f} |", flush=True)


if __name__ == "__main__":
    main()
