"""Tuning parameters with a genetic algorithm, as the thesis tuned its timer baseline: elitist,
fitness-proportionate (roulette-wheel) selection, population 30, 30-50 generations, the
fitness a metric of the simulation (energy efficiency for Chapter 4). Built on DEAP.

* Genes are the parameters scaled to [0, 1] within their bounds. Variation: blend crossover
  (DEAP ``cxBlend``, alpha 0.5, probability 0.7) and Gaussian mutation (``mutGaussian``,
  sigma 0.1, per-gene probability 0.3, individual probability 0.3), clamped to the bounds.
* Selection: ``selRoulette`` on the fitness shifted to be positive (roulette needs positive
  weights; energy efficiency can be negative): weight = fitness - min + 1e-9.
* Elitism: the best ``elite`` individuals pass unchanged to the next generation.
* Fitness: the mean of the objective over ``trials`` replicates with the same seeds for
  every individual (common random numbers), so that individuals are compared on the same
  environments and the run is deterministic for a seed. An individual met before (an elite,
  an unchanged copy) is not simulated again.
* Early stopping (``patience``): the GA stops when the best fitness has not improved by more
  than ``tolerance`` (relative) for ``patience`` generations; ``None`` runs every generation.
* Re-evaluation (``finalists``, ``reevaluate``): the best of a noisy GA is the individual that
  was luckiest on its few trials (the winner's curse). With ``finalists`` > 0 the best distinct
  individuals of the last population are each run again on ``reevaluate`` fresh seeds (none of
  the GA's), and the one with the best mean there is the result; its ``fitness`` is that
  out-of-sample mean, and ``ga_fitness`` the mean on the GA's own trials.
"""
from __future__ import annotations

import math
import random
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from endocrine.sim import engine as E
from endocrine.sim.runner import Simulation


@dataclass
class TuneResult:
    best: dict[str, float]
    fitness: float
    history: list[dict] = field(default_factory=list)
    evaluations: int = 0
    #: the winner's fitness on the GA's own trials (equal to ``fitness`` without re-evaluation)
    ga_fitness: float | None = None
    #: the finalists' re-evaluation: [{"params", "ga_fitness", "mean", "median"}], best first
    reevaluation: list[dict] = field(default_factory=list)
    #: robot-ticks simulated (every evaluation's length times the swarm size)
    robot_ticks: int = 0

    @property
    def generations(self) -> int:
        """Generations run after the first population (fewer than asked when it stopped early)."""
        return len(self.history) - 1


