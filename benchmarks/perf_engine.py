"""Where the engine's time goes: ``perf`` samples of one workload's compiled tick loop, with the
names of Numba's compiled functions (docs/performance.md, "Where the time goes").

    python benchmarks/perf_engine.py [--workload ch4-active] [--robots 20] [--ticks 100000]
    python benchmarks/perf_engine.py --best 7 --ticks 10000     # no perf: best-of-7 CPU per robot-tick

Numba's JIT code has no symbols that ``perf`` can see, so this script writes
``/tmp/perf-<pid>.map`` (the map file ``perf report`` reads for JIT code) with every function of
the compiled loop's library (the engine's functions that LLVM did not inline), the model's
kernel and Numba's reference-count helpers, then samples its own process with ``perf record``
(with 64 bytes of user stack per sample) while the loop alone runs, and prints the self time per
function and, for Numba's reference-count helpers, which function called them (the return address
at the stack pointer: the helpers are leaves that touch no stack). Needs ``perf`` (linux-perf)
and permission to sample (``perf_event_paranoid`` <= 1, or root). A function LLVM inlined is
counted in its caller.

``--best K`` runs no ``perf``: it times K replicates of the loop alone with the thread's CPU clock
and prints the best, in ns per robot-tick (on a shared machine the best of several is the figure
least disturbed by the other jobs; compare two engines run alternately).
"""
from __future__ import annotations

import argparse
import bisect
import collections
import math
import os
import re
import signal
import struct
import subprocess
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


def ranges(entries):
    """(address, size, name), one name per address (the engine's own before the kernel's: every
    library links its own copy of Numba's helpers, and the shared JIT engine resolves a name once)."""
    by_addr = {}
    for addr, name in sorted(entries, key=lambda e: e[1].startswith("model kernel")):
        by_addr.setdefault(addr, name)
    out = sorted(by_addr.items())
    return [(addr, min((out[k + 1][0] if k + 1 < len(out) else addr + 4096) - addr, 1 << 20), name)
            for k, (addr, name) in enumerate(out)]


def write_map(rows, path):
    with open(path, "w") as fh:
        for addr, size, name in rows:
            fh.write(f"{addr:x} {size:x} {name}\n")


def name_at(rows, starts, ip):
    k = bisect.bisect_right(starts, ip) - 1
    if k >= 0 and ip < rows[k][0] + rows[k][1]:
        return rows[k][2]
    return "(outside the JIT code: libm's atan2, sincos, hypot; Python)"


def self_and_callers(data, rows):
    """(samples per function, samples of each reference-count helper per calling function) from a
    ``perf record --call-graph dwarf`` file: the helpers are leaves that touch no stack, so the
    word at the stack pointer is the return address into their caller."""
    starts = [a for a, _, _ in rows]
    dump = subprocess.run(["perf", "report", "-i", data, "-D"], capture_output=True, text=True).stdout
    own, callers = collections.Counter(), collections.Counter()
    raw, ip = bytearray(), None
    for line in dump.splitlines():
        if re.search(r"@\S+ \[0x[0-9a-f]+\]: event: 9$", line):
            raw, ip = bytearray(), None
            continue
        m = re.match(r"\.\s+[0-9a-f]{4}:\s+((?:[0-9a-f]{2} )+)", line)
        if m:
            raw += bytes(int(x, 16) for x in m.group(1).split())
            continue
        m = re.search(r"PERF_RECORD_SAMPLE\(IP, [^)]*\): \d+/\d+: (0x[0-9a-f]+)", line)
        if m:
            ip = int(m.group(1), 16)
            continue
        m = re.search(r"ustack: size (\d+), offset (0x[0-9a-f]+)", line)
        if m and ip is not None:
            off = int(m.group(2), 16) + 8
            name = name_at(rows, starts, ip)
            own[name] += 1
            if name.startswith("NRT_") and len(raw) >= off + 8:
                callers[(name, name_at(rows, starts, struct.unpack("<Q", bytes(raw[off:off + 8]))[0]))] += 1
            ip = None
    return own, callers


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workload", default="ch4-active")
    ap.add_argument("--robots", type=int, default=20)
    ap.add_argument("--ticks", type=int, default=100_000)
    ap.add_argument("--freq", type=int, default=4000, help="samples per second")
    ap.add_argument("--best", type=int, default=0, metavar="K", help="no perf: the best of K timed replicates")
    a = ap.parse_args(argv)
    from numba.core.runtime import nrt
    from endocrine.lab.sim_commands import workload
    from endocrine.sim.engine import loop
    from endocrine.sim.runner import Simulation, runner_module
    from endocrine.sim.scenario import scaled
    ctl, sc = workload(a.workload)
    sc = scaled(sc, a.robots)
    Simulation(ctl, sc, robots=a.robots, ticks=5).run_replicate(0, 0)        # compile or load the engine
    if a.best:
        sim = Simulation(ctl, sc, robots=a.robots, ticks=a.ticks)
        best = math.inf
        for _ in range(a.best):
            c0 = time.thread_time()
            r = sim.run_replicate(0, 1)
            best = min(best, time.thread_time() - c0)
        rt = a.robots * r.stop_tick
        print(f"{a.workload}, {a.robots} robots, {r.stop_tick} ticks: best of {a.best} {1e9 * best / rt:.0f} ns CPU "
              f"per robot-tick ({rt / best:.3e} robot-ticks per CPU-second)")
        return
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
    rows = ranges(entries)
    write_map(rows, f"/tmp/perf-{os.getpid()}.map")
    sim = Simulation(ctl, sc, robots=a.robots, ticks=a.ticks)
    data = tempfile.NamedTemporaryFile(suffix=".perf.data", delete=False).name
    rec = subprocess.Popen(["perf", "record", "-q", "-F", str(a.freq), "--call-graph", "dwarf,64", "-p", str(os.getpid()),
                            "-o", data], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    time.sleep(1.0)                      # let perf attach
    r = sim.run_replicate(0, 1)
    rec.send_signal(signal.SIGINT)
    rec.wait()
    print(f"{a.workload}, {a.robots} robots, {r.stop_tick} ticks: loop {r.loop_seconds:.2f} s, "
          f"{a.robots * r.stop_tick / r.loop_seconds:.3e} robot-ticks/s (under perf)")
    own, callers = self_and_callers(data, rows)
    os.unlink(data)
    total = sum(own.values()) or 1
    print(f"self time per function ({total} samples):")
    for name, c in own.most_common():
        if c / total >= 0.003:
            print(f"  {100 * c / total:5.1f} %  {name}")
    print("reference-count helpers by caller:")
    for (helper, caller), c in callers.most_common():
        if c / total >= 0.003:
            print(f"  {100 * c / total:5.1f} %  {helper} called from {caller}")

if __name__ == "__main__":
    main()
