"""``endocrine reproduce``: the thesis' protocols (spec sections 1-4), run as experiments and
analysed into ``report.md`` (figures and tables) and ``results.json`` (every comparison).

Each chapter is a list of studies; each study is an experiment stored in its own SQLite file
under DIR/<chapter>/, so an interrupted reproduction resumes. ``--quick`` runs a small
version (few replicates, short runs, coarse sweeps, a tiny GA) for CI; the default uses the
thesis' replicate counts. Whatever the runs show is reported; nothing is tuned toward an
expected outcome. Where the spec leaves a protocol open, the choice is written in the report.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from endocrine._resources import models_dir
from endocrine.lab.stats import a_test, compare, magnitude

from endocrine.lab.experiment import Condition, Experiment, ExperimentError, Range, Store, Sweep, run_study

RESULTS_SCHEMA = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": "endocrine reproduce results",
    "type": "object",
    "required": ["chapter", "quick", "comparisons", "version"],
    "properties": {
        "chapter": {"type": "string"}, "quick": {"type": "boolean"}, "version": {"type": "string"},
        "decisions": {"type": "array", "items": {"type": "string"}},
        "comparisons": {"type": "array", "items": {
            "type": "object",
            "required": ["study", "a", "b", "metric", "median_a", "median_b", "p", "A", "magnitude", "n_a", "n_b", "better"],
            "properties": {"study": {"type": "string"}, "a": {"type": "string"}, "b": {"type": "string"},
                           "metric": {"type": "string"}, "median_a": {"type": "number"}, "median_b": {"type": ["number", "null"]},
                           "p": {"type": ["number", "null"]}, "A": {"type": "number"},
                           "magnitude": {"enum": ["negligible", "small", "medium", "large"]},
                           "n_a": {"type": "integer"}, "n_b": {"type": "integer"}, "robots": {"type": ["integer", "null"]},
                           "better": {"type": "string"}, "sweep": {"type": "boolean"},
                           "flags": {"type": "array", "items": {"type": "string"}}}}},
        "flags": {"type": "array", "items": {"type": "string"}},
        "explained": {"type": "object", "additionalProperties": {"type": "string"}},
        "unexplained": {"type": "array", "items": {"type": "string"}},
        "stored": {"type": "object"},
    },
}

#: a comparison carrying one of these flags is degenerate: `reproduce` exits 3 (unless
#: --allow-degenerate) because the two samples cannot tell the conditions apart
DEGENERATE = ("identical samples", "missing partner")


#: why a flag is expected, where the cause is known: (chapter, regular expression on the flag,
#: "quick"/"full"/"any", the explanation). Each was found by looking at traces of the runs (the
#: explanation says how); a flag no entry matches is reported as unexplained.
EXPLANATIONS = [
    ("ch6", r"^speed_\w+: speed=\d+ vs static=\d+ .*identical samples", "any",
     "At this item target the swarm delivers faster than the demand asks while driving at 35 cm/s, so "
     "D (Eq. 6.2) is negative whenever a robot leaves the nest, the speed hormone stays at 0 and the speed "
     "system drives at the static 35 cm/s: the two conditions are the same runs (seen in traces of the "
     "speed hormone and the demand, e.g. target 100 in the square arena, seed 1: D from -0.98 to -0.015 items "
     "per tick, H_s = 0 throughout; docs/fidelity/ch6.md). The static swarm meets every target up to about "
     "110 of the 200 items ahead of schedule: the speed hormone is designed to keep the efficient speed then."),
    ("ch6", r"^sleep_\w+: speed_sleep=\d+ vs sleep=\d+ .*identical samples", "any",
     "At this item target the swarm is ahead of schedule whenever a robot leaves the nest (D < 0, as for speed vs "
     "static), so the speed hormone stays at 0 and the speed is 35 cm/s, and no robot's return hormone passes 50: "
     "speed + sleep runs exactly the sleep system's runs (docs/fidelity/ch6.md)."),
    ("ch6", r"^combinations_\w+: pref_speed=\d+ vs preference=\d+ .*identical samples", "any",
     "At this item target each area's demand is negative whenever a robot leaves the nest, so the speed hormone "
     "stays at 0 and no robot's return hormone passes 50: preference + speed runs exactly the preference system's "
     "runs (docs/fidelity/ch6.md)."),
    ("ch6", r"^\w+: \w+=\d+ vs \w+=\d+ \(target_pct, \d+ robots\): identical samples", "any",
     "Both systems meet the target in every replicate (target_pct = 100: a run stops when its target is met), "
     "so the share of the target met cannot tell them apart at this target (checked in a 2-replicate run of "
     "every target: each such pair was 100 on both sides)."),
    ("ch6", r"^\w+: \w+=\d+ vs \w+=\d+ \(target_pct, \d+ robots\): zero variance in [ab] \(all 100\)$", "any",
     "That side met the target in every replicate and stopped there (target_pct = 100: a run stops when its "
     "target is met), while the other side varies: it missed the target in some replicates, or met it with an item "
     "or more to spare (two robots depositing in the tick the target was met: 110 % of target 10). Checked in the "
     "full run of 2026-12-24: in the square arena the speed hormone met every target from 50 to 100 in all 36 "
     "replicates (at 60 and 70 some with an item to spare, so no flag), where the engineered system reached 55-85 % "
     "of targets 80-100; in the funnels the engineered system met targets 30 and 40 in all 36, the speed hormone "
     "100-103 %."),
    ("ch6", r"^combinations_\w+: (pref_sleep|amalgamation)=10 vs preference=10 \(food_per_energy, \d+ robots\): "
            r"identical samples", "any",
     "At target 10 the swarm delivers its 10 items in the first 7-14 s (stop ticks 74-138 in all 20 replicates "
     "of both arenas, full run of 2026-12-24), before any robot's avoidance passes its hunger: no robot retreats "
     "or rests (time:retreat = time:rest = 0 in every replicate), so the sleep system changes nothing, and the "
     "speed hormone stays at 0 (negative demand, as for preference + speed): the same runs as preference alone. "
     "From target 20 on robots do rest (up to 5 % of the time) and the samples differ."),
    ("ch6", r"^reading sleep_sat_100: every comparison gives exactly the default's numbers", "any",
     "Saturating avoidance, sleep and hunger at 100 instead of 250 changes no decision: in a trace of all 20 robots "
     "(sleep system, square, target 150, seed 6, replicate 0) 17 robots' sleep hormone never passes 97 and "
     "hunger never passes 56; the 3 whose sleep passes 100 (ticks 545, 1070, 2143) are resting then and rest to "
     "the end of the run under either bound (their sleep stays above their hunger: at least 18-77 against at most "
     "17-32 under the bound of 100); every robot's state is the same at every tick under both bounds, so the clamp "
     "only changes values no transition reads."),
    ("ch6", r"^speed_\w+: speed=\d+ vs engineered=\d+ .*jam in b: median \d+% of robots carrying at the end", "any",
     "The engineered system steps its speed down on every return while the swarm is ahead of schedule and ends the "
     "run at 5-15 cm/s (docs/fidelity/ch6.md), so when a run ends at 500 s many robots are still on their way home "
     "with an item: slow robots, not a jam (its blocked time stays low)."),
    ("any", r"jam in [ab]: median \d+% of robots carrying at the end", "quick",
     "--quick runs last at most 150 s: robots are still on their way home with an item when a run ends."),
]


def explain_flag(ch: str, flag: str, quick: bool) -> str | None:
    """The known cause of a flag (:data:`EXPLANATIONS`), or None."""
    import re
    for chapter, pattern, mode, why in EXPLANATIONS:
        if chapter in (ch, "any") and mode in ("any", "quick" if quick else "full") and re.search(pattern, flag):
            return why
    return None


def result_flags(va, vb, rows_a, rows_b, ticks_a: int | None = None, ticks_b: int | None = None) -> list[str]:
    """What makes a comparison untrustworthy: identical samples, a side with zero variance, and
    runs in which robots ended carrying or were blocked (the simulator's jam figures). Robots
    carrying at the end count only in runs that ran their full length (``ticks_a``/``ticks_b``,
    when known): a run that stops the moment its item target is met ends with robots on their
    way home, which says nothing about jams.

    >>> result_flags([1, 2], [1, 2], [], [])
    ['identical samples']
    >>> result_flags([1, 1], [1, 2], [], [])
    ['zero variance in a (all 1)']
    """
    flags = []
    if sorted(va) == sorted(vb):
        flags.append("identical samples")
    else:
        # the value of a side without variance is named: an explanation can then say which it is
        if len(va) > 1 and len(set(va)) == 1:
            flags.append(f"zero variance in a (all {va[0]:g})")
        if len(vb) > 1 and len(set(vb)) == 1:
            flags.append(f"zero variance in b (all {vb[0]:g})")
    for side, rows, ticks in (("a", rows_a, ticks_a), ("b", rows_b, ticks_b)):
        carrying = [r.get("carrying_end_pct") for r in rows if r.get("carrying_end_pct") is not None
                    and (ticks is None or r.get("stop_tick") is None or r["stop_tick"] >= ticks)]
        blocked = [r.get("blocked_pct") for r in rows if r.get("blocked_pct") is not None]
        if carrying and float(np.median(carrying)) > 20:
            flags.append(f"jam in {side}: median {np.median(carrying):.0f}% of robots carrying at the end")
        if blocked and float(np.median(blocked)) > 30:
            flags.append(f"jam in {side}: robots blocked {np.median(blocked):.0f}% of the time they drove"
                         + _where_blocked(rows))
    return flags


def _where_blocked(rows) -> str:
    """The state in which most of the blocked robot-time falls, for a jam flag ('' when the
    rows have no per-state figures).

    >>> _where_blocked([{"time:go": 0.5, "blocked:go": 60.0, "time:map": 0.5, "blocked:map": 2.0}])
    ' (mostly in go: blocked 60% of its time)'
    """
    states = sorted({k.split(":", 1)[1] for r in rows for k in r if k.startswith("blocked:")})
    if not states:
        return ""
    share = {s: float(np.median([r.get(f"time:{s}", 0.0) * r.get(f"blocked:{s}", 0.0) for r in rows])) for s in states}
    top = max(states, key=lambda s: share[s])
    return f" (mostly in {top}: blocked {np.median([r.get(f'blocked:{top}', 0.0) for r in rows]):.0f}% of its time)"


@dataclass
class Study:
    name: str
    title: str
    exp: Experiment
    compare: list[tuple] = field(default_factory=list)   # (a, b, metric, higher is better[, robots])
    boxes: list[str] = field(default_factory=list)        # metrics to box-plot
    series: list[str] = field(default_factory=list)       # metrics over time
    sweep: tuple | None = None                             # (sweep name, param, baseline value, metric)
    targets: bool = False                                  # colour boxes by % of the item target
    #: built when its turn comes, from what earlier studies of the chapter found (the chapter's
    #: folder -> (the experiment, a decision to report[, the robot-ticks building it simulated]));
    #: ``exp`` is None until then
    later: object = None
    scalability: bool = False                              # a numeric table per swarm size
    #: further alarms, from the study's results: (the chapter's folder, its finals) -> flags
    checks: object = None
    readings: bool = False   # run under every reading of models/<ch>/readings.toml (--readings)
    #: compare each pair of ``compare`` also per sample over time, with the same rank test as
    #: at the end: the first significant sample and the peak (Chapter 5, Section 5.5)
    over_time: bool = False
    #: with ``over_time``: ticks whose per-sample comparison the report states on its own line
    #: (Chapter 3's "near the start", Figure 3.9: tick 1000)
    at_ticks: tuple = ()


#: sweeps stop a point's replicates once its mean is consistent (Robinson's test, spec section 5):
#: at least 20 replicates, then 10 at a time up to the protocol's count
SWEEP_STOPPING = {"min_replicates": 20, "block": 10, "threshold": 0.05}


def best_of_sweep(db: Path, name: str, metric: str) -> float:
    """The swept value with the highest median of ``metric`` (the smallest such value on a tie)."""
    groups: dict = {}
    for r in Store(db, readonly=True).finals():
        if r["condition"].startswith(name + "="):
            groups.setdefault(float(r["condition"].split("=", 1)[1]), []).append(r[metric])
    if not groups:
        raise ValueError(f"{db}: no results of the {name} sweep")
    return max(sorted(groups), key=lambda v: float(np.median(groups[v])))


def M(path: str) -> str:
    return str(models_dir() / path)


def _ticks(quick: bool, full: int, q: int = 1500) -> int:
    return min(full, q) if quick else full


def chapter3(quick: bool, reps: int | None) -> tuple[list[Study], list[str]]:
    R = reps or (3 if quick else 100)
    envs = [("obstacles", 8000), ("corridor", 8000), ("maze", 16000), ("office", 16000)]
    if quick:
        envs = envs[:1]
    stop = None if (quick or reps) else {"metric": "mapped_points", **SWEEP_STOPPING}
    studies = []
    for env, T in envs:
        t = _ticks(quick, T)
        th = [0, 150, 300] if quick else Range.model_validate({"from": 0, "to": 500, "step": 10})
        studies.append(Study(f"{env}_th_b", f"Th_b sweep in {env} (System 1)",
                             Experiment(name=f"ch3_{env}_thb", replicates=R, seed=3, stop_when_consistent=stop, sweeps=[
                                 Sweep(name="Th_b", model=M("ch3/system1.endo"), scenario=f"ch3/{env}", param="Th_b",
                                       values=th, ticks=t)]), sweep=("Th_b", "Th_b", 150, "mapped_points")))

        def compared(folder: Path, env=env, t=t):
            # System 1 at the optimum Th_b the sweep found in this environment (spec section 1)
            best = best_of_sweep(folder / f"{env}_th_b.sqlite", "Th_b", "mapped_points")
            conds = [Condition(name="system1", model=M("ch3/system1.endo"), scenario=f"ch3/{env}", ticks=t,
                               params={"Th_b": best}),
                     Condition(name="system2", model=M("ch3/system2.endo"), scenario=f"ch3/{env}", ticks=t),
                     Condition(name="random", model=M("ch3/random_baseline.endo"), scenario=f"ch3/{env}", ticks=t)]
            return (Experiment(name=f"ch3_{env}", replicates=R, seed=3, conditions=conds),
                    f"{env}: System 1 runs at the optimum Th_b = {best:g} of its sweep (highest median mapped points).")
        studies.append(Study(f"{env}", f"Mapping in {env} (System 1 at its optimum Th_b)", None, later=compared,
                             compare=[("system1", "random", "mapped_points", True), ("system2", "system1", "mapped_points", True)],
                             boxes=["mapped_points"], series=["mapped_points"], readings=True,
                             over_time=True, at_ticks=(1000,)))
        dv = [0, 300, 600] if quick else Range.model_validate({"from": 0, "to": 600, "step": 10})
        studies.append(Study(f"{env}_d", f"D sweep in {env} (Eq. 3.1, fixed D)",
                             Experiment(name=f"ch3_{env}_d", replicates=R, seed=3, stop_when_consistent=stop, sweeps=[
                                 Sweep(name="D", model=M("ch3/fixed_d.endo"), scenario=f"ch3/{env}", param="D", values=dv,
                                       ticks=t)]), sweep=("D", "D", 300, "mapped_points")))
    sizes = [5, 15] if quick else list(range(5, 56, 5))
    # methods.md 3.4.3: "the total area mapped at the 8000th time step for swarms of robots of
    # various sizes. Every robot in these trials ran System 2 [...] across each of the four test
    # environments"
    for env, _ in envs:
        studies.append(Study("scalability" if env == "obstacles" else f"scalability_{env}",
                             f"System 2 scalability ({env}, mapped points at tick 8000)",
                             Experiment(name="ch3_scal" if env == "obstacles" else f"ch3_scal_{env}", replicates=R,
                                        seed=3, stop_when_consistent=stop, conditions=[
                                 Condition(name="system2", model=M("ch3/system2.endo"), scenario=f"ch3/{env}",
                                           robots=sizes, ticks=_ticks(quick, 8000))]), boxes=["mapped_points"],
                             scalability=True))
    decisions = ["The Th_b and D sweeps run in every environment (the spec does not say which).",
                 "System 1 is compared with the random baseline, and System 2 with System 1, at the optimum Th_b "
                 "its sweep found in that environment (the value with the highest median mapped points)."]
    if stop:
        decisions.append("Sweep points and scalability sizes stop their replicates once the mean of mapped points is "
                         "consistent (Robinson's cumulative mean, 95% interval within 5% of the mean: at least 20 "
                         "replicates, then 10 more at a time, at most 100); the comparisons run all 100. The "
                         "replicates each point ran are in its table.")
    return studies, decisions


#: the Chapter 4 GA (spec section 2): full size, and the tiny one of --quick
#: the thesis' GA (4.3.2): "an elitist genetic algorithm (GA) ... a fitness proportionate roulette wheel trained
#: across 50 generations with a population of 30"; trials, patience and the finalists' re-evaluation are ours
GA_FULL = {"population": 30, "generations": 50, "trials": 3, "patience": 5, "finalists": 5, "reevaluate": 10}
GA_QUICK = {"population": 4, "generations": 1, "trials": 1, "patience": None, "finalists": 2, "reevaluate": 1}


def chapter4(quick: bool, reps: int | None, out: Path, workers: int, tune_budget=None,
             progress=None) -> tuple[list[Study], list[str]]:
    sizes = [5, 10] if quick else [5, 10, 15, 20]
    ga = GA_QUICK if quick else GA_FULL
    stop = None if (quick or reps) else {"metric": "energy_efficiency", **SWEEP_STOPPING}
    studies = []
    for arena, R_full, T in (("octagon", 25, 15000), ("octagon_dynamic", 185, 30000)):
        R = reps or (3 if quick else R_full)
        t = _ticks(quick, T)

        def build(folder: Path, arena=arena, R=R, t=t):
            conds = [Condition(name="hormone", model=M("ch4/sleep.endo"), scenario=f"ch4/{arena}", robots=sizes, ticks=t)]
            found, ga_ticks = [], 0
            for n in sizes:
                best, gens, rt = tuned_timer(folder, arena, n, t, ga, workers, progress, f"ch4 {arena} GA, {n} robots")
                ga_ticks += rt
                found.append(f"{n} robots: Th_A = {best['Th_A']:.0f}, Th_S = {best['Th_S']:.0f} ({gens} generation"
                             f"{'s' if gens != 1 else ''})")
                conds.append(Condition(name=f"timer_n{n}", model=M("ch4/timer.endo"), scenario=f"ch4/{arena}",
                                       params=best, robots=[n], ticks=t))
            exp = Experiment(name=f"ch4_{arena}", replicates=R, seed=4, conditions=conds,
                             stop_when_consistent=stop if arena == "octagon_dynamic" else None)
            return exp, f"{arena}: the GA tuned the timer to " + "; ".join(found) + ".", ga_ticks
        def tuned_holds(folder: Path, rows: list, arena=arena) -> list[str]:
            # a baseline tuned on the GA's few trials may not hold on the experiment's replicates
            flags = []
            for n in sizes:
                f = folder / f"tuned_timer_{arena}_{n}.json"
                vals = [r["energy_efficiency"] for r in rows if r["condition"] == f"timer_n{n}"]
                saved = saved_tuning(f)
                if saved is None or not vals:
                    continue
                # the winner's score on the GA's own trials (in sample), against the experiment
                fit = saved.get("ga_fitness", saved.get("fitness"))
                med = float(np.median(vals))
                if fit is not None and abs(med - fit) > 0.5 * max(abs(fit), 0.02):
                    re_ = saved.get("reevaluation") or []
                    fresh = (f", {re_[0]['median']:.3g} (median) on {saved['settings'].get('reevaluate')} fresh seeds"
                             if re_ else "")
                    flags.append(f"{arena}: the timer tuned for {n} robots scored {fit:.3g} in the GA's trials{fresh} "
                                 f"and {med:.3g} (median) in the experiment: the tuning does not hold beyond its trials")
            return flags
        studies.append(Study(arena, f"Experiment {'4.1' if arena == 'octagon' else '4.2'}: hormone vs tuned timer", None,
                             later=build, compare=[("hormone", f"timer_n{n}", "energy_efficiency", True, n) for n in sizes],
                             boxes=["energy_efficiency"], series=["items_delivered"], checks=tuned_holds,
                             readings=True))
    stopping = (f", stopping early when the best fitness has not improved by 0.1% for {ga['patience']} generations"
                if ga["patience"] else "")
    decisions = [f"The timer baseline is GA-tuned (population {ga['population']}, at most {ga['generations']} "
                 f"generation{'s' if ga['generations'] != 1 else ''}, {ga['trials']} trial{'s' if ga['trials'] != 1 else ''} "
                 f"with common random numbers, energy efficiency{stopping}) for each swarm size and arena, with Th_A "
                 "and Th_S searched over the whole run (0 to its length in ticks)." +
                 (f" The {ga['finalists']} best of its last population are run again on {ga['reevaluate']} fresh seed{'s' if ga['reevaluate'] != 1 else ''} "
                  "and the best mean there is the tuned timer (the GA's best on its few trials is the luckiest, "
                  "not the best)." if ga.get("finalists") else ""),
                 "Hormone and timer are compared at each swarm size with the rank-sum test on energy efficiency.",
                 "Both systems run the default reading of models/ch4/readings.toml (docs/fidelity/ch4.md): A is the "
                 "avoidance manoeuvre (walls and robots within 50 cm), counted while the robot searches (the random "
                 "walk and the drive to a seen item); H_h starts at its settling point 5; a deposit goes straight back "
                 "to searching; a return sleeps until H_S < H_h (the timer: Th_S ticks)."]
    if stop:
        decisions.append("Experiment 4.2 stops a condition's replicates once its mean energy efficiency is consistent "
                         "(Robinson's cumulative mean, as the thesis used to choose its 185: at least 20, then 10 more "
                         "at a time, at most 185); Experiment 4.1 runs its 25.")
    return studies, decisions


def saved_tuning(f: Path) -> dict | None:
    """The GA tuning :func:`tuned_timer` saved in ``f``, or None when there is none. A file that
    is not one (unreadable, not JSON, or without finite thresholds, its settings, generations and
    fitness) is an :class:`ExperimentError` naming it and what is wrong; it is left as it is."""
    if not f.exists():
        return None

    def bad(why):
        return ExperimentError(f"{f}: not a GA tuning this version wrote ({why}); delete it to tune again")
    try:
        d = json.loads(f.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as e:
        raise bad(f"{type(e).__name__}: {e}") from None
    if not isinstance(d, dict):
        raise bad(f"a JSON {type(d).__name__}, not an object")

    def number(v):
        return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
    best = d.get("best")
    if not isinstance(best, dict) or set(best) != {"Th_A", "Th_S"} or not all(map(number, best.values())):
        raise bad("'best' must hold finite Th_A and Th_S")
    if not isinstance(d.get("settings"), dict):
        raise bad("no 'settings' object")
    gens = d.get("generations")
    if isinstance(gens, bool) or not isinstance(gens, int) or gens < 0:
        raise bad("'generations' must be a whole number >= 0")
    for k in ("fitness", "ga_fitness"):
        if d.get(k) is not None and not number(d[k]):
            raise bad(f"'{k}' must be a finite number")
    re_ = d.get("reevaluation")
    if re_ is not None and (not isinstance(re_, list) or
                            not all(isinstance(r, dict) and number(r.get("median")) for r in re_)):
        raise bad("'reevaluation' must be a list of objects with a finite median")
    return d


def tuned_timer(folder: Path, arena: str, n: int, ticks: int, ga: dict, workers: int, progress=None,
                label: str = "GA") -> tuple[dict, int, int]:
    """The GA-tuned timer thresholds for one arena and swarm size, kept in FOLDER (and tuned
    again when the GA's settings or the run length change): (best, generations, robot-ticks
    simulated now, 0 when the saved tuning was used). ``progress``: the reproduction's progress
    callback, advanced once per simulation (the count is an upper bound: the GA may stop early
    and never runs an individual twice)."""
    import endocrine
    from endocrine.sim.runner import Simulation
    from endocrine.sim.scenario import load
    from endocrine.lab.tune import tune
    f = folder / f"tuned_timer_{arena}_{n}.json"
    settings = {**ga, "bounds": {"Th_A": [0.0, float(ticks)], "Th_S": [0.0, float(ticks)]}, "ticks": ticks,
                "objective": "energy_efficiency", "seed": n}
    saved = saved_tuning(f)
    if saved is not None and saved["settings"] == settings:
        return saved["best"], saved["generations"], 0
    ctl = endocrine.compile_model(M("ch4/timer.endo"))
    sim = Simulation(ctl, load(f"ch4/{arena}"), robots=n, ticks=ticks)
    step = None
    if progress is not None:
        if hasattr(progress, "section"):
            progress.section(f"{label} (it may stop early)", unit="GA simulations")
        progress(0, ga["population"] * ga["trials"] * (ga["generations"] + 1)
                 + ga.get("finalists", 0) * ga.get("reevaluate", 10))

        def step():
            progress(1, None)
    res = tune(sim, {k: tuple(v) for k, v in settings["bounds"].items()}, ga["population"], ga["generations"],
               ga["trials"], seed=n, objective="energy_efficiency", workers=workers, patience=ga["patience"],
               finalists=ga.get("finalists", 0), reevaluate=ga.get("reevaluate", 10), progress=step)
    from endocrine.outputs import atomic_write
    atomic_write(f, json.dumps({"settings": settings, "best": res.best, "fitness": res.fitness,
                              "ga_fitness": res.ga_fitness, "reevaluation": res.reevaluation,
                              "generations": res.generations, "evaluations": res.evaluations,
                              "robot_ticks": res.robot_ticks, "history": res.history}, indent=2))
    return res.best, res.generations, res.robot_ticks


def chapter5(quick: bool, reps: int | None) -> tuple[list[Study], list[str]]:
    studies = []
    for scen, R_full in (("two_area", 150), ("two_area_swap", 150), ("three_area", 180)):
        R = reps or (3 if quick else R_full)
        t = _ticks(quick, 10000)
        conds = [Condition(name="hibas", model=M("ch5/hibas.endo"), scenario=f"ch5/{scen}", ticks=t),
                 Condition(name="random", model=M("ch5/random_baseline.endo"), scenario=f"ch5/{scen}", ticks=t)]
        studies.append(Study(scen, f"HIBAS vs random arbitration in {scen}",
                             Experiment(name=f"ch5_{scen}", replicates=R, seed=5, conditions=conds),
                             compare=[("hibas", "random", "correct_pct", True), ("hibas", "random", "items_delivered", True)],
                             boxes=["correct_pct", "items_delivered"], series=["correct_pct", "items_delivered"],
                             readings=scen != "two_area_swap", over_time=True))
    sizes = [10, 20] if quick else [10, 20, 30, 40, 50]
    R = reps or (3 if quick else 100)
    stop = None if (quick or reps) else {"metric": "correct_pct", **SWEEP_STOPPING}
    for scen in ("two_area", "three_area"):
        studies.append(Study(f"scalability_{scen}", f"HIBAS scalability in {scen} (categorisation at 500 s)",
                             Experiment(name=f"ch5_scal_{scen}", replicates=R, seed=5, stop_when_consistent=stop,
                                        conditions=[Condition(name="hibas", model=M("ch5/hibas.endo"),
                                                              scenario=f"ch5/{scen}", robots=sizes,
                                                              ticks=_ticks(quick, 5000))]),
                             boxes=["correct_pct"], scalability=True))
    return studies, ["Scalability uses 10 to 50 robots in steps of 10, at most 100 replicates (the spec gives no sizes)"
                     + ("; a size stops once its mean correct_pct is consistent (Robinson's cumulative mean, 95% "
                        "interval within 5% of the mean: at least 20 replicates, then 10 more at a time), the "
                        "replicates run are in its table." if stop else "."),
                     "Categorisation and items delivered are compared at the end of the run (1000 s) and at every "
                     "sample (every 10 s, the same rank-sum test: Section 5.5 'Wilcoxon tests ... at each time step'); "
                     "the report gives the first significant sample and the peak. Scalability is read at 500 s "
                     "(Figures 5.12-5.13: '500 seconds into the experiment').",
                     "HIBAS' readings where the text is open are parameters of models/ch5/hibas.endo "
                     "(models/ch5/readings.toml; docs/fidelity/ch5.md says why each default).",
                     "Items are not replaced: each area holds its 50 items until they are collected (spec section 3)."]


#: the distance over which the wear sweep's expected loss is reached (spec section 4, revised
#: Decision): what one robot covers at 35 cm/s in a 500 s run, 175 m; the thesis' 1.75 km with
#: ``reproduce --thesis-wear``
WEAR_DISTANCE_CM = {"run": 35.0 * 500 * 1.0, "thesis": 175000.0}


def chapter6(quick: bool, reps: int | None, wear: str = "run") -> tuple[list[Study], list[str]]:
    """Chapter 6's protocol (methods.md Sections 6.2-6.5): every system over the item targets
    10..150 in each environment the text tested it in, coloured by the share of the target met."""
    studies = []
    targets = [50, 100] if quick else list(range(10, 151, 10))
    R = reps or (3 if quick else 36)          # Section 6.2.4: at least 36 replicates
    Rs = reps or (3 if quick else 20)         # Section 6.3.1: 20 trials for the sleep system
    t = _ticks(quick, 5000)

    def per_target(name, model, scen):
        return Sweep(name=name, model=M(model), scenario=f"ch6/{scen}", param="set.demand.target_items",
                     values=targets, ticks=t)

    # Section 6.2.4, Figures 6.7 and 6.8: speed hormone, static 35 cm/s, engineered adaptation
    for env in ("square", "funnels"):
        sweeps = [per_target(name, model, env) for name, model in (
            ("speed", "ch6/speed.endo"), ("static", "ch6/static_speed.endo"), ("engineered", "ch6/adaptive_speed.endo"))]
        studies.append(Study(f"speed_{env}", f"Speed regulation in {env}: FPE per item target",
                             Experiment(name=f"ch6_speed_{env}", replicates=R, seed=6, sweeps=sweeps),
                             compare=[(f"speed={k}", f"static={k}", "food_per_energy", True) for k in targets] +
                                     [(f"speed={k}", f"engineered={k}", "food_per_energy", True) for k in targets] +
                                     [(f"speed={k}", f"engineered={k}", "target_pct", True) for k in targets],
                             boxes=["food_per_energy", "target_pct"], targets=True, readings=(env == "square")))
    # Sections 6.3.1-6.3.2, Figures 6.10-6.12: the sleep system alone and with the speed hormone,
    # in both environments
    for env in ("square", "funnels"):
        studies.append(Study(f"sleep_{env}", f"The new sleep hormone alone and with speed in {env}: FPE per item target",
                             Experiment(name=f"ch6_sleep_{env}", replicates=Rs, seed=6, sweeps=[
                                 per_target("sleep", "ch6/sleep.endo", env),
                                 per_target("speed_sleep", "ch6/speed_sleep.endo", env)]),
                             compare=[(f"speed_sleep={k}", f"sleep={k}", "food_per_energy", True) for k in targets],
                             boxes=["food_per_energy", "target_pct"], targets=True, readings=(env == "square")))
    # Sections 6.4.2-6.4.3, Figures 6.13-6.17: preference alone, + sleep, + speed, + both, in the
    # two-terrain arena; Figure 6.13 is the share of robots in their best area (correct_pct)
    combos = [("preference", "ch5/hibas.endo"), ("pref_sleep", "ch6/pref_sleep.endo"),
              ("pref_speed", "ch6/pref_speed.endo"), ("amalgamation", "ch6/amalgamation.endo")]
    Rc = reps or (3 if quick else 20)
    for scen, what in (("two_terrain", "Preference combinations in two terrains"),
                       ("two_terrain_funnels", "Preference combinations in two terrains with obstacles (Section 6.4.5)")):
        studies.append(Study(f"combinations_{scen}", f"{what}: FPE per item target",
                             Experiment(name=f"ch6_comb_{scen}", replicates=Rc, seed=6, sweeps=[
                                 per_target(n, p, scen) for n, p in combos]),
                             compare=[(f"{n}={k}", f"preference={k}", "food_per_energy", True)
                                      for n in ("pref_sleep", "pref_speed", "amalgamation") for k in targets] +
                                     [(f"pref_speed={k}", f"preference={k}", "correct_pct", True) for k in targets],
                             boxes=["food_per_energy", "target_pct", "correct_pct"], targets=True,
                             readings=(scen == "two_terrain")))
    sizes = [12, 24] if quick else list(range(12, 61, 6))
    studies.append(Study("scalability", "Amalgamation scalability (two terrains, target 100)",
                         Experiment(name="ch6_scal", replicates=R, seed=6, conditions=[
                             Condition(name="amalgamation", model=M("ch6/amalgamation.endo"), scenario="ch6/two_terrain",
                                       robots=sizes, ticks=t)]), boxes=["food_per_energy"], scalability=True))
    losses = [0.0, 0.5] if quick else [0.0, 0.1, 0.25, 0.5, 0.75, 1.0]
    dist = WEAR_DISTANCE_CM[wear]
    zetas = [0.0 if l == 0 else dist / l for l in losses]
    studies.append(Study("wear", f"Wear (Eq. 6.10): speed loss after {dist / 100:g} m, amalgamation, target 120; "
                                 "A-test of each zeta against no wear",
                         Experiment(name="ch6_wear", replicates=R, seed=6, sweeps=[
                             Sweep(name="zeta", model=M("ch6/amalgamation.endo"), scenario="ch6/two_terrain_wear",
                                   param="set.robots.wear_zeta", values=zetas, ticks=t)]),
                         sweep=("zeta", "robots.wear_zeta", 0.0, "food_per_energy")))
    return studies, ["Chapter 6 sweeps the item target 10..150 through the scenario's demand.target_items; each box is "
                     "coloured by the median share of the target met (green 100%, red below 70%, as the thesis' figures).",
                     "Eq. 6.2 with t and t_T in ticks (demand.time_unit = \"tick\": 't is the current time step'); "
                     "each arena holds 200 items (the text gives no number); docs/fidelity/ch6.md lists every reading.",
                     "In the two-terrain arena each robot reads the demand of the area it chose (Section 6.4.2: one "
                     "demand per area, I_c counting that area's items, I_T the whole target).",
                     f"Replicates: {R} for the speed systems, scalability and wear (Section 6.2.4: at least 36), {Rs} "
                     f"for the sleep system and speed + sleep (Section 6.3.1: 20), {Rc} for the preference combinations "
                     "(the text gives none).",
                     "The obstacle study (Section 6.4.5, Figure 6.20) runs every preference combination, not only the "
                     "amalgamation the text ran, so that each can be compared with preference alone.",
                     f"Wear: zeta = {dist:g} cm / loss for an expected loss of "
                     f"{', '.join(f'{100 * l:g}' for l in losses)}% after {dist / 100:g} m" +
                     (" (the distance one robot covers at 35 cm/s in a 500 s run; --thesis-wear for the thesis' 1.75 km)."
                      if wear == "run" else " (the thesis' reading).")]


def run_chapter(ch: str, out: Path, quick: bool, reps: int | None, workers: int, scheduler=None, progress=None,
                wear: str = "run", pool=None, report_only: bool = False, readings: bool = False,
                readings_full_sweep: bool = False) -> dict:
    """Run (or resume) one chapter's studies and write its report.md and results.json.
    ``pool``: a process pool shared by every study (see :func:`endocrine.lab.experiment.process_pool`).
    ``report_only``: run nothing; report what the databases hold now (even while another
    process is still writing them), naming the studies that have no results yet.
    ``readings``: also run the chapter's key studies under every reading of its
    ``models/<ch>/readings.toml`` (see :mod:`endocrine.lab.readings`) and add a Readings table,
    at the points its ``[run]`` table names (``readings_full_sweep``: at every point of the protocol)."""
    import time
    from endocrine._version import __version__
    t_start = time.perf_counter()
    out = out / ch
    out.mkdir(parents=True, exist_ok=True)
    if ch == "ch3":
        studies, decisions = chapter3(quick, reps)
    elif ch == "ch4":
        studies, decisions = chapter4(quick, reps, out, workers, progress=None if report_only else progress)
    elif ch == "ch5":
        studies, decisions = chapter5(quick, reps)
    elif ch == "ch6":
        studies, decisions = chapter6(quick, reps, wear)
    else:
        raise ValueError(f"unknown chapter '{ch}'")
    if readings:        # a [run] table that names none of a key study's points: say so before anything runs
        reading_plan(ch, studies, readings_full_sweep)
    comparisons, sections, robot_ticks, seconds = [], [], 0, 0.0
    study_flags: list[str] = []
    figdir = out / "figures"
    figdir.mkdir(exist_ok=True)
    replicates_run = {}
    missing = []
    for st in studies:
        db = out / f"{st.name}.sqlite"
        if report_only and not db.exists():
            missing.append(st.name)
            sections.append(f"## {st.title}\n\nNot run yet.\n")
            continue
        if st.later is not None:
            try:
                # (experiment, decision[, robot-ticks its building simulated: Chapter 4's GA])
                built = st.later(out)
                st.exp, decision = built[0], built[1]
                robot_ticks += built[2] if len(built) > 2 else 0
            except (ValueError, OSError):
                if not report_only:
                    raise
                st.exp, decision = None, f"{st.name}: built from a study that has no results yet."
            decisions.append(decision)
        if not report_only:
            if hasattr(progress, "section"):
                progress.section(f"{ch} {st.name}")
            res = run_study(st.exp, Path("."), out, workers, scheduler, progress, db_name=f"{st.name}.sqlite", pool=pool)
            robot_ticks += res["robot_ticks"]
            seconds += res["seconds"]
            if "replicates" in res:
                replicates_run[st.name] = res["replicates"]
        store = Store(db, readonly=report_only)
        sections.append(analyse(st, store, figdir, comparisons, study_flags))
        if st.checks is not None:
            study_flags.extend(st.checks(out, store.finals()))
    reading_section, reading_dbs, reading_results = [], [], {}
    if readings:
        rt, secs, reading_section, reading_dbs, reading_results = run_readings(
            ch, studies, comparisons, out, workers, scheduler, progress, pool, report_only, study_flags,
            full_sweep=readings_full_sweep)
        robot_ticks += rt
        seconds += secs
    flags = sorted({f"{c['study']}: {c['a']} vs {c['b']} ({c['metric']}, {c['robots']} robots): {f}"
                    for c in comparisons for f in c.get("flags", [])}) + study_flags
    stored = stored_totals([out / f"{st.name}.sqlite" for st in studies] + reading_dbs)
    notes = {f: explain_flag(ch, f, quick) for f in flags}
    unexplained = [f for f in flags if notes[f] is None]
    wall = time.perf_counter() - t_start
    result = {"chapter": ch, "quick": quick, "version": __version__, "decisions": decisions,
              "comparisons": comparisons, "robot_ticks": robot_ticks, "seconds": seconds, "wall_seconds": wall,
              "workers": workers, "flags": flags, "replicates_run": replicates_run,
              "explained": {f: w for f, w in notes.items() if w}, "unexplained": unexplained, "stored": stored,
              "not_run": missing, "report_only": report_only, "readings": reading_results,
              "degenerate": sum(1 for c in comparisons if any(f in DEGENERATE for f in c.get("flags", [])))}
    (out / "results.json").write_text(json.dumps(result, indent=2, default=_json))
    report = [f"# Reproduction of {ch}" + (" (quick)" if quick else "") + (" (partial)" if missing else ""), ""]
    if report_only:
        report += [f"Reported from what the databases held at the time, without running anything"
                   f"{': these studies have no results yet: ' + ', '.join(missing) if missing else ''}. A study "
                   "still running shows the replicates stored so far.", ""]
    report += [
              f"Generated by endocrine {__version__} (`endocrine reproduce {ch}{' --quick' if quick else ''}`). "
              f"{robot_ticks:.3g} robot-ticks simulated in {wall:.0f} s of wall time with {workers} "
              f"worker{'s' if workers != 1 else ''} (this run; a resumed run counts only what it ran). "
              f"Stored in all: {stored['replicates']} replicates, {stored['robot_ticks']:.3g} robot-ticks, "
              f"{stored['worker_seconds']:.0f} s of simulation in the workers, written over "
              f"{stored['span_seconds'] / 60:.0f} min from the first replicate to the last.", "",
              "## Summary", "", summary_table(comparisons), "",
              "Decisions taken where the spec is silent:", ""] + [f"- {d}" for d in decisions] + [""]
    if flags:
        report += ["## Flags", "", "Comparisons whose samples cannot be trusted as they stand (identical samples, zero "
                   "variance, a missing partner at the same swarm size, runs that jammed), and studies whose sweep "
                   "or metric never moved:", ""]
        report += [f"- {f}" + (f". *Why:* {notes[f]}" if notes[f] else " (**unexplained**)") for f in flags] + [""]
        report += [f"{len(unexplained)} of {len(flags)} flags are unexplained." if unexplained else
                   "Every flag has an explanation.", ""]
    from endocrine.sim.engine.metrics import metrics_markdown
    report += sections + reading_section + ["## Metrics", "", metrics_markdown(), ""]
    (out / "report.md").write_text("\n".join(report) + "\n")
    return result


#: a reading's run of a study has at most this many replicates per condition (the protocol's
#: count where it is smaller): enough for a rank test to see an effect of a reading, and what keeps
#: `reproduce all --readings` within reach of a 2-core machine (Chapter 6 has 12 readings)
READING_REPLICATES = 20


def reading_plan(ch: str, studies: list, full_sweep: bool = False) -> list[tuple]:
    """What ``--readings`` runs: (study, reading, the experiment) for every key study and every
    reading of the chapter that is not the default and changes something in it, capped at
    READING_REPLICATES and, unless ``full_sweep``, cut to the points of the readings file's
    ``[run]`` table (:func:`endocrine.lab.readings.at_points`)."""
    from endocrine.lab import readings as R
    rs = R.of_chapter(ch)
    run = None if full_sweep else R.run_at(ch)
    where = str(R.readings_path(ch).relative_to(R.readings_path(ch).parents[2])) if rs else ch
    plan = []
    for r in rs:
        if r.default:
            continue
        for st in studies:
            if not st.readings or st.exp is None:
                continue
            exp = R.applied(st.exp, r)
            if exp is None:
                continue
            exp = R.at_points(exp, run, where)
            plan.append((st, r, exp.model_copy(update={"replicates": min(exp.replicates, READING_REPLICATES)})))
    return plan


def _sweep_labels(exp) -> set[str]:
    """The condition names an experiment runs (its conditions, and each sweep's "name=value")."""
    return {c.name for c in exp.conditions} | {f"{sw.name}={v:g}" for sw in exp.sweeps for v in sw.points()}


def run_readings(ch: str, studies: list, comparisons: list, out: Path, workers: int, scheduler, progress, pool,
                 report_only: bool, study_flags: list, full_sweep: bool = False) -> tuple:
    """Run the key studies of a chapter under each of its readings that is not the default;
    (robot-ticks, seconds, the report's Readings section, the databases, the results).
    ``full_sweep``: at every point of the protocol's sweeps, not only at the readings file's
    ``[run]`` points."""
    from dataclasses import replace

    from endocrine.lab import readings as R
    rs = R.of_chapter(ch)
    key = [st for st in studies if st.readings and st.exp is not None]
    lines = ["## Readings", ""]
    if not rs or not key:
        why = "the chapter has no readings file" if not rs else "no study of the chapter is marked for readings"
        return 0, 0.0, lines + [f"No readings were run: {why}.", ""], [], {}
    lines += [f"The points `methods.md` leaves open, each read in every way the text allows "
              f"(`{R.readings_path(ch).relative_to(R.readings_path(ch).parents[2])}`); the key studies "
              f"({', '.join(st.name for st in key)}) ran once more under each reading that is not the default, "
              f"with at most {READING_REPLICATES} replicates per condition. The default is the reading the models "
              "ship with, chosen by what the text says the dynamics are (docs/fidelity.md), not by its outcome.", ""]
    run = None if full_sweep else R.run_at(ch)
    if run is not None:
        pts = "; ".join(f"{k} = {', '.join(str(v) for v in vs)}" for k, vs in run.points.items())
        lines += [f"The readings ran at these points of the key studies' sweeps only ({pts}; the readings file's "
                  f"`[run]` table; `--readings-full-sweep` runs every point). Why these: {run.why}", ""]
    elif full_sweep:
        lines += ["The readings ran at every point of the key studies' sweeps (`--readings-full-sweep`).", ""]
    lines += ["| reading | about | the text | why |", "|---|---|---|---|"]
    for r in rs:
        cell = (lambda x: x.replace("|", "\\|").replace("\n", " "))
        lines.append(f"| {'**' + r.name + '** (default)' if r.default else r.name} | {cell(r.about)} | "
                     f"{cell(r.text)} | {cell(r.why)} |")
    lines.append("")
    folder = out / "readings"
    rt, secs, dbs, by_reading, results = 0, 0.0, [], {}, {}
    plan = reading_plan(ch, studies, full_sweep)
    for r in rs:
        if r.default:
            continue
        cmps: list = []
        for st, _, exp in [p for p in plan if p[1].name == r.name]:     # by name: each load makes new objects
            db = folder / f"{st.name}@{r.name}.sqlite"
            dbs.append(db)
            if report_only and not db.exists():
                continue
            if not report_only:
                if hasattr(progress, "section"):
                    progress.section(f"{ch} {st.name} under {r.name}")
                res = run_study(exp, Path("."), folder, workers, scheduler, progress, db_name=db.name, pool=pool)
                rt += res["robot_ticks"]
                secs += res["seconds"]
            figdir = folder / f"figures-{r.name}"
            figdir.mkdir(parents=True, exist_ok=True)
            # only the comparisons at the points run (a database may hold more, from a run at other points)
            ran = _sweep_labels(exp)
            analyse(replace(st, exp=exp, compare=[c for c in st.compare if c[0] in ran and c[1] in ran]),
                    Store(db, readonly=report_only), figdir, cmps, [])
        by_reading[r.name] = cmps
        results[r.name] = cmps
        # a reading that moves nothing is a finding to question, as two identical conditions are
        same = [c for c in cmps if not c.get("sweep") and any(
            d["study"] == c["study"] and d["a"] == c["a"] and d["b"] == c["b"] and d["metric"] == c["metric"]
            and d.get("robots") == c.get("robots") and d["median_a"] == c["median_a"] and d["median_b"] == c["median_b"]
            and d["p"] == c["p"] for d in comparisons)]
        if cmps and len(same) == len([c for c in cmps if not c.get("sweep")]):
            study_flags.append(f"reading {r.name}: every comparison gives exactly the default's numbers")
    lines += [R.table([c for c in comparisons if not c.get("sweep")],
                      {k: [c for c in v if not c.get("sweep")] for k, v in by_reading.items()}, rs), ""]
    return rt, secs, lines, dbs, results


def stored_totals(dbs: list[Path]) -> dict:
    """What the chapter's databases hold, whatever runs wrote them: replicates, robot-ticks,
    the workers' simulation seconds, and the time from the first replicate written to the last
    (the wall time of an uninterrupted run)."""
    import sqlite3
    n, rt, secs, first, last = 0, 0, 0.0, None, None
    for db in dbs:
        if not db.exists():
            continue
        con = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
        try:
            c, r, s, a, b = con.execute("SELECT count(*), coalesce(sum(robot_ticks), 0), coalesce(sum(seconds), 0), "
                                        "min(finished), max(finished) FROM replicates").fetchone()
        finally:
            con.close()
        n, rt, secs = n + c, rt + r, secs + s
        if a is not None:
            first = a if first is None else min(first, a)
            last = b if last is None else max(last, b)
    return {"replicates": n, "robot_ticks": rt, "worker_seconds": secs,
            "span_seconds": (last - first) if first is not None else 0.0}


def verdict(c: dict) -> str:
    """A comparison in words: which side is better, by how much, or that it cannot say."""
    if c.get("better") == "missing":
        return "no partner"
    if c["p"] is None and c["A"] == 0.5 and c.get("median_b") is not None and c["median_a"] == c["median_b"]:
        return "identical"
    if c.get("better") in (None, "neither"):
        return f"not significant ({c['magnitude']} A)" if c["p"] is not None else f"A = {c['A']:.2f} ({c['magnitude']})"
    return f"{c['better']} better ({c['magnitude']})"


def summary_table(comparisons: list[dict]) -> str:
    """The chapter at a glance: every pairwise comparison (sweeps have their own sections), both
    medians, p, A, the verdict and any flags."""
    rows = ["| study | robots | comparison | metric | median a | median b | p | A | verdict | flags |",
            "|---|---:|---|---|---:|---:|---:|---:|---|---|"]
    for c in comparisons:
        if c.get("sweep"):
            continue
        p = "-" if c["p"] is None else f"{c['p']:.3g}"
        mb = "-" if c["median_b"] is None else f"{c['median_b']:.4g}"
        rows.append(f"| {c['study']} | {c['robots'] if c['robots'] is not None else '-'} | {c['a']} vs {c['b']} "
                    f"| {c['metric']} | {c['median_a']:.4g} | {mb} | {p} | {c['A']:.3f} | {verdict(c)} "
                    f"| {'; '.join(c.get('flags', [])) or '-'} |")
    return "\n".join(rows) if len(rows) > 2 else "(no pairwise comparisons)"


def _json(x):
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    raise TypeError(type(x))


def run_ticks(st: Study, condition: str) -> int | None:
    """The run length a condition of a study was given (None where it is the scenario's)."""
    if st.exp is None:
        return None
    for c in st.exp.conditions:
        if c.name == condition:
            return c.ticks
    for s in st.exp.sweeps:
        if condition.startswith(s.name + "="):
            return s.ticks
    return None


def per_sample(ser: dict, a, b, metric: str, higher: bool = True) -> list[dict]:
    """The comparison of conditions ``a`` and ``b`` (keys of ``ser``, :meth:`Store.series`) at
    every sample both have in every replicate: the rank-sum test and A-test of the end
    comparison, per sample, with its tick.

    >>> s = {("x", None): [[{"tick": 10, "m": v}, {"tick": 20, "m": v + 5}] for v in range(8)],
    ...      ("y", None): [[{"tick": 10, "m": v}, {"tick": 20, "m": v}] for v in range(8)]}
    >>> [(r["tick"], r["better"]) for r in per_sample(s, ("x", None), ("y", None), "m")]
    [(10, 'neither'), (20, 'x')]
    """
    ra, rb = ser.get(a, []), ser.get(b, [])
    if not ra or not rb:
        return []
    n = min(min(len(r) for r in ra), min(len(r) for r in rb))
    out = []
    for i in range(n):
        va = [r[i][metric] for r in ra if metric in r[i]]
        vb = [r[i][metric] for r in rb if metric in r[i]]
        if not va or not vb:
            continue
        if len(set(va + vb)) == 1:
            c = {"median_a": float(va[0]), "median_b": float(vb[0]), "p": None, "A": 0.5, "better": "neither"}
        else:
            c = compare(va, vb, a[0], b[0], metric, higher).to_json()
        c["tick"] = int(ra[0][i]["tick"])
        out.append(c)
    return out


def over_time_lines(st: Study, ser: dict, figdir: Path | None = None) -> list[str]:
    """The report's lines for :attr:`Study.over_time`: per compared pair (a metric sampled over
    time), the first sample at which a is significantly better than b, how many samples are,
    the peak (the sample of a's highest median, and that of the largest A) and a plot of A."""
    from endocrine.style import SIM_TICK_S
    lines = []
    for spec in st.compare:
        a, b, metric, hib = spec[:4]
        keys_a = sorted(k for k in ser if k[0] == a)
        for ka in keys_a:
            kb = (b, ka[1])
            rows = per_sample(ser, ka, kb, metric, hib)
            if not rows:
                continue
            sig = [r for r in rows if r["better"] == a]
            worse = [r for r in rows if r["better"] == b]
            t = lambda r: f"{r['tick'] * SIM_TICK_S:g} s"
            peak = max(rows, key=lambda r: r["median_a"] if hib else -r["median_a"])
            best = max(rows, key=lambda r: r["A"] if hib else -r["A"])
            p = lambda r: "-" if r["p"] is None else f"{r['p']:.3g}"
            first = (f"first at {t(sig[0])} (p = {p(sig[0])}, A = {sig[0]['A']:.2f})" if sig else "at no sample")
            lines += [f"{metric} per sample, {a} vs {b}{'' if ka[1] is None else f' ({ka[1]} robots)'}: {a} is "
                      f"significantly better {first}; at {len(sig)} of {len(rows)} samples ({b} better at "
                      f"{len(worse)}). Peak of {a}: median {peak['median_a']:.4g} at {t(peak)} ({b} {peak['median_b']:.4g}, "
                      f"p = {p(peak)}, A = {peak['A']:.2f}); largest A: {best['A']:.2f} at {t(best)} (p = {p(best)}).", ""]
            for tick in st.at_ticks:
                r = next((r for r in rows if r["tick"] == tick), None)
                lines += [f"{metric} at tick {tick}, {a} vs {b}: " + (
                    "not sampled." if r is None else
                    f"median {r['median_a']:.4g} against {r['median_b']:.4g}, p = {p(r)}, A = {r['A']:.2f}, "
                    f"better: {r['better']}."), ""]
            if figdir is not None:
                from endocrine.lab.plots import _plt
                plt = _plt()
                fig, ax = plt.subplots(figsize=(7, 3.2))
                xs = [r["tick"] * SIM_TICK_S for r in rows]
                ax.plot(xs, [r["A"] for r in rows], "-", lw=1, label="A-test")
                ax.scatter([r["tick"] * SIM_TICK_S for r in sig], [r["A"] for r in sig], s=8, color="#2e7d32",
                           label=f"p < 0.05, {a} better")
                for y, ls in ((0.5, "-"), (0.71, "-."), (0.29, "-.")):
                    ax.axhline(y, color="#999999", ls=ls, lw=0.8)
                ax.set_ylim(0, 1)
                ax.set_xlabel("time (s)")
                ax.set_ylabel(f"A ({a} vs {b})")
                ax.set_title(f"{st.title}: {metric} per sample", fontsize=9)
                ax.legend(fontsize=7, loc="lower right")
                fig.tight_layout()
                f = figdir / f"{st.name}_{metric}_{a}_vs_{b}{'' if ka[1] is None else f'_n{ka[1]}'}_over_time.png"
                fig.savefig(f, dpi=110)
                plt.close(fig)
                lines += [f"![{metric} per sample](figures/{f.name})", ""]
    return lines


def analyse(st: Study, store: Store, figdir: Path, comparisons: list, study_flags: list | None = None) -> str:
    rows = store.finals()
    study_flags = [] if study_flags is None else study_flags
    lines = [f"## {st.title}", ""]
    groups: dict = {}
    for r in rows:
        groups.setdefault((r["condition"], r["robots"]), []).append(r)
    for spec in st.compare:
        a, b, metric, hib = spec[:4]
        # (a, b, metric, higher is better[, the one swarm size this pair is for])
        sizes = [spec[4]] if len(spec) > 4 else sorted({n for (c, n) in groups if c == a}, key=lambda x: (x is None, x))
        for n in sizes:
            if (a, n) not in groups:
                continue
            va = [r[metric] for r in groups[(a, n)]]
            if (b, n) not in groups:
                # a comparison is only ever between the same swarm size (and, within a study,
                # the same arena and target): a missing partner is reported, never replaced
                comparisons.append({"study": st.name, "robots": n, "a": a, "b": b, "metric": metric,
                                    "median_a": float(np.median(va)), "median_b": None, "p": None, "A": 0.5,
                                    "magnitude": "negligible", "n_a": len(va), "n_b": 0, "better": "missing",
                                    "flags": ["missing partner"]})
                continue
            vb = [r[metric] for r in groups[(b, n)]]
            if len(set(va + vb)) == 1:
                c = {"a": a, "b": b, "metric": metric, "median_a": float(np.median(va)), "median_b": float(np.median(vb)),
                     "p": None, "A": 0.5, "magnitude": "negligible", "n_a": len(va), "n_b": len(vb), "better": "neither"}
            else:
                c = compare(va, vb, a, b, metric, hib).to_json()
            c.update({"study": st.name, "robots": n, "flags": result_flags(va, vb, groups[(a, n)], groups[(b, n)],
                                                                             run_ticks(st, a), run_ticks(st, b))})
            comparisons.append(c)
    mine = [c for c in comparisons if c["study"] == st.name]
    if mine:
        lines += ["| robots | a | b | metric | median a | median b | p | A | magnitude | n | better | flags |",
                  "|---|---|---|---|---:|---:|---:|---:|---|---:|---|---|"]
        for c in mine:
            p = "-" if c["p"] is None else f"{c['p']:.3g}"
            flags = "; ".join(c.get("flags", [])) or "-"
            mb = "-" if c["median_b"] is None else f"{c['median_b']:.4g}"
            lines.append(f"| {c['robots']} | {c['a']} | {c['b']} | {c['metric']} | {c['median_a']:.4g} | {mb} "
                         f"| {p} | {c['A']:.3f} | {c['magnitude']} | {c['n_a']}/{c['n_b']} | {c['better']} | {flags} |")
        lines.append("")
    metric0 = (st.compare[0][2] if st.compare else (st.sweep[3] if st.sweep else (st.boxes[0] if st.boxes else None)))
    if metric0 and groups:
        from endocrine.lab.stats import cumulative_mean_consistency
        lines += [f"Consistency of {metric0} (Robinson's cumulative mean; the replicates from which the relative "
                  "deviation of the mean stays below 0.05):", "", "| condition | robots | replicates | enough |", "|---|---|---:|---:|"]
        from endocrine.lab.plots import natural_key
        for (c, n) in sorted(groups, key=lambda k: (natural_key(k[0]), k[1] is None, k[1])):
            vals = [r[metric0] for r in groups[(c, n)]]
            enough = cumulative_mean_consistency(vals)[1] if len(vals) > 2 else None
            lines.append(f"| {c} | {n} | {len(vals)} | {enough or 'not reached'} |")
        lines.append("")
    if st.scalability and groups:
        metric = st.boxes[0]
        lines += [f"{metric} per swarm size:", "", "| condition | robots | n | median | lower quartile | upper quartile |",
                  "|---|---:|---:|---:|---:|---:|"]
        for (c, n) in sorted(groups, key=lambda k: (k[0], k[1] is None, k[1])):
            vals = np.asarray([r[metric] for r in groups[(c, n)]], float)
            q1, med, q3 = np.percentile(vals, [25, 50, 75])
            lines.append(f"| {c} | {n} | {len(vals)} | {med:.4g} | {q1:.4g} | {q3:.4g} |")
        lines.append("")
    # a metric that never leaves its start value (every replicate of every condition)
    if st.series or st.boxes:
        ser = store.series()
        for metric in dict.fromkeys(st.series + st.boxes):
            if metric in ("tick",) or not ser:
                continue
            values = [s.get(metric) for reps in ser.values() for rep in reps for s in rep if metric in s]
            if values and len(set(values)) == 1:
                study_flags.append(f"{st.name}: {metric} never leaves {values[0]:g} in any replicate")
    from endocrine.lab.plots import a_test_curve, box_plot, time_series
    for metric in st.boxes:
        g = {k: [r[metric] for r in v] for k, v in groups.items()}
        targets = {k: float(np.median([r["target_pct"] for r in v])) for k, v in groups.items()} if st.targets else None
        f = figdir / f"{st.name}_{metric}_box.png"
        box_plot(g, metric, f, st.title, targets)
        lines += [f"![{metric}](figures/{f.name})", ""]
    if st.series:
        for metric in st.series:
            f = figdir / f"{st.name}_{metric}_time.png"
            time_series(ser, metric, f, st.title)
            lines += [f"![{metric} over time](figures/{f.name})", ""]
    if st.over_time:
        lines += over_time_lines(st, store.series(), figdir)
    if st.sweep:
        name, param, base, metric = st.sweep
        by = {}
        for (c, n), v in groups.items():
            if c.startswith(name + "="):
                by[float(c.split("=", 1)[1])] = [r[metric] for r in v]
        if base in by and len(by) > 1 and all(sorted(by[v]) == sorted(by[base]) for v in by):
            study_flags.append(f"{st.name}: every {param} of the sweep gives the same samples as {param} = {base:g}")
        if base in by:
            vals = sorted(by)
            As = [a_test(by[v], by[base]) for v in vals]
            f = figdir / f"{st.name}_atest.png"
            a_test_curve(vals, As, base, param, f, st.title)
            best = max(vals, key=lambda v: float(np.median(by[v])))
            lines += [f"![A-test](figures/{f.name})", "",
                      f"Best {param} by median {metric}: {best:g} (A = {a_test(by[best], by[base]):.3f} against {base:g}, "
                      f"{magnitude(a_test(by[best], by[base]))}).", ""]
            for v in vals:
                comparisons.append({"study": st.name, "a": f"{name}={v:g}", "b": f"{name}={base:g}", "metric": metric,
                                    "median_a": float(np.median(by[v])), "median_b": float(np.median(by[base])), "p": None,
                                    "A": a_test(by[v], by[base]), "magnitude": magnitude(a_test(by[v], by[base])),
                                    "n_a": len(by[v]), "n_b": len(by[base]), "robots": None,
                                    "better": "neither", "sweep": True})
    return "\n".join(lines)
