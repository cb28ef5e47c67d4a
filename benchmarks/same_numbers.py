"""Do two engines give the same numbers? Runs two replicates each of ten (model, scenario)
pairs, Chapters 3 to 6 (messages, walls, areas, items, a convex and a non-convex boundary), and
stores their samples, jam figures, points mapped, items delivered and stop ticks; then compares
two such files exactly.

    python benchmarks/same_numbers.py dump before.npz      # on one commit
    python benchmarks/same_numbers.py dump after.npz       # on the other
    python benchmarks/same_numbers.py compare before.npz after.npz

An engine change meant to be only faster should leave every array identical.
"""
import resource
import sys

import numpy as np

from endocrine._resources import models_dir
from endocrine.lab.experiment import _simulation

CASES = [("ch3/system2.endo", "ch3/obstacles", 55, 3000), ("ch3/system1.endo", "ch3/maze", None, 6000),
         ("ch3/random_baseline.endo", "ch3/office", None, 6000), ("ch3/system1.endo", "ch3/corridor", None, 6000),
         ("ch4/timer.endo", "ch4/octagon_dynamic", 20, 8000), ("ch4/sleep.endo", "ch4/octagon", 10, 8000),
         ("ch5/hibas.endo", "ch5/three_area", None, 6000), ("ch6/speed.endo", "ch6/funnels", None, 6000),
         ("ch6/amalgamation.endo", "ch6/two_terrain", None, 6000),
         # 20 robots racing for items: two reached one item in one tick (replicates 1 and 2 delivered 101 of
         # 100 items before pick_up checked that the item is still free, 2026-12-25)
         ("ch4/timer.endo", "ch4/octagon", 20, 15000, 1, 1)]      # (seed, first replicate): replicates 1 and 2 of seed 1


def dump(path: str) -> None:
    out = {}
    for model, scenario, robots, ticks, *rest in CASES:
        seed, first = rest or (7, 0)
        sim = _simulation(str(models_dir() / model), scenario, robots, ticks)
        for k in range(2):
            r = sim.run_replicate(k + first, seed)
            key = f"{model}|{scenario}|{k}"
            out[key + "|samples"] = r.samples
            out[key + "|jam"] = np.array([float(v) for v in r.jam.values() if not isinstance(v, dict)])
            out[key + "|counts"] = np.array([r.mapped, r.delivered, r.stop_tick])
    np.savez(path, **out)
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"{path}: {len(out)} arrays (peak RSS {rss:.0f} MiB)")


def compare(a: str, b: str) -> int:
    A, B = np.load(a), np.load(b)
    differ = sorted(k for k in set(A.files) | set(B.files)
                    if k not in A.files or k not in B.files or not np.array_equal(A[k], B[k], equal_nan=True))
    print(f"{len(differ)} of {len(A.files)} arrays differ" + ("".join(f"\n  {k}" for k in differ)))
    return 1 if differ else 0


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "dump":
        dump(sys.argv[2])
    elif len(sys.argv) == 4 and sys.argv[1] == "compare":
        sys.exit(compare(sys.argv[2], sys.argv[3]))
    else:
        sys.exit(__doc__)
