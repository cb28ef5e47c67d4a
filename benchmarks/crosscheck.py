"""Our simulator's side of the ARGoS cross-check (docs/simulator.md, "Cross-simulator check"):
the Chapter 4 sleep model in the octagon (10 robots, avoid_range 0.5 m and 0.1 m) and the
Chapter 5 HIBAS model in the two-area arena (14 robots), 12 replicates each; prints markdown.

    python benchmarks/crosscheck.py
"""
from __future__ import annotations

import numpy as np

import endocrine
from endocrine.sim.runner import Simulation, final_metrics
from endocrine.sim.scenario import Scenario, load


def with_keys(name: str, **sensors) -> Scenario:
    sc = load(name)
    data = sc.model_dump()
    data["sensors"].update(sensors)
    return Scenario.model_validate(data)


def row(label, sim, reps):
    finals = [final_metrics(sim, r) for r in reps]
    col = lambda k: np.array([f[k] for f in finals], dtype=float)
    states = sim.ctl.layout.states
    share = ", ".join(f"{s} {100 * col(f'time:{s}').mean():.1f} %" for s in states)
    extra = f" | {col('correct_pct').mean():.1f}" if "correct_pct" in finals[0] and sim.scenario.areas else " | -"
    return (f"| {label} | {col('items_delivered').mean():.1f} ± {col('items_delivered').std(ddof=1):.1f} "
            f"({col('items_delivered').min():.0f}-{col('items_delivered').max():.0f}) | "
            f"{col('energy_efficiency').mean():.4f} | {col('carrying_end').mean():.1f} | "
            f"{col('blocked_pct').mean():.1f} %{extra} | {share} |")


def main():
    print("| condition | items delivered (mean ± sd, range) | efficiency (Eq. 4.6) | carrying at end | "
          "blocked | correct % (Ch5) | share of robot-time |")
    print("|---|---|---|---|---|---|---|")
    ch4 = endocrine.compile_model("models/ch4/sleep.endo")
    for rng in (0.5, 0.1):
        sim = Simulation(ch4, with_keys("ch4/octagon", avoid_range=rng), robots=10)
        print(row(f"Ch4 octagon, 10 robots, avoid_range {rng} m", sim, sim.run(seed=1, replicates=12, workers=2)))
    ch5 = endocrine.compile_model("models/ch5/hibas.endo")
    sim = Simulation(ch5, load("ch5/two_area"))
    print(row("Ch5 two areas, 14 robots", sim, sim.run(seed=1, replicates=12, workers=2)))


if __name__ == "__main__":
    main()
