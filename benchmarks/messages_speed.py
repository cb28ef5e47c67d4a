"""Robot-ticks per CPU-second of whole replicates, for comparing two checkouts' engines on the
same runs: the engine is the one of the checkout whose venv is active (the script uses only
``endocrine.lab.experiment._simulation``, there on main before the ``ch3`` bench workload), so

    . /work/venv/bin/activate && cd /work/main && python /path/to/benchmarks/messages_speed.py ch3
    . venv/bin/activate && python benchmarks/messages_speed.py ch3          # this checkout

time main's engine and this one on the same replicates. Cases: ``ch3`` (what ``endocrine bench
--workload ch3`` runs: System 1 in the maze, 10 robots, 10 replicates of 16,000 ticks, replicates
0-9 of seed 1), ``ch3-office`` (the same in the office), ``ch3-55`` (System 2 in the obstacles
arena at the largest scalability size, 55 robots, 3 x 8,000 ticks), ``hibas-50`` (Chapter 5's
HIBAS in two_area at 50 robots, 3 x 5,000 ticks). One warm-up replicate first (compile or load).
Prints robot-ticks per CPU-second of the replicates (set-up included) and per second of the
compiled loop.
"""
import sys
import time

from endocrine._resources import models_dir
from endocrine.lab.experiment import _simulation

CASES = {
    "ch3": ("ch3/system1.endo", "ch3/maze", None, 16000, 10),
    "ch3-office": ("ch3/system1.endo", "ch3/office", None, 16000, 10),
    "ch3-55": ("ch3/system2.endo", "ch3/obstacles", 55, 8000, 3),
    "hibas-50": ("ch5/hibas.endo", "ch5/two_area", 50, 5000, 3),
}


def one(name):
    model, scenario, robots, ticks, reps = CASES[name]
    sim = _simulation(str(models_dir() / model), scenario, robots, ticks)
    _simulation(str(models_dir() / model), scenario, robots, 5).run_replicate(0, 0)
    cpu = loop = 0.0
    rt = 0
    for k in range(reps):
        c0 = time.thread_time()
        r = sim.run_replicate(k, 1)
        cpu += time.thread_time() - c0
        loop += r.loop_seconds
        rt += r.stop_tick * sim.n_robots
    print(f"{name}: {model} in {scenario}, {sim.n_robots} robots, {reps} x {ticks} ticks: "
          f"{rt / cpu:.3e} robot-ticks per CPU-s, {rt / loop:.3e} per loop-s (wall)", flush=True)


if __name__ == "__main__":
    names = sys.argv[1:] or ["ch3"]
    if any(n not in CASES for n in names):
        sys.exit(__doc__)
    for n in names:
        one(n)
