"""What robots occluding range-and-bearing messages costs (scenario key
``sensors.rab_occluded_by_robots``): robot-ticks per CPU second with the key off and on, in one
run, alternating replicate by replicate (the same replicates and seeds both ways), after one
warm-up replicate of each.

    python benchmarks/rab_occlusion.py                    # the cases below, 3 replicates each
    python benchmarks/rab_occlusion.py ch5/hibas.endo ch5/two_area 0 10000 3
    (model under models/, scenario, robots (0: the scenario's), ticks, replicates)

Prints one line per case: both throughputs and the ratio on / off. CPU time is steadier than wall time on a shared
machine, but the ratio is what to read; docs/performance.md records it with the machine.
"""
import sys
import time

from endocrine._resources import models_dir
from endocrine.lab.experiment import _simulation

CASES = [
    ("ch5/hibas.endo", "ch5/two_area", 0, 10000),
    ("ch5/hibas.endo", "ch5/two_area", 50, 5000),
    ("ch3/system2.endo", "ch3/obstacles", 0, 8000),
    ("ch3/system2.endo", "ch3/obstacles", 55, 8000),
    ("ch6/amalgamation.endo", "ch6/two_terrain", 0, 5000),
]


def one(model, scenario, robots, ticks, reps):
    sims = {on: _simulation(str(models_dir() / model), scenario, robots, ticks,
                            (("sensors.rab_occluded_by_robots", on),)) for on in (False, True)}
    for sim in sims.values():
        sim.run_replicate(0, 1)
    cpu = {False: 0.0, True: 0.0}
    rt = {False: 0, True: 0}
    for k in range(reps):
        for on, sim in sims.items():
            c0 = time.process_time()
            r = sim.run_replicate(k, 1)
            cpu[on] += time.process_time() - c0
            rt[on] += r.stop_tick * sim.n_robots
    off_s, on_s = rt[False] / cpu[False], rt[True] / cpu[True]
    n = sims[False].n_robots
    print(f"{model} in {scenario}, {n} robots, {ticks} ticks x {reps}: off {off_s:.3g} robot-ticks per CPU s, "
          f"on {on_s:.3g}; on / off = {on_s / off_s:.2f}", flush=True)


def main(argv):
    if argv and len(argv) != 5:
        sys.exit(__doc__)
    if argv:
        one(argv[0], argv[1], int(argv[2]) or None, int(argv[3]), int(argv[4]))
        return
    for model, scenario, robots, ticks in CASES:
        one(model, scenario, robots or None, ticks, 3)


if __name__ == "__main__":
    main(sys.argv[1:])
