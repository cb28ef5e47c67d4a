"""The Chapter 3 conditions of docs/fidelity.md side by side: 20 replicates each, seed 3.

    python docs/fidelity/ch3_conditions.py obstacles      # or corridor, maze, office

Prints median and quartiles of mapped_points at tick 1000 and at the scenario's final tick (8000
in the small arenas, 16000 in the large), and the median share of robot-time in the mapping
state, for System 1 at three thresholds, System 2, the readings of models/ch3/readings.toml
that change these runs (50 cm, ties, robots not occluding messages), the diagnostic System 2
limits, and the random baseline.
"""
import sys

import endocrine
from endocrine.lab.experiment import scenario_with

THROUGH = {"sensors.rab_occluded_by_robots": False}      # the rab_through_robots reading
CONDITIONS = [("System 1, Th_b 100", "models/ch3/system1.endo", {"Th_b": 100}, {}),
              ("System 1, Th_b 150", "models/ch3/system1.endo", {"Th_b": 150}, {}),
              ("System 1, Th_b 300", "models/ch3/system1.endo", {"Th_b": 300}, {}),
              ("System 1, Th_b 100, robot_close_50cm", "models/ch3/system1.endo", {"Th_b": 100, "diameter": 50}, {}),
              ("System 1, Th_b 100, rab_through_robots", "models/ch3/system1.endo", {"Th_b": 100}, THROUGH),
              ("System 2", "models/ch3/system2.endo", {}, {}),
              ("System 2, robot_close_50cm", "models/ch3/system2.endo", {"diameter": 50}, {}),
              ("System 2, ties_literal", "models/ch3/system2.endo", {"ties_stimulate": False}, {}),
              ("System 2, rab_through_robots", "models/ch3/system2.endo", {}, THROUGH),
              ("System 2, U_lim 150, L_lim 50 (a diagnostic)", "models/ch3/system2.endo", {"U_lim": 150, "L_lim": 50}, {}),
              ("random baseline", "models/ch3/random_baseline.endo", {}, {}),
              ("random baseline, rab_through_robots", "models/ch3/random_baseline.endo", {}, THROUGH)]


def _q(x):
    return f"{x.median():.0f} ({x.quantile(.25):.0f}-{x.quantile(.75):.0f})"


def main(env: str = "obstacles", trials: int = 20, only: str = ""):
    print(f"| condition, {trials} replicates, {env} | mapped at tick 1000 (median, IQR) | at the end | time in mapping |\n"
          "|---|---:|---:|---:|")
    for label, model, params, sets in CONDITIONS:
        if only and not any(o in label for o in only.split(",")):
            continue
        r = endocrine.run(model, scenario_with(f"ch3/{env}", sets), trials=int(trials), seed=3, params=params)
        s = r.series
        at = s[(s.metric == "mapped_points") & (s.tick == 1000)].value
        f = r.final
        col = "time:mapping" if "time:mapping" in f else "time:map"        # the baseline's state is `map`
        mapping = f[col].median()
        print(f"| {label} | {_q(at)} | {_q(f.mapped_points)} | {100 * mapping:.0f} % |", flush=True)


if __name__ == "__main__":
    main(*sys.argv[1:4])
