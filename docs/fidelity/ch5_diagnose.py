"""The numbers behind point 4 of docs/fidelity/ch5.md's diagnosis (Experiment 5.1, ch5/two_area,
14 robots, every robot traced, seeds 1-3):

- pickups per 1000 ticks spent in an area, per wheel type and area;
- area switches per robot, and the share of time each type heads to or works in its own area;
- at every arrival in the other area, the share of that area's residents whose H_x for it is
  below the newcomer's.

    python docs/fidelity/ch5_diagnose.py                      # the default
    python docs/fidelity/ch5_diagnose.py '{"pref_max": 100}'  # a reading's parameters (JSON)
    python docs/fidelity/ch5_diagnose.py '{}' '{"sensors.rab_occluded_by_robots": false}'   # and scenario keys

It also prints how many messages a robot receives per tick, with robots occluding them and
without, on the robots' positions of the run (every 100 ticks; the engine's own message loop).
"""
from __future__ import annotations

import collections
import json
import sys
from pathlib import Path

import numpy as np

import endocrine
from endocrine.sim import engine as E
from endocrine.lab.experiment import scenario_with
from endocrine.sim.runner import Simulation

ROOT = Path(__file__).resolve().parents[2]


def main() -> None:
    params = json.loads(sys.argv[1]) if len(sys.argv) > 1 else {}
    sets = json.loads(sys.argv[2]) if len(sys.argv) > 2 else {}
    sc = scenario_with("ch5/two_area", sets)
    ctl = endocrine.compile_model(ROOT / "models/ch5/hibas.endo")
    heard = {on: [] for on in (True, False)}
    rate = collections.defaultdict(lambda: [0, 0])
    switches = collections.defaultdict(list)
    ranks = []
    for seed in (1, 2, 3):
        tr = endocrine.run(ctl, sc, seed=seed, params=params, trace=True).trace
        # messages per robot per tick on this run's positions, robots occluding them or not
        sim = Simulation(ctl, sc)
        paths = sim.run_replicate(0, seed, P=ctl.param_vector_for(params), path_every=100).paths
        for on in (True, False):
            s2 = Simulation(ctl, scenario_with("ch5/two_area", {**sets, "sensors.rab_occluded_by_robots": on}))
            R, _, _ = s2._replicate_arrays(0, seed)
            for k in range(paths.shape[0]):
                ok = ~np.isnan(paths[k, :, 0])
                R.x[:], R.y[:] = np.nan_to_num(paths[k, :, 0]), np.nan_to_num(paths[k, :, 1])
                R.active[:] = ok
                E.sense(s2.W, s2.S, R, 100 * k, True)
                heard[on].append(R.counters[E.CT_NMSG] / max(ok.sum(), 1))
        tgt = tr["output:target_area"].values.astype(int)          # (tick, robot); area 0 grass, 1 wood
        fl = tr["input:floor"].values.astype(int)
        ina = tr["input:in_area"].values > 0
        pick = tr["input:picked_up"].values > 0
        H = np.stack([tr["preference[0]"].values, tr["preference[1]"].values], -1)
        expl = ina & (fl == tgt)
        n = tgt.shape[1]
        for r in range(n):
            typ, suited = ("wood wheel", 1) if r < 7 else ("grass wheel", 0)
            for a, name in ((0, "grass"), (1, "wood")):
                inside = ina[:, r] & (fl[:, r] == a)
                rate[(typ, name)][0] += int(inside.sum())
                rate[(typ, name)][1] += int((pick[:, r] & inside).sum())
            switches[typ].append(((np.diff(tgt[:, r]) != 0).sum(), (tgt[:, r] == suited).mean()))
            e = expl[:, r]
            for t in np.flatnonzero(e[1:] & ~e[:-1]) + 1:
                before = np.flatnonzero(expl[:t, r])
                a = tgt[t, r]
                if not len(before) or tgt[before[-1], r] == a:
                    continue                                          # not an arrival from the other area
                res = [j for j in range(n) if j != r and expl[t, j] and tgt[t, j] == a]
                if res:
                    ranks.append(np.mean([H[t, r, a] > H[t, j, a] for j in res]))
    for (typ, area), (ticks, picks) in sorted(rate.items()):
        print(f"{typ} in {area}: {picks} pickups in {ticks} ticks, {1000 * picks / max(ticks, 1):.2f} per 1000 ticks")
    for typ, v in switches.items():
        v = np.asarray(v)
        print(f"{typ}: {v[:, 0].mean():.1f} area switches per robot, {v[:, 1].mean():.2f} of the time heading to "
              "or in its own area")
    print(f"messages per robot per tick on these runs' positions: {np.mean(heard[True]):.2f} with robots "
          f"occluding, {np.mean(heard[False]):.2f} through robots")
    ranks = np.asarray(ranks)
    print(f"{len(ranks)} arrivals from the other area: the newcomer's H_x for its new area is above a median "
          f"{np.median(ranks):.2f} (mean {ranks.mean():.2f}) of the residents'; above all of them in {np.mean(ranks == 1):.0%}")


if __name__ == "__main__":
    main()
