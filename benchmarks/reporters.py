"""What declared reporters cost (docs/performance.md, "Reporters"): one replicate of the Chapter 4
sleep model in ch4/octagon, without reporters and with four, at two swarm sizes. Reports the
compiled tick loop's time, the whole replicate's (the reporters are computed in Python after
the loop, from the engine's per-sample copy), and the size of that copy.

    python benchmarks/reporters.py [--out benchmarks/reporters-result.json]
"""
from __future__ import annotations

import argparse
import json
import platform
import time

import numpy as np

import endocrine
from endocrine.lab.api import set_reporters
from endocrine.sim.runner import Simulation
from endocrine.sim.scenario import load

REPORTERS = {"mean_sleep": "mean(sleep)", "resting": "count(state == rest)",
             "hungry": "fraction(hunger > 50 and not at_nest)", "speed": "mean(speed_now)"}


def one(ctl, sc, robots, ticks, reporters, best_of=3):
    sim = Simulation(ctl, sc, robots=robots, ticks=ticks)
    set_reporters(sim, reporters)
    sim.run_replicate(0, 0)                       # warm: compiled code loaded
    loop, whole = [], []
    for _ in range(best_of):
        t0 = time.perf_counter()
        r = sim.run_replicate(0, 1)
        whole.append(time.perf_counter() - t0)
        loop.append(r.loop_seconds)
    rows = len(sim.reporters.sources) if sim.reporters else 0
    samples = len(r.samples)
    return {"robots": robots, "ticks": ticks, "reporters": len(reporters), "loop_s": min(loop), "replicate_s": min(whole),
            "snapshot_rows": rows, "samples": samples, "snapshot_bytes": 8 * rows * samples * robots}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=None)
    a = ap.parse_args()
    ctl = endocrine.compile_model("models/ch4/sleep.endo")
    sc = load("ch4/octagon")
    out = []
    for robots, ticks in ((20, 6000), (500, 600)):
        for reps in ({}, REPORTERS):
            row = one(ctl, sc, robots, ticks, reps)
            out.append(row)
            print(json.dumps(row))
    doc = {"machine": platform.processor() or platform.machine(), "python": platform.python_version(),
           "load": list(np.round(__import__("os").getloadavg(), 2)), "rows": out}
    if a.out:
        with open(a.out, "w") as fh:
            json.dump(doc, fh, indent=1)


if __name__ == "__main__":
    main()
