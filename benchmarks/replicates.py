"""Robot-ticks per wall second and per CPU second of a loop over one simulation's replicates,
after one warm-up replicate (what docs/performance.md's reference-count table used).

    python benchmarks/replicates.py ch3/system1.endo ch3/obstacles 0 8000 6
    (model under models/, scenario, robots (0: the scenario's), ticks, replicates)

Compare engines as ratios in one run on one machine, alternating; CPU time is steadier than wall
time on a shared machine but still moves with the load. Also prints the peak RSS.
"""
import resource
import sys
import time

from endocrine._resources import models_dir
from endocrine.lab.experiment import _simulation


def main(argv):
    if len(argv) != 5:
        sys.exit(__doc__)
    model, scenario, robots, ticks, reps = argv[0], argv[1], int(argv[2]) or None, int(argv[3]), int(argv[4])
    sim = _simulation(str(models_dir() / model), scenario, robots, ticks)
    sim.run_replicate(0, 1)
    t0, c0, rt = time.perf_counter(), time.process_time(), 0
    for k in range(reps):
        r = sim.run_replicate(k, 1)
        rt += r.stop_tick * sim.n_robots
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"{model} in {scenario}, {sim.n_robots} robots: {rt / wall:.3g} robot-ticks per wall s, "
          f"{rt / cpu:.3g} per CPU s, peak RSS {rss:.0f} MiB ({rss * 2**20 / sim.n_robots:.3g} bytes per robot)")


if __name__ == "__main__":
    main(sys.argv[1:])
