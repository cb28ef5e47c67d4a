"""Simulator benchmark (docs/performance.md, "Simulator"): throughput of the compiled tick loop
at constant density for growing swarms, peak memory and bytes per robot, the end-to-end time of
`endocrine run`, and the first run of a model never seen before.

    python benchmarks/simulator.py                 # 20, 200, 2000, 20000 robots
    python benchmarks/simulator.py --sizes 20 200 --json out.json

Every size runs in a process of its own, so its peak RSS is its own. Throughput times the
compiled loop alone (one replicate, one thread), as `endocrine bench` does.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def one_size(n: int, model: str, scenario: str) -> dict:
    import endocrine
    from endocrine.sim.runner import Simulation
    from endocrine.sim.scenario import load, scaled
    sc = scaled(load(scenario), n)
    ctl = endocrine.compile_model(model)
    ticks = max(20, int(2e6 / n))
    Simulation(ctl, sc, robots=n, ticks=5).run_replicate(0, 0)          # load the caches
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    sim = Simulation(ctl, sc, robots=n, ticks=ticks)
    best = None
    for rep in range(3):
        r = sim.run_replicate(0, 1 + rep)
        best = r.loop_seconds if best is None else min(best, r.loop_seconds)
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss      # KiB on Linux
    return {"robots": n, "ticks": ticks, "loop_seconds": best, "robot_ticks_per_s": n * ticks / best,
            "ns_per_robot_tick": best / (n * ticks) * 1e9, "peak_rss_mib": rss / 1024,
            "bytes_per_robot": max(0.0, (rss - rss0) * 1024 / n)}


def timed(cmd: list[str], env: dict) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, env=env, cwd=ROOT, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def end_to_end(env: dict) -> dict:
    """`endocrine run` for one 20-robot, 15,000-tick Chapter 4 run (warm caches), the phases of it
    measured in-process, and a model never seen before."""
    run = [sys.executable, "-m", "endocrine.lab.cli", "run", "models/ch4/sleep.endo", "--scenario", "ch4/octagon",
           "--robots", "20"]
    timed(run, env)
    wall = min(timed(run, env) for _ in range(3))
    imports = min(timed([sys.executable, "-c", "import endocrine.lab.cli"], env) for _ in range(3))
    code = ("import time; t0 = time.perf_counter(); import endocrine; from endocrine.sim.runner import Simulation; "
            "from endocrine.sim.scenario import load; t1 = time.perf_counter(); res = endocrine.check_file('models/ch4/sleep.endo'); "
            "t2 = time.perf_counter(); ctl = endocrine.compile_model(res.model); t3 = time.perf_counter(); "
            "sim = Simulation(ctl, load('ch4/octagon'), robots=20); r = sim.run_replicate(0, 0); t4 = time.perf_counter(); "
            "print(t1 - t0, t2 - t1, t3 - t2, r.loop_seconds, t4 - t3 - r.loop_seconds)")
    out = subprocess.run([sys.executable, "-c", code], env=env, cwd=ROOT, check=True, capture_output=True, text=True)
    imp, check, comp, loop, setup = map(float, out.stdout.split())
    with tempfile.TemporaryDirectory() as d:
        text = (ROOT / "models/ch4/sleep.endo").read_text().replace("model sleep_arbitration", f"model never_seen_{os.getpid()}")
        text = text.replace('param gamma_A  = 0.2', f'param gamma_A  = 0.2{os.getpid() % 97:02d}')
        p = Path(d) / "fresh.endo"
        p.write_text(text)
        fresh = timed([sys.executable, "-m", "endocrine.lab.cli", "run", str(p), "--scenario", "ch4/octagon", "--robots", "20"], env)
    return {"run_wall_s": wall, "import_endocrine_cli_s": imports, "phases_s": {
        "imports": imp, "check": check, "compile_kernel_cached": comp, "loop": loop, "simulation_setup": setup},
        "first_run_of_a_new_model_s": fresh}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", type=int, nargs="*", default=[20, 200, 2000, 20000])
    ap.add_argument("--model", default=str(ROOT / "models/ch4/sleep.endo"))
    ap.add_argument("--scenario", default="ch4/octagon")
    ap.add_argument("--json", default=str(ROOT / "benchmarks/simulator-result.json"))
    ap.add_argument("--one", type=int, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.one:
        print(json.dumps(one_size(a.one, a.model, a.scenario)))
        return
    env = dict(os.environ)
    rows = []
    for n in a.sizes:
        out = subprocess.run([sys.executable, __file__, "--one", str(n), "--model", a.model, "--scenario", a.scenario],
                             env=env, cwd=ROOT, check=True, capture_output=True, text=True)
        row = json.loads(out.stdout.strip().splitlines()[-1])
        rows.append(row)
        print(f"{n:>7} robots {row['ticks']:>7} ticks  {row['robot_ticks_per_s']:>10.3e} robot-ticks/s  "
              f"{row['ns_per_robot_tick']:7.0f} ns/robot-tick  peak RSS {row['peak_rss_mib']:7.1f} MiB  "
              f"{row['bytes_per_robot']:8.0f} B/robot", flush=True)
    e2e = end_to_end(env)
    print(json.dumps(e2e, indent=1))
    Path(a.json).write_text(json.dumps({"machine": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
                                        "load_average": os.getloadavg(), "python": platform.python_version(),
                                        "date": time.strftime("%Y-%m-%d %H:%M"), "sizes": rows, "end_to_end": e2e},
                                       indent=1))


if __name__ == "__main__":
    main()
