"""Our simulator's side of the ARGoS cross-check (docs/simulator.md, "Cross-simulator check";
the ARGoS side is docs/argos-crosscheck.md): the Chapter 4 sleep model in the octagon (10
robots, avoid_range 0.5 m and 0.1 m) and the Chapter 5 HIBAS model in the two-area arena (7 + 7
robots, items not replaced), 12 replicates each from seed 1; prints markdown.

    python benchmarks/crosscheck.py [--only ch4|ch4-0.5|ch4-0.1|ch5] [--replicates N]
                                    [--param NAME=VALUE ...] [--workers W]

``--param`` overrides a model parameter (a reading) in every model that declares it, as
``examples/argos/run_reading.py --param`` does on the ARGoS side.
"""
from __future__ import annotations

import argparse
import sys
import time

import numpy as np

import endocrine
from endocrine.sim.engine import metrics as E
from endocrine.sim.runner import Simulation, final_metrics
from endocrine.sim.scenario import Scenario, load

CONDITIONS = {
    "ch4-0.5": ("Ch4 octagon, 10 robots, avoid_range 0.5 m", "models/ch4/sleep.endo", "ch4/octagon", 10, {"avoid_range": 0.5}),
    "ch4-0.1": ("Ch4 octagon, 10 robots, avoid_range 0.1 m", "models/ch4/sleep.endo", "ch4/octagon", 10, {"avoid_range": 0.1}),
    "ch5": ("Ch5 two areas, 7 + 7 robots", "models/ch5/hibas.endo", "ch5/two_area", None, {}),
}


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
    d = col("items_delivered")
    if sim.scenario.areas:
        k = E.METRICS.index("correct_pct")
        over_run = np.array([r.samples[:, k].mean() for r in reps])
        extra = f" | {col('correct_pct').mean():.1f} / {over_run.mean():.1f}"
    else:
        extra = " | -"
    # items delivered at half the run's length (samples every sample_every ticks)
    k_items, k_tick = E.METRICS.index("items_delivered"), E.METRICS.index("tick")
    half = sim.n_ticks // 2
    mid = np.array([r.samples[r.samples[:, k_tick] <= half][-1, k_items] if len(r.samples) else np.nan for r in reps])
    line = (f"| {label} | {d.mean():.1f} ± {d.std(ddof=1):.1f} ({d.min():.0f}-{d.max():.0f}) | {np.nanmean(mid):.1f} | "
            f"{col('energy_efficiency').mean():.4f} | {col('carrying_end').mean():.1f} | "
            f"{col('blocked_pct').mean():.1f} %{extra} | {share} |")
    return line, " ".join(f"{x:.0f}" for x in d)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", choices=["ch4", *CONDITIONS], help="run one condition (ch4: both ranges)")
    ap.add_argument("--replicates", type=int, default=12)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--param", action="append", default=[], metavar="NAME=VALUE", help="override a model parameter")
    args = ap.parse_args(argv)
    overrides = {}
    for p in args.param:
        name, eq, value = p.partition("=")
        v = value.strip().lower()
        try:
            overrides[name] = 1.0 if v == "true" else 0.0 if v == "false" else float(value)
        except ValueError:
            sys.exit(f"crosscheck.py: --param wants NAME=VALUE with a number, got '{p}'")
        if not eq or not name:
            sys.exit(f"crosscheck.py: --param wants NAME=VALUE, got '{p}'")
    keys = [k for k in CONDITIONS if not args.only or k == args.only or (args.only == "ch4" and k.startswith("ch4"))]
    print("| condition | items delivered (mean ± sd, range) | at half time | efficiency (Eq. 4.6) | carrying at end | "
          "blocked | correct % at end / mean over the run (Ch5) | share of robot-time |")
    print("|---|---|---|---|---|---|---|---|")
    per_seed = []
    for key in keys:
        label, model, scenario, robots, sensors = CONDITIONS[key]
        m = endocrine.load_model(model)
        declared = {q.name for q in m.params}
        mine = {k: v for k, v in overrides.items() if k in declared}
        try:
            ctl = endocrine.compile_model(m, params=mine)
        except ValueError as e:
            sys.exit(f"crosscheck.py: {model}: {e}")
        sim = Simulation(ctl, with_keys(scenario, **sensors) if sensors else load(scenario), robots=robots)
        t0 = time.perf_counter()
        reps = sim.run(seed=1, replicates=args.replicates, workers=args.workers)
        wall = time.perf_counter() - t0
        if mine:
            label += " (" + ", ".join(f"{k}={v:g}" for k, v in mine.items()) + ")"
        line, seeds = row(label, sim, reps)
        print(line, flush=True)
        per_seed.append(f"- {label}: items delivered per seed: {seeds} ({wall:.0f} s wall)")
    print()
    print("\n".join(per_seed))


if __name__ == "__main__":
    main()
