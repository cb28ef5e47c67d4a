#!/usr/bin/env python3
"""The tables of docs/argos-crosscheck.md from a results folder of run_replicates.sh or
run_reading.py (its summary.csv and timeseries_<seed>.csv), as markdown.

    python examples/argos/summarise.py examples/argos/results/hibas_two_area [--items 100]
"""
from __future__ import annotations

import argparse
import csv
import statistics
import sys
from pathlib import Path

ROWS = [  # column of summary.csv, label, format
    ("delivered", "delivered", "{:.1f}"),
    ("delivered_area0", "delivered from grass (area 0)", "{:.1f}"),
    ("delivered_area1", "delivered from wood (area 1)", "{:.1f}"),
    ("picked", "picked", "{:.1f}"),
    ("carrying_at_end", "carrying at end", "{:.1f}"),
    ("energy_consumed", "energy consumed", "{:.1f}"),
    ("efficiency", "efficiency (Eq. 4.6)", "{:.4f}"),
    ("correct_at_end", "correctly categorised at the end", "{:.3f}"),
    ("correct_mean", "correctly categorised, mean over the run", "{:.3f}"),
    ("blocked_s", "blocked (robot-s)", "{:.1f}"),
    ("avoiding_s", "avoiding (robot-s)", "{:.1f}"),
    ("contact_s", "contact / collision input on (robot-s)", "{:.1f}"),
]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("folder")
    args = ap.parse_args(argv)
    d = Path(args.folder)
    if not (d / "summary.csv").is_file():
        print(f"summarise.py: no {d / 'summary.csv'} (run run_replicates.sh or run_reading.py first)", file=sys.stderr)
        return 2
    rows = list(csv.DictReader(open(d / "summary.csv")))
    rows.sort(key=lambda r: int(r["seed"]))
    seeds = [int(r["seed"]) for r in rows]
    print(f"Items delivered per seed {seeds[0]}..{seeds[-1]}: " + " ".join(r["delivered"] for r in rows) + ".")
    print()
    print("| quantity | mean | sd | median | min | max |")
    print("|---|---|---|---|---|---|")
    states = [k for k in rows[0] if k.startswith("time_") and k.endswith("_s")]
    for key, label, f in ROWS + [(k, f"{k[5:-2]} (robot-s)", "{:.1f}") for k in states]:
        if key not in rows[0]:
            continue
        v = [float(r[key]) for r in rows]
        sd = statistics.stdev(v) if len(v) > 1 else 0.0
        print(f"| {label} | " + " | ".join(f.format(x) for x in (statistics.mean(v), sd, statistics.median(v),
                                                                  min(v), max(v))) + " |")
    total = sum(float(r[k]) for r in rows for k in states)
    if total > 0:
        print()
        print("Share of robot-time: " + ", ".join(
            f"{k[5:-2]} {100 * sum(float(r[k]) for r in rows) / total:.1f} %" for k in states) + ".")
    # when all items were delivered (from the time series, sampled every sample_every ticks)
    items = [int(r["items"]) for r in rows]
    done, mid = [], []
    for r, n in zip(rows, items):
        ts = d / f"timeseries_{r['seed']}.csv"
        if not ts.is_file():
            continue
        samples = list(csv.DictReader(open(ts)))
        done.append(next((int(s["tick"]) for s in samples if int(s["delivered"]) >= n), None))
        half = int(r["ticks"]) // 2
        before = [int(s["delivered"]) for s in samples if int(s["tick"]) <= half]
        mid.append(before[-1] if before else 0)
    if mid:
        print()
        print(f"Items delivered at half time (tick {int(rows[0]['ticks']) // 2}): mean {statistics.mean(mid):.1f} "
              f"({min(mid)}-{max(mid)}).")
    if done:
        got = [t for t in done if t is not None]
        print()
        print(f"All {items[0]} items delivered in {len(got)} of {len(done)} runs"
              + (f", by tick {min(got)}-{max(got)} (median {statistics.median(got):.0f})" if got else "") + ".")
    return 0


if __name__ == "__main__":
    sys.exit(main())
