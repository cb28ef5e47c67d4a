"""The Chapter 3 conditions of docs/fidelity.md side by side: 20 replicates each, seed 3.

    python docs/fidelity/ch3_conditions.py obstacles      # or corridor, maze, office

Prints median and quartiles of mapped_points at the scenario's final tick (8000 in the small
arenas, 16000 in the large) for System 1 at three thresholds, System 2, two readings of each
(models/ch3/readings.toml) and the random baseline.
"""
import sys

import endocrine

CONDITIONS = [("System 1, Th_b 100", "models/ch3/system1.endo", {"Th_b": 100}),
              ("System 1, Th_b 150", "models/ch3/system1.endo", {"Th_b": 150}),
              ("System 1, Th_b 300", "models/ch3/system1.endo", {"Th_b": 300}),
              ("System 1, Th_b 100, robot_close_50cm", "models/ch3/system1.endo", {"Th_b": 100, "diameter": 50}),
              ("System 2", "models/ch3/system2.endo", {}),
              ("System 2, robot_close_50cm", "models/ch3/system2.endo", {"diameter": 50}),
              ("System 2, ties_literal", "models/ch3/system2.endo", {"ties_stimulate": False}),
              ("random baseline", "models/ch3/random_baseline.endo", {})]


def main(env: str = "obstacles", trials: int = 20):
    print(f"| condition, {trials} replicates, {env} | mapped (median, IQR) |\n|---|---:|")
    for label, model, params in CONDITIONS:
        f = endocrine.run(model, f"ch3/{env}", trials=trials, seed=3, params=params, workers=2).final
        m = f.mapped_points
        print(f"| {label} | {m.median():.0f} ({m.quantile(.25):.0f}-{m.quantile(.75):.0f}) |", flush=True)


if __name__ == "__main__":
    main(*sys.argv[1:2])
