"""Kernel benchmark: throughput, compiled/reference ratio, cold and warm compile time.

    python benchmarks/kernels.py [--quick]

Throughput is robot-hormone updates per second (robots x hormone rows x ticks / seconds) on
one core, with the kernel driven by an njit loop (as the simulator drives it), for the
Chapter 4 and Chapter 5 models at 1e2, 1e4 and 1e6 robots. Chapter 5 runs with 2 areas and
4 messages per robot per tick, each from a robot of the same replicate (a batch is replicates
of 20 robots concatenated, as the simulator runs them). Inputs are random and fixed; the kernel does all its work
(hormones, transitions, memories, messages) every tick.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

GROUP = 20     # robots per replicate in the batch (the thesis swarms have 5 to 20)
MODELS = {"ch4 sleep": ("models/ch4/sleep.endo", {}), "ch5 hibas": ("models/ch5/hibas.endo", {"area": 2})}


def machine() -> str:
    cpu = platform.processor() or "?"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}"


def arrays(ctl, n, fams, rng, k_msgs=4):
    st = ctl.init(n, seed=1, families=fams)
    X = np.empty((len(ctl.layout.X), n))
    for s in ctl.layout.X:
        if s.dtype == "bool":
            X[s.index] = rng.random(n) < 0.2
        elif s.dtype.startswith("index:"):
            X[s.index] = rng.integers(0, fams[s.dtype[6:]], n)
        else:
            X[s.index] = rng.uniform(s.lo or 0, s.hi or 1, n)
    uses_msgs = bool(ctl.layout.E)
    k = k_msgs if uses_msgs else 0
    mo = np.arange(0, (n + 1) * k, k, dtype=np.int64)[: n + 1] if k else np.zeros(n + 1, np.int64)
    # a batch concatenates replicates of GROUP robots; a robot hears robots of its own replicate
    own = np.repeat(np.arange(n), k)
    ms = ((own // GROUP) * GROUP + rng.integers(0, GROUP, n * k)) % n
    md = rng.uniform(1, 500, n * k)
    mb = rng.uniform(-np.pi, np.pi, n * k)
    O = np.zeros((len(ctl.layout.O), n))
    fam = np.asarray([st.families[f] for f in ctl.layout.families], np.int64)
    return st, X, O, fam, (mo, ms, md, mb)


def make_driver():
    from numba import njit

    @njit(cache=False)
    def drive(kernel, T, P, F, I, X, O, EP, EN, off, fam, mo, ms, md, mb, err):
        n = F.shape[1]
        for t in range(T):
            kernel(n, t, P, F, I, X, O, EP, EN, off, fam, mo, ms, md, mb, err)
            EP[:, :] = EN
    return drive


def throughput(quick: bool):
    import endocrine
    rows = []
    drive = make_driver()
    rng = np.random.default_rng(0)
    sizes = [(100, 2000 if quick else 20000), (10_000, 20 if quick else 200), (1_000_000, 1 if quick else 3)]
    for label, (path, fams) in MODELS.items():
        ctl = endocrine.compile_model(ROOT / path)
        ref = endocrine.compile_model(ROOT / path, target="reference")
        for n, T in sizes:
            st, X, O, fam, (mo, ms, md, mb) = arrays(ctl, n, fams, rng)
            P = ctl.param_vector()
            err = np.zeros(4, np.int64)
            drive(ctl.kernel, 1, P, st.F, st.I, X, O, st.EP, st.EN, st.off, fam, mo, ms, md, mb, err)  # warm up
            t0 = time.perf_counter()
            drive(ctl.kernel, T, P, st.F, st.I, X, O, st.EP, st.EN, st.off, fam, mo, ms, md, mb, err)
            dt = time.perf_counter() - t0
            h_rows = sum(st.families[s.family] if s.family else 1 for s in ctl.layout.hormones)
            row = {"model": label, "robots": n, "ticks": T, "hormone_rows": h_rows, "seconds": dt,
                   "robot_ticks_per_s": n * T / dt, "hormone_updates_per_s": n * T * h_rows / dt}
            if n in (100, 10_000):
                Tr = (2 if quick else 5) if n == 10_000 else (20 if quick else 200)
                st2, X2, O2, fam2, m2 = arrays(ref, n, fams, np.random.default_rng(1))
                t0 = time.perf_counter()
                for t in range(Tr):
                    ref.kernel(n, t, P, st2.F, st2.I, X2, O2, st2.EP, st2.EN, st2.off, fam2, *m2, err)
                    st2.EP[:] = st2.EN
                ref_rate = n * Tr / (time.perf_counter() - t0)
                row["reference_robot_ticks_per_s"] = ref_rate
                row["compiled_over_reference"] = row["robot_ticks_per_s"] / ref_rate
            rows.append(row)
    return rows


COMPILE_SNIPPET = r"""
import sys, time, json
sys.path.insert(0, {root!r})
t0 = time.perf_counter()
import numba
t1 = time.perf_counter()
import endocrine
t2 = time.perf_counter()
ctl = endocrine.compile_model({path!r})
t3 = time.perf_counter()
print(json.dumps({{"import_numba": t1 - t0, "import_endocrine": t2 - t1, "compile_model": t3 - t2}}))
"""


def compile_times():
    out = {}
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "ENDOCRINE_CACHE_DIR": cache}
        for label, (path, _) in MODELS.items():
            code = COMPILE_SNIPPET.format(root=str(ROOT), path=str(ROOT / path))
            runs = []
            for _ in range(2):   # first: empty cache (cold); second: cache hit (warm)
                res = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
                runs.append(json.loads(res.stdout.strip().splitlines()[-1]))
            out[label] = {"cold": runs[0], "warm": runs[1]}
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer ticks (a smoke run)")
    ap.add_argument("--json", type=Path, help="also write the figures as JSON")
    args = ap.parse_args()
    print(f"machine: {machine()}")
    comp = compile_times()
    print("\ncompile time (seconds; separate processes; numba import counted apart)")
    print(f"{'model':<10} {'cold compile':>13} {'warm (cache hit)':>17} {'numba import':>13}")
    for label, c in comp.items():
        print(f"{label:<10} {c['cold']['compile_model']:>13.3f} {c['warm']['compile_model']:>17.3f} "
              f"{c['warm']['import_numba']:>13.3f}")
    rows = throughput(args.quick)
    print("\nkernel throughput, one core")
    print(f"{'model':<10} {'robots':>9} {'ticks':>6} {'robot-ticks/s':>14} {'hormone updates/s':>18} {'vs reference':>13}")
    for r in rows:
        ratio = f"{r['compiled_over_reference']:.0f}x" if "compiled_over_reference" in r else ""
        print(f"{r['model']:<10} {r['robots']:>9} {r['ticks']:>6} {r['robot_ticks_per_s']:>14.3e} "
              f"{r['hormone_updates_per_s']:>18.3e} {ratio:>13}")
    if args.json:
        args.json.write_text(json.dumps({"machine": machine(), "compile": comp, "throughput": rows}, indent=2))


if __name__ == "__main__":
    main()
