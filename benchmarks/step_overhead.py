"""The cost of one ``Controller.step`` call from Python, the way a Mesa-style host calls it
every tick: validated (``step``), unchecked (``step_unchecked``), and the kernel alone.

    python benchmarks/step_overhead.py [--robots 20] [--calls 20000] [--json OUT]

Microseconds per call (wall, and CPU of the calling thread), the best of 5 repetitions of
``--calls`` calls, for the Chapter 4 sleep model (5 bool inputs, no messages) and the Chapter 5
HIBAS model (2 areas, a family input, 4 messages per robot).
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from kernels import arrays, machine  # noqa: E402

MODELS = {"ch4 sleep": ("models/ch4/sleep.endo", {}), "ch5 hibas": ("models/ch5/hibas.endo", {"area": 2})}


def inputs_for(ctl, n, fams, rng):
    """This tick's inputs as a host passes them: a mapping of name -> array (shape (n,))."""
    _, X, *_ = arrays(ctl, n, fams, rng)
    return {s.name: (X[s.index] != 0) if s.dtype == "bool" else X[s.index].copy() for s in ctl.layout.X}


def messages_for(ctl, n, rng, k=4):
    import endocrine
    if not ctl.layout.E:
        return None
    per = [[(int((r + 1 + j) % n), float(rng.uniform(1, 500)), float(rng.uniform(-3, 3))) for j in range(k)]
           for r in range(n)]
    return endocrine.Messages.from_lists(per)


def best_us(fn, calls: int) -> tuple[float, float]:
    """(wall, CPU) microseconds per call, each the best of 5 repetitions; CPU is the calling
    thread's (``time.thread_time``), the figure a shared machine disturbs least."""
    best, best_cpu = np.inf, np.inf
    for _ in range(5):
        t0, c0 = time.perf_counter(), time.thread_time()
        for _ in range(calls):
            fn()
        best = min(best, (time.perf_counter() - t0) / calls)
        best_cpu = min(best_cpu, (time.thread_time() - c0) / calls)
    return best * 1e6, best_cpu * 1e6


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", type=int, default=20)
    ap.add_argument("--calls", type=int, default=20000)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    import endocrine
    rows = []
    for label, (path, fams) in MODELS.items():
        ctl = endocrine.compile_model(ROOT / path)
        n = args.robots
        rng = np.random.default_rng(0)
        st = ctl.init(n, seed=1, families=fams)
        inputs = inputs_for(ctl, n, fams, rng)
        msgs = messages_for(ctl, n, rng)
        row = {"model": label, "robots": n}
        row["step_us"], row["step_cpu_us"] = best_us(lambda: ctl.step(st, inputs, msgs), args.calls)
        if hasattr(ctl, "step_unchecked"):
            row["step_unchecked_us"], row["step_unchecked_cpu_us"] = best_us(
                lambda: ctl.step_unchecked(st, inputs, msgs), args.calls)
        # the kernel alone, on prepared arrays (what the simulator's compiled loop pays per tick)
        X = ctl.inputs_array(st, inputs)
        m = ctl.messages_arrays(st, msgs)
        O = np.zeros((len(ctl.layout.O), n))
        P = ctl.param_vector()
        fam = np.asarray([st.families[f] for f in ctl.layout.families], np.int64)
        err = np.zeros(4, np.int64)
        row["kernel_us"], row["kernel_cpu_us"] = best_us(lambda: ctl.kernel(n, 0, P, st.F, st.I, X, O, st.EP, st.EN, st.off, fam,
                                                      m.offsets, m.sender, m.distance, m.bearing, err), args.calls)
        rows.append(row)
        print(", ".join(f"{k} {v:.2f}" if isinstance(v, float) else f"{k} {v}" for k, v in row.items()))
    result = {"machine": machine(), "numpy": np.__version__, "rows": rows}
    if args.json:
        args.json.write_text(json.dumps(result, indent=2) + "\n")
    return result


if __name__ == "__main__":
    main()