def tune(sim: Simulation, bounds: dict[str, tuple[float, float]], population: int = 30, generations: int = 30,
         trials: int = 3, seed: int = 0, objective: str = "energy_efficiency", minimize: bool = False,
         workers: int = 1, elite: int = 1, progress=None, patience: int | None = None,
         tolerance: float = 1e-3, finalists: int = 0, reevaluate: int = 10) -> TuneResult:
    from deap import base, tools

    if objective not in E.METRICS or objective == "tick":
        raise ValueError(f"unknown objective '{objective}'; choose from {', '.join(m for m in E.METRICS if m != 'tick')}")
    from endocrine.sim.runner import METRIC_APPLIES, metrics_that_apply, runner_module
    if objective in METRIC_APPLIES and objective not in metrics_that_apply(sim):
        raise ValueError(f"objective '{objective}' does not apply to model '{sim.ctl.model.name}' in scenario "
                         f"'{sim.scenario.name}': it counts only where {METRIC_APPLIES[objective]}")
    runner_module(sim.ctl)          # compile or load once, before any thread starts
    names = list(bounds)
    col = E.METRICS.index(objective)
    sign = -1.0 if minimize else 1.0
    cache: dict[tuple, float] = {}
    work = [0]                      # robot-ticks simulated
    eval_seed = seed + 1

    def key_of(ind) -> tuple:
        """An individual's genes as a cache key."""
        return tuple(round(g, 12) for g in ind)

    def decode(ind) -> dict[str, float]:
        return {n: bounds[n][0] + g * (bounds[n][1] - bounds[n][0]) for n, g in zip(names, ind)}

    def run_jobs(jobs, run_seed) -> dict[tuple, list[float]]:
        """(key, parameter vector, replicate) jobs -> key -> the objective of each replicate."""
        results: dict[tuple, list[float]] = {}

        def one(job):
            key, P, k = job
            r = sim.run_replicate(k, run_seed, P=P)
            return key, float(r.samples[-1, col]) if len(r.samples) else 0.0, int(r.stop_tick) * sim.n_robots

        def gather(done):
            # in this thread only: the counts are not shared with the simulating threads
            for key, v, ticks in done:
                results.setdefault(key, []).append(v)
                work[0] += ticks
                if progress:
                    progress()

        if workers > 1:
            with ThreadPoolExecutor(max_workers=workers) as pool:
                gather(pool.map(one, jobs))
        else:
            gather(map(one, jobs))
        return results

    def evaluate_all(inds):
        todo = []
        for ind in inds:
            key = key_of(ind)
            if key not in cache:
                todo.append((key, sim.ctl.param_vector_for(decode(ind))))
        jobs = [(key, P, k) for key, P in dict(todo).items() for k in range(trials)]
        results = run_jobs(jobs, eval_seed)
        for key, vals in results.items():
            cache[key] = sign * float(np.mean(vals))
        for ind in inds:
            ind.fitness.values = (cache[key_of(ind)],)

    class Fitness(base.Fitness):
        weights = (1.0,)

    class Individual(list):
        def __init__(self, *a):
            super().__init__(*a)
            self.fitness = Fitness()

    saved = random.getstate()
    random.seed(seed)
    try:
        pop = [Individual(random.random() for _ in names) for _ in range(population)]
        evaluate_all(pop)
        history = []

        def record(gen):
            f = [i.fitness.values[0] * sign for i in pop]
            best = max(pop, key=lambda i: i.fitness.values[0])
            history.append({"generation": gen, "best": best.fitness.values[0] * sign, "mean": float(np.mean(f)),
                            "worst": float(min(f) if not minimize else max(f)), "best_params": decode(best)})
        record(0)
        for gen in range(1, generations + 1):
            elites = [Individual(i) for i in tools.selBest(pop, elite)]
            for e_, src in zip(elites, tools.selBest(pop, elite)):
                e_.fitness.values = src.fitness.values
            lo = min(i.fitness.values[0] for i in pop)
            shadow = []
            for i in pop:
                c = Individual(i)
                c.fitness.values = (i.fitness.values[0] - lo + 1e-9,)
                shadow.append(c)
            chosen = tools.selRoulette(shadow, population - elite)
            offspring = [Individual(c) for c in chosen]
            for a, b in zip(offspring[::2], offspring[1::2]):
                if random.random() < 0.7:
                    tools.cxBlend(a, b, alpha=0.5)
            for m in offspring:
                if random.random() < 0.3:
                    tools.mutGaussian(m, mu=0.0, sigma=0.1, indpb=0.3)
            for m in offspring:
                for k in range(len(m)):
                    m[k] = min(1.0, max(0.0, m[k]))
            evaluate_all(offspring)
            pop = elites + offspring
            record(gen)
            if patience and gen >= patience:
                then, now = history[-1 - patience]["best"], history[-1]["best"]
                if abs(now - then) <= tolerance * max(abs(then), 1e-12):
                    break
        best = max(pop, key=lambda i: i.fitness.values[0])
        evaluations = len(cache) * trials
        if not finalists:
            return TuneResult(best=decode(best), fitness=best.fitness.values[0] * sign, history=history,
                              evaluations=evaluations, ga_fitness=best.fitness.values[0] * sign, robot_ticks=work[0])
        ranked, seen = [], set()
        for ind in sorted(pop, key=lambda i: -i.fitness.values[0]):
            key = key_of(ind)
            if key not in seen:
                seen.add(key)
                ranked.append((key, ind))
        ranked = ranked[:finalists]
        # fresh seeds: the GA's trials use eval_seed, an experiment usually a small seed
        fresh = eval_seed + 1_000_003
        res = run_jobs([(key, sim.ctl.param_vector_for(decode(ind)), k) for key, ind in ranked
                        for k in range(reevaluate)], fresh)
        table = [{"params": decode(ind), "ga_fitness": ind.fitness.values[0] * sign,
                  "mean": float(np.mean(res[key])), "median": float(np.median(res[key]))} for key, ind in ranked]
        table.sort(key=lambda row: -sign * row["mean"])
        top = table[0]
        return TuneResult(best=top["params"], fitness=top["mean"], history=history,
                          evaluations=evaluations + len(ranked) * reevaluate, ga_fitness=top["ga_fitness"],
                          reevaluation=table, robot_ticks=work[0])
    finally:
        random.setstate(saved)


def params_file_text(result: TuneResult, header: str) -> str:
    lines = [f"# {line}" for line in header.splitlines()]
    lines += [f"# best {result.history[-1]['best']:.6g} after {len(result.history) - 1} generations", "", "[params]"]
    lines += [f"{k} = {v!r}" for k, v in result.best.items()]
    return "\n".join(lines) + "\n"


def read_params_file(path) -> dict[str, float]:
    import tomllib
    with open(path, "rb") as fh:
        try:
            data = tomllib.load(fh)
        except tomllib.TOMLDecodeError as e:
            raise ValueError(f"{path}: {e}") from None
        except RecursionError:
            raise ValueError(f"{path}: arrays or tables nested too deeply to read") from None
    params = data.get("params")
    if not isinstance(params, dict):
        raise ValueError(f"{path}: no [params] table")
    out = {}
    for k, v in params.items():
        if isinstance(v, bool):
            v = float(v)
        if not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ValueError(f"{path}: params.{k} must be a number, got {v!r}")
        out[k] = float(v)
    return out
