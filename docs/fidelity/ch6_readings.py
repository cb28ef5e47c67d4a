"""Chapter 6: the speed hormone under each reading of the open points, side by side (small counts).

    python docs/fidelity/ch6_readings.py [REPS]              # the speed readings (Markdown table)
    python docs/fidelity/ch6_readings.py REPS engineered     # speed, static, engineered per target
    python docs/fidelity/ch6_readings.py REPS sleep          # the sleep system's readings

For each reading (models/ch6/readings.toml) and item target, REPS replicates of the speed system
and of the static-speed baseline (same seeds); replicate 0 of the speed system is traced for
every robot, giving the share of trips that leave the nest with D > 0 and of robot-ticks with
H_s > 10 (the speed above 35 cm/s)."""
from __future__ import annotations

import sys
import tomllib
from pathlib import Path

import numpy as np

import endocrine
from endocrine.lab.experiment import scenario_with

ROOT = Path(__file__).resolve().parents[2]
READINGS = tomllib.loads((ROOT / "models/ch6/readings.toml").read_text())["reading"]
SPEED_POINTS = {"default", "demand_seconds", "demand_tick_s", "items_150", "items_100", "demand_every_tick",
                "speed_unclamped_below", "collision_50cm"}


def one(reading, env, target, reps, seed=11):
    sets = {"demand.target_items": target, **reading.get("set", {})}
    sc = scenario_with(f"ch6/{env}", sets)
    out = {}
    for name in ("speed", "static_speed"):
        model = ROOT / f"models/ch6/{name}.endo"
        declared = {p for p in ("read_demand_every_tick", "H_s_min")}
        params = {k: v for k, v in reading.get("params", {}).items() if k in declared}
        r = endocrine.run(str(model), sc, trials=reps, seed=seed, params=params, workers=2,
                          trace=(name == "speed"))
        out[name] = r
    tr = out["speed"].trace
    df = tr if hasattr(tr, "columns") else tr.to_dataframe().reset_index()
    leave = df.sort_values(["robot", "tick"])
    nest = leave["input:at_nest"].to_numpy()
    rob = leave["robot"].to_numpy()
    dem = leave["memory:trip_demand"].to_numpy()
    leaving = (nest[:-1] == 1) & (nest[1:] == 0) & (rob[:-1] == rob[1:])
    trips_pos = float(np.mean(dem[1:][leaving] > 0)) if leaving.any() else float("nan")
    hs_on = float(np.mean(leave["speed_h"].to_numpy() > 10))
    fs, fb = out["speed"].final, out["static_speed"].final
    same = sorted(fs.food_per_energy) == sorted(fb.food_per_energy)
    return dict(trips_pos=trips_pos, hs_on=hs_on, speed_items=float(np.median(fs.items_delivered)),
                static_items=float(np.median(fb.items_delivered)), speed_fpe=float(np.median(fs.food_per_energy)),
                static_fpe=float(np.median(fb.food_per_energy)), same=same)


def engineered(reps, seed=11):
    print("| target | system | unit | items | FPE | stop tick | mean commanded speed outside the nest |")
    print("|---:|---|---|---:|---:|---:|---:|")
    for target in (80, 120, 150):
        for m in ("speed", "static_speed", "adaptive_speed"):
            for unit in ("tick", "s"):
                sc = scenario_with("ch6/square", {"demand.target_items": target, "demand.time_unit": unit})
                r = endocrine.run(str(ROOT / f"models/ch6/{m}.endo"), sc, trials=reps, seed=seed, workers=2, trace=True)
                tr = r.trace
                df = tr if hasattr(tr, "columns") else tr.to_dataframe().reset_index()
                out = df[df["input:at_nest"] == 0]
                f = r.final
                print(f"| {target} | {m} | {unit} | {np.median(f.items_delivered):g} | {np.median(f.food_per_energy):.4f} | "
                      f"{np.median(f.stop_tick):g} | {out['output:speed'].mean():.1f} |", flush=True)


def sleep(reps, seed=11):
    names = {"default", "sleep_no_check_after_deposit", "sleep_init_settling", "sleep_sat_100", "demand_seconds"}
    print("| target | model | reading | items | FPE | rest | search |")
    print("|---:|---|---|---:|---:|---:|---:|")
    for target in (50, 100, 150):
        for rd in READINGS:
            if rd["name"] not in names:
                continue
            for m in ("sleep", "speed_sleep"):
                sc = scenario_with("ch6/square", {"demand.target_items": target, **rd.get("set", {})})
                declared = {"sleep_check_after_deposit", "sleep_init", "hunger_init", "H_sat_sleep"}
                params = {k: v for k, v in rd.get("params", {}).items() if k in declared}
                f = endocrine.run(str(ROOT / f"models/ch6/{m}.endo"), sc, trials=reps, seed=seed, workers=2,
                                  params=params).final
                print(f"| {target} | {m} | {rd['name']} | {np.median(f.items_delivered):g} | "
                      f"{np.median(f.food_per_energy):.4f} | {100 * np.median(f['time:rest']):.0f}% | "
                      f"{100 * np.median(f['time:search']):.0f}% |", flush=True)


def main():
    reps = int(sys.argv[1]) if len(sys.argv) > 1 else 5
    if len(sys.argv) > 2:
        return {"engineered": engineered, "sleep": sleep}[sys.argv[2]](reps)
    print("| reading | arena | target | trips leaving with D > 0 | robot-ticks H_s > 10 | items speed / static | "
          "FPE speed / static | identical |")
    print("|---|---|---:|---:|---:|---|---|---|")
    for rd in READINGS:
        if rd["name"] not in SPEED_POINTS:
            continue
        for env in ("square", "funnels"):
            for target in (50, 100, 150):
                r = one(rd, env, target, reps)
                print(f"| {rd['name']} | {env} | {target} | {100 * r['trips_pos']:.0f}% | {100 * r['hs_on']:.0f}% | "
                      f"{r['speed_items']:g} / {r['static_items']:g} | {r['speed_fpe']:.4f} / {r['static_fpe']:.4f} | "
                      f"{'yes' if r['same'] else 'no'} |", flush=True)


if __name__ == "__main__":
    main()
