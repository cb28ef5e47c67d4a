"""What `endocrine reproduce all --readings` at full counts would simulate, study by study,
without running it: the robot-ticks each study's protocol asks for (endocrine/lab/reproduce.py, read as
it stands) and, for the studies marked `readings=True`, once more per reading of the chapter
that applies to it (at most READING_REPLICATES replicates, at the points of the readings file's
`[run]` table: what `reproduce.reading_plan` gives `run_readings`).

    python benchmarks/reproduce_cost.py [--full-sweep] [RATE ...]      # e.g. ch3=1.3e6 ch5=1.2e6

`--full-sweep`: the readings at every point of the key studies' sweeps (`reproduce
--readings-full-sweep`).

Robot-ticks are the nominal ones: replicates x points x robots x ticks. Two things make a real
run simulate less: points with a stopping rule (Chapters 3-5: at least 20 replicates, at most
100; both bounds are printed) and runs that stop at their item target (Chapter 6; the nominal
ticks are an upper bound). Studies built only while the chapter runs (`later`: Chapter 3's
comparisons at the optimum Th_b, Chapter 4's GA-tuned timers) are counted from their structure
where it is fixed (Chapter 3: three conditions), else reported as not counted. Wall time is
robot-ticks / RATE, RATE the robot-ticks per wall second of the whole chapter on this machine's
2 workers (defaults: the last full run's, docs/performance.md, 2026-12-17, times the measured
cost of robots occluding messages, benchmarks/rab_occlusion.py).
"""
from __future__ import annotations

import sys
from pathlib import Path

from endocrine.lab import readings as RD
from endocrine.lab import reproduce as P
from endocrine.lab.experiment import Range, Sweep
from endocrine.sim.scenario import load as load_scenario

#: robot-ticks per wall second, 2 workers, the 2026-12-17 evening full run (ch3 2.74e9 in 1905 s,
#: ch5 2.5e8 in 194 s, ch6 3.0e8 in 201 s), times the occlusion's on/off ratio at the chapters'
#: usual sizes (0.90 ch3, 0.95 ch5, 0.93 ch6's preference combinations; ch6's other models send
#: no messages)
RATES = {"ch3": 1.44e6 * 0.90, "ch4": 3.1e6, "ch5": 1.29e6 * 0.95, "ch6": 1.49e6}


def _n_values(sw: Sweep) -> int:
    v = sw.values
    if isinstance(v, Range):
        return int(round((v.to - v.from_) / v.step)) + 1
    return len(v)


def _cost(exp, cap: int | None = None) -> tuple[float, float]:
    """(robot-ticks at the fewest replicates a stopping rule allows, at the most)."""
    lo = hi = 0.0
    reps = exp.replicates if cap is None else min(exp.replicates, cap)
    stop = exp.stop_when_consistent
    lo_reps = min(reps, stop.min_replicates) if stop is not None else reps
    for c in list(exp.conditions) + list(exp.sweeps):
        sc = load_scenario(c.scenario)
        ticks = c.ticks or sc.ticks
        sizes = c.robots or [sc.robots.count]
        points = _n_values(c) if isinstance(c, Sweep) else 1
        rt = sum(sizes) * ticks * points
        lo += rt * lo_reps
        hi += rt * reps
    return lo, hi


def studies(ch: str):
    if ch == "ch3":
        return P.chapter3(False, None)[0]
    if ch == "ch4":
        return P.chapter4(False, None, Path("/tmp/reproduce_cost"), 1)[0]
    if ch == "ch5":
        return P.chapter5(False, None)[0]
    return P.chapter6(False, None)[0]


def main(argv):
    rates = dict(RATES)
    full = "--full-sweep" in argv
    argv = [a for a in argv if a != "--full-sweep"]
    for a in argv:
        k, v = a.split("=")
        rates[k] = float(v)
    print("| chapter | study | protocol robot-ticks (min-max) | readings robot-ticks | readings run |")
    print("|---|---|---:|---:|---:|")
    total = {}
    for ch in ("ch3", "ch4", "ch5", "ch6"):
        rs = [r for r in RD.of_chapter(ch) if not r.default] if RD.readings_path(ch).exists() else []
        t_lo = t_hi = t_rd = 0.0
        for st in studies(ch):
            exp = st.exp
            if exp is None and ch == "ch3" and st.later is not None:
                # the comparison at the optimum Th_b: three conditions of the sweep's arena, all replicates
                env = st.name
                sc = load_scenario(f"ch3/{env}")
                rt = 3 * sc.robots.count * sc.ticks * 100
                lo, hi = rt, rt
                rd = 3 * sc.robots.count * sc.ticks * min(100, P.READING_REPLICATES) * len(rs) if st.readings else 0
                n = len(rs) if st.readings else 0
            elif exp is None:
                print(f"| {ch} | {st.name} | not counted (built while the chapter runs) | - | - |")
                continue
            else:
                lo, hi = _cost(exp)
                rd, n = 0.0, 0
                if st.readings:
                    for _, _, e in P.reading_plan(ch, [st], full):
                        rd += _cost(e)[1]         # reading_plan capped its replicates
                        n += 1
            t_lo, t_hi, t_rd = t_lo + lo, t_hi + hi, t_rd + rd
            print(f"| {ch} | {st.name} | {lo:.2e}-{hi:.2e} | {rd:.2e} | {n} |")
        total[ch] = (t_lo, t_hi, t_rd)
    print()
    print("| chapter | protocol robot-ticks (min-max) | readings robot-ticks | rate (robot-ticks / wall s) | "
          "wall time, protocol | wall time, readings |")
    print("|---|---:|---:|---:|---:|---:|")
    for ch, (lo, hi, rd) in total.items():
        r = rates[ch]
        print(f"| {ch} | {lo:.2e}-{hi:.2e} | {rd:.2e} | {r:.3g} | {lo / r / 60:.0f}-{hi / r / 60:.0f} min | "
              f"{rd / r / 60:.0f} min |")


if __name__ == "__main__":
    main(sys.argv[1:])
