"""Where the engine's time goes: ``perf`` samples of one workload's compiled tick loop, with the
names of Numba's compiled functions (docs/performance.md, "Where the time goes").

    python benchmarks/perf_engine.py [--workload ch4-active] [--robots 20] [--ticks 100000]

Numba's JIT code has no symbols that ``perf`` can see, so this script writes
``/tmp/perf-<pid>.map`` (the map file ``perf report`` reads for JIT code) with every function of
the compiled loop's library (the engine's functions that LLVM did not inline), the model's
kernel and Numba's reference-count helpers, then samples its own process with ``perf record``
while the loop alone runs, and prints the self time per function. Needs ``perf`` (linux-perf)
and permission to sample (``perf_event_paranoid`` <= 1, or root). A function LLVM inlined is
counted in its caller.
"""
from __future__ import annotations

import argparse
import os
import re
import signal
import subprocess
import sys
import tempfile
import time


def readable(mangled: str) -> str:
    """endocrine.sim.engine.loop._run from Numba's Itanium-style mangled name."""
    m = re.match(r"(?:cfunc\.)?_ZN(?:7cpython)?((?:\d+[A-Za-z_][A-Za-z0-9_]*)+)", mangled)
    if not m:
        return mangled[:80]
    parts, s = [], m.group(1)
    while s and s[0].isdigit():
        k = re.match(r"\d+", s).group(0)
        n = int(k)
        parts.append(s[len(k):len(k) + n])
        s = s[len(k) + n:]
    prefix = "cpython wrapper of " if "7cpython" in mangled[:20] else ("cfunc " if mangled.startswith("cfunc.") else "")
    return prefix + ".".join(parts)


def functions_of(lib):
    """(address, name) of every function a Numba code library defines."""
    mod = getattr(lib, "_shared_module", None) or lib._final_module
    engine = lib._codegen._engine
    out = []
    for f in mod.functions:
        if f.is_declaration:
            continue
        addr = engine.get_function_address(f.name)
        if addr:
            out.append((addr, readable(f.name)))
    return out


def write_map(entries, path):
    entries = sorted(set(entries))
    with open(path, "w") as fh:
        for k, (addr, name) in enumerate(entries):
            end = entries[k + 1][0] if k + 1 < len(entries) else addr + 4096
            fh.write(f"{addr:x} {min(end - addr, 1 << 20):x} {name}\n")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workload", default="ch4-active")
    ap.add_argument("--robots", type=int, default=20)
    ap.add_argument("--ticks", type=int, default=100_000)
    ap.add_argument("--freq", type=int, default=4000, help="samples per second")
    a = ap.parse_args(argv)
    from numba.core.runtime import nrt
    from endocrine.sim.cli import workload
    from endocrine.sim.engine import loop
    from endocrine.sim.runner import Simulation, runner_module
    from endocrine.sim.scenario import scaled
    ctl, sc = workload(a.workload)
    sc = scaled(sc, a.robots)
    Simulation(ctl, sc, robots=a.robots, ticks=5).run_replicate(0, 0)        # compile or load the engine
    entries = []
    for fn in loop._LOOPS.values():
        for cres in fn.overloads.values():
            entries += functions_of(cres.library)
    kernel = runner_module(ctl)
    for cres in getattr(kernel, "overloads", {}).values():
        entries += [(addr, "model kernel: " + name) for addr, name in functions_of(cres.library)]
    lib = nrt.rtsys.library
    for name in ("NRT_incref", "NRT_decref", "NRT_MemInfo_call_dtor"):
        try:
            addr = lib.get_pointer_to_function(name)
        except Exception:
            addr = 0
        if addr:
            entries.append((addr, name))
    write_map(entries, f"/tmp/perf-{os.getpid()}.map")
    sim = Simulation(ctl, sc, robots=a.robots, ticks=a.ticks)
    data = tempfile.NamedTemporaryFile(suffix=".perf.data", delete=False).name
    rec = subprocess.Popen(["perf", "record", "-q", "-F", str(a.freq), "-p", str(os.getpid()), "-o", data],
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    time.sleep(1.0)                      # let perf attach
    r = sim.run_replicate(0, 1)
    rec.send_signal(signal.SIGINT)
    rec.wait()
    print(f"{a.workload}, {a.robots} robots, {r.stop_tick} ticks: loop {r.loop_seconds:.2f} s, "
          f"{a.robots * r.stop_tick / r.loop_seconds:.3e} robot-ticks/s (under perf)")
    rep = subprocess.run(["perf", "report", "-i", data, "--stdio", "--sort", "sym", "--percent-limit", "0.5"],
                         capture_output=True, text=True)
    sys.stdout.write(rep.stdout if rep.returncode == 0 else rep.stderr)
    os.unlink(data)


if __name__ == "__main__":
    main()
