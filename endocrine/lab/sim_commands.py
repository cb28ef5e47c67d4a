"""The simulator's commands: ``endocrine run``, ``endocrine plot-trace``, ``endocrine bench``
(registered on the ``endocrine`` CLI)."""
from __future__ import annotations

import csv
import json
import math
import sys
import time
from pathlib import Path

import click
import numpy as np

from endocrine.lab.api import LIMITS
from endocrine.outputs import InputPath, OutputPath, force_option
from endocrine.backend.runtime import KernelError

from endocrine.sim import engine as E
from endocrine.sim.host import MAX_NEIGHBOURS


# what a model that passed its checks can still raise at run time (a divisor the checker could
# not bound, a value becoming NaN in checked mode): reported with its .endo location
RUNTIME_ERRORS = (ZeroDivisionError, KernelError, FloatingPointError)


def _params(pairs) -> dict:
    out = {}
    for p in pairs:
        name, eq, value = p.partition("=")
        if not eq or not name:
            raise click.UsageError(f"--param wants NAME=VALUE, got '{p}'")
        v = value.strip().lower()
        if v in ("true", "false"):
            out[name] = 1.0 if v == "true" else 0.0
            continue
        try:
            out[name] = float(value)
        except ValueError:
            raise click.UsageError(f"--param {name}: '{value}' is not a number (or true/false)") from None
    return out


def parse_sets(pairs) -> dict:
    """``--set KEY=VALUE`` pairs as {dotted scenario key: value}: the value is read as a TOML
    value (``20``, ``0.5``, ``true``, ``[0, 0, 1, 1]``, ``"text"``), else taken as text
    (``--set stop=target``). The scenario's schema checks them when they are applied."""
    import tomllib
    out = {}
    for p in pairs:
        key, eq, value = p.partition("=")
        key, value = key.strip(), value.strip()
        if not eq or not key:
            raise click.UsageError(f"--set wants KEY=VALUE (a dotted scenario key, e.g. robots.count=20), got '{p}'")
        if not value:
            raise click.UsageError(f"--set {key}: no value after '='")
        if key in out:
            raise click.UsageError(f"--set {key} given twice")
        try:
            out[key] = tomllib.loads(f"v = {value}")["v"]
        except (tomllib.TOMLDecodeError, RecursionError):
            out[key] = value
    return out


def SET_OPTION(f):
    """``--set KEY=VALUE`` (repeatable) on every command that takes a scenario."""
    return click.option("--set", "sets", multiple=True, metavar="KEY=VALUE",
                        help="change a scenario key, dotted (robots.count=20, sensors.contact_range=0.2; "
                             "repeatable); checked by the scenario's schema")(f)


def load_everything(model, scenario, params, robots=None, ticks=None, checked=True, sets=None):
    """(controller, simulation), or a click error naming what is wrong (:func:`endocrine.lab.api.prepare`).
    ``checked``: a value becoming NaN or infinite stops the run with robot, tick, value and .endo line;
    ``sets``: scenario keys to change ({dotted key: value})."""
    from endocrine.lab.api import EndocrineError, prepare
    try:
        return prepare(model, scenario, params, robots, ticks, checked, set=sets or None)
    except EndocrineError as e:
        if sets and e.args and str(e.args[0]).startswith("set: "):       # the option's own name
            e = EndocrineError("--set: " + e.args[0][5:], e.details, e.usage)
        raise _click_error(e) from None


def _click_error(e):
    """The click error for an :class:`endocrine.EndocrineError` (its diagnostics printed first)."""
    if e.details:
        click.echo(e.details, err=True)
    return click.UsageError(str(e)) if e.usage else click.ClickException(str(e))


def _verbosity(f):
    """``--quiet`` / ``--verbose`` for a long command (they set :mod:`endocrine.progress`)."""
    from endocrine import progress as P

    def set_level(ctx, param, value):
        # click processes the options given on the command line first, then the others: a
        # flag not given resets the level only when neither was given (CliRunner reuses a process)
        if not value:
            if "endocrine.verbosity" not in ctx.meta:
                P.set_level(P.NORMAL)
            return
        other = ctx.meta.get("endocrine.verbosity")
        if other and other != param.name:
            raise click.UsageError("--quiet and --verbose exclude each other")
        ctx.meta["endocrine.verbosity"] = param.name
        P.set_level(P.QUIET if param.name == "quiet" else P.VERBOSE)

    f = click.option("--verbose", "-v", is_flag=True, expose_value=False, callback=set_level,
                     help="more status lines on stderr (timings, every replicate)")(f)
    f = click.option("--quiet", "-q", is_flag=True, expose_value=False, callback=set_level,
                     help="no status or progress lines on stderr; results and errors only")(f)
    return f


def _say(message: str, verbose_only: bool = False) -> None:
    from endocrine.progress import NORMAL, VERBOSE, status
    status(message, at=VERBOSE if verbose_only else NORMAL)


def _progress(label: str, unit: str = "replicates"):
    """(callback (n, total), stop) for experiment/reproduce: a bar on a terminal, progress lines
    otherwise (every 10% or 30 s), nothing with --quiet."""
    from endocrine.progress import QUIET, LineProgress, level
    if level() == QUIET:
        return None, lambda: None
    if not sys.stderr.isatty():
        return LineProgress(label, unit=unit), lambda: None
    from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TaskProgressColumn, TextColumn,
                               TimeElapsedColumn, TimeRemainingColumn)
    prog = Progress(TextColumn(unit), BarColumn(), MofNCompleteColumn(), TaskProgressColumn(), TimeElapsedColumn(),
                    TimeRemainingColumn())
    prog.start()
    task = prog.add_task(label, total=None)

    def progress(n, total):
        if total is not None:
            prog.update(task, total=total, completed=n)
        else:
            prog.advance(task, n)
    return progress, prog.stop


def PLOT_OPTIONS(f):
    """--title, --xlabel, --ylabel, --style: on every plotting command."""
    for opt in reversed((
            click.option("--title", default=None, help="the figure's title (default: the database or model name)"),
            click.option("--xlabel", default=None, help="the x axis label (default: the quantity and its unit)"),
            click.option("--ylabel", default=None, help="the y axis label (default: the quantity and its unit)"),
            click.option("--style", default=None, metavar="NAME|FILE",
                         help="a matplotlib style (e.g. seaborn-v0_8-paper, ggplot) or a .mplstyle file"))):
        f = opt(f)
    return f


def _check_plot_options(output, style):
    """The output's format and the style, before anything is read or drawn."""
    from endocrine.style import StyleError, check_style
    if Path(output).suffix.lower() not in (".png", ".svg", ".pdf"):
        raise click.UsageError(f"-o {output}: the figure is written as .png, .svg or .pdf")
    try:
        check_style(style)
    except StyleError as e:
        raise click.UsageError(str(e))


#: ``endocrine bench --workload``: the model (under models/), its scenario, parameter values, changes to
#: the scenario, and the swarm size the scenario's own arena is taken for (None: its robots.count); the
#: arena is scaled from there at constant density. The active workloads never stop early and replace
#: delivered items (respawn), so that the swarm forages at the same density the whole run.
BENCH_WORKLOADS = {
    "default": {"model": "ch4/sleep.endo", "scenario": "ch4/octagon", "params": {}, "changes": {}, "base": None},
    # Th_A at its maximum: the retreat needs more than 100,000 ticks of avoiding without a visit to the
    # nest, so a run of up to 100,000 ticks never sleeps (sleep_after_deposit is false by default)
    "ch4-active": {"model": "ch4/timer.endo", "scenario": "ch4/octagon", "params": {"Th_A": 100000.0},
                   "changes": {"stop": "never", "respawn": True}, "base": 20},
    "hibas": {"model": "ch5/hibas.endo", "scenario": "ch5/two_area", "params": {},
              "changes": {"stop": "never", "respawn": True}, "base": 20},
    # the Chapter 3 runs that dominate `reproduce`: a point of the maze's Th_b sweep (System 1 at its
    # default Th_b = 150, 10 robots, 16,000 ticks; the maze's and office's Th_b and D sweeps are 2/3
    # of Chapter 3's robot-ticks). A mapping run never stops early (no items); the swarm spreads out
    # from its corner over the 16,000 ticks, so the bench runs whole sweep-point replicates
    # (`reps` of them, seeds 1, 2, ...) rather than one long run in which it would stay spread out.
    "ch3": {"model": "ch3/system1.endo", "scenario": "ch3/maze", "params": {}, "changes": {}, "base": None,
            "sizes": (10,), "ticks": 16000, "reps": 10},
}


def series(sim, r) -> dict:
    """One replicate's samples, {metric: [value per sample]} (``RunResult.series`` has them as a DataFrame)."""
    from endocrine.lab.api import RunResult
    return RunResult(sim, [r], {}).series_dict(r)


@click.command()
@click.argument("model", type=click.Path())
@click.option("--scenario", "scenario", required=True, help="a scenario name (e.g. ch4/octagon) or a TOML file")
@click.option("--robots", type=click.IntRange(1, LIMITS["robots"]), default=None, help="swarm size (default: the scenario's)")
@click.option("--trials", type=click.IntRange(1, LIMITS["trials"]), default=1, show_default=True, help="replicates")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True)
@click.option("--param", "params", multiple=True, metavar="NAME=VALUE", help="override a model parameter")
@click.option("--params-file", type=InputPath(), default=None,
              help="parameters from a TOML [params] table (what `endocrine tune` writes); --param wins")
@SET_OPTION
@click.option("--ticks", type=click.IntRange(1, LIMITS["ticks"]), default=None, help="default: the scenario's")
@click.option("--workers", type=click.IntRange(1, LIMITS["workers"]), default=1, show_default=True, help="threads over replicates")
@click.option("--json", "as_json", is_flag=True, help="one JSON object: config and every metric per replicate")
@click.option("--trace", type=OutputPath(), default=None,
              help="CSV of chosen robots' values every tick (replicate 0, or --trace-replicates)")
@click.option("--trace-robots", default="0", show_default=True, help="robots to trace, e.g. 0,1,2")
@click.option("--trace-replicates", default="0", show_default=True, metavar="K,K,...",
              help="--trace: the replicates to trace, e.g. 0,3 (the CSV's replicate column)")
@click.option("--reporter", "reporter_pairs", multiple=True, metavar="NAME=EXPR",
              help="a swarm-level value recorded at every sample and at the end, e.g. "
                   "'mean_sleep=mean(sleep)', 'resting=count(state == rest)', 'busy=fraction(holding)' "
                   "(repeatable; docs/experiments.md, 'Reporters')")
@click.option("--render", type=OutputPath(), default=None, help="picture (.png/.svg) or animation (.gif) of replicate 0")
@click.option("--render-every", type=click.IntRange(1, 10_000_000), default=None, metavar="TICKS",
              help="--render .gif: ticks between frames (default: at most 200 frames, at least 10 ticks apart)")
@click.option("--unchecked", is_flag=True, help="do not stop when a value becomes NaN or infinite (faster)")
@click.option("--csv", "csv_out", type=OutputPath(), default=None,
              help="write the final metrics, one row per replicate and one column per metric, as CSV")
@force_option
@_verbosity
def run(model, scenario, robots, trials, seed, params, params_file, ticks, workers, as_json, trace, trace_robots,
        render, unchecked, csv_out, render_every=None, force=False, trace_replicates="0", reporter_pairs=(),
        sets=()):
    """Run a model in a scenario of the simulator and print the metrics. A value becoming
    NaN or infinite stops the run with the robot, tick, value and .endo line (exit 1).
    The Python API does the same: ``endocrine.run(model, scenario, ...)`` (docs/python-api.md)."""
    from endocrine.lab.api import EndocrineError, simulate
    from endocrine.outputs import atomic_output, check_output
    values = {}
    if params_file:
        from endocrine.lab.tune import read_params_file
        try:
            values = read_params_file(params_file)
        except ValueError as e:
            raise click.ClickException(str(e))
    values.update(_params(params))
    scenario_sets = parse_sets(sets)
    early = [model, scenario, params_file]
    outs = [(opt, path) for opt, path in (("--trace", trace), ("--render", render), ("--csv", csv_out)) if path]
    for opt, path in outs:
        check_output(path, early, opt, force=force)
    for i, (opt_a, a) in enumerate(outs):
        for opt_b, b in outs[i + 1:]:
            if check_output(a).resolve() == check_output(b).resolve():
                raise click.UsageError(f"{opt_a} and {opt_b} name the same file")
    reporters = _reporters(reporter_pairs)
    ctl, sim = load_everything(model, scenario, values, robots, ticks, checked=not unchecked, sets=scenario_sets)
    from endocrine.lab.api import _trace_replicates, set_reporters
    try:
        set_reporters(sim, reporters, "--reporter")
        trace_reps = _trace_replicates(_numbers(trace_replicates, "--trace-replicates"), trials,
                                       "--trace-replicates")
    except EndocrineError as e:
        raise _click_error(e) from None
    inputs = ctl.input_files + [params_file]
    for opt, path in outs:
        check_output(path, inputs, opt, force=force)
    try:
        tids = [int(x) for x in trace_robots.split(",") if x.strip()] if trace else []
    except ValueError:
        raise click.UsageError(f"--trace-robots wants numbers like 0,1,2, got '{trace_robots}'")
    bad = [t for t in tids if not 0 <= t < sim.n_robots]
    if bad:
        raise click.UsageError(f"--trace-robots: robot {bad[0]} is not in a swarm of {sim.n_robots}")
    if render and Path(render).suffix.lower() not in (".png", ".svg", ".gif"):
        raise click.UsageError("--render wants a .png, .svg or .gif file")
    path_every = 0
    if render:
        from endocrine.lab.render import frame_every
        path_every = 10 if Path(render).suffix.lower() != ".gif" else frame_every(sim.n_ticks, render_every)
    try:
        result = _run_with_progress(simulate, sim, seed, trials, workers, tids, path_every, model, trace_reps)
    except RUNTIME_ERRORS as e:
        raise click.ClickException(f"the model failed while running: {e}")
    except EndocrineError as e:      # the scenario cannot hold this swarm (start region, items)
        raise _click_error(e) from None
    results = result.replicates
    if trace:
        with atomic_output(trace, inputs, "--trace", force) as tmp:
            write_trace(sim, [r for r in results if r.trace is not None], tids, tmp)
        _say(f"wrote {trace}")
    if render:
        from endocrine.lab.render import render_run
        with atomic_output(render, inputs, "--render", force) as tmp:
            _render_with_progress(render_run, sim, results[0], tmp, seed, path_every)
        _say(f"wrote {render}")
    if csv_out:
        with atomic_output(csv_out, inputs, "--csv", force) as tmp:
            result.final.to_csv(tmp, index=False)
        _say(f"wrote {csv_out}")
    doc = result.to_json()
    reps = doc["replicates"]
    if as_json:
        click.echo(json.dumps(doc, sort_keys=True))
        return
    keys = ["items_delivered", "energy", "energy_efficiency", "food_per_energy", "target_pct", "mapped_points",
            "correct_pct", "stop_tick"]
    # the metrics that apply to this model in this scenario (sim.runner.metrics_that_apply)
    shown = [k for k in keys if all(k in rep["final"] for rep in reps)]
    head = ["replicate"] + shown
    rows = [[str(rep["replicate"])] + [_fmt(rep["final"][k]) for k in shown] for rep in reps]
    if len(reps) > 1:
        rows.append(["median"] + [_fmt(float(np.median([np.nan if rep["final"][k] is None else rep["final"][k]
                                                         for rep in reps]))) for k in shown])
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(head)]
    click.echo(f"{ctl.model.name} in {sim.scenario.name}: {sim.n_robots} robots, {sim.n_ticks} ticks, seed {seed}")
    click.echo("  ".join(h.rjust(w) for h, w in zip(head, widths)))
    for r in rows:
        click.echo("  ".join(c.rjust(w) for c, w in zip(r, widths)))
    _print_jam(sim, reps)
    if sim.reporters:
        _print_reporters(sim, reps)
    _say(f"({result.seconds:.1f} s)")

@click.command()
@click.argument("model", type=click.Path())
@click.option("--scenario", required=True, help="a scenario name or a TOML file")
@click.option("--param", "ranges", multiple=True, required=True, metavar="NAME=LOW..HIGH", help="a parameter to tune")
@click.option("--population", type=click.IntRange(2, 10_000), default=30, show_default=True)
@click.option("--generations", type=click.IntRange(0, 10_000), default=30, show_default=True)
@click.option("--trials", type=click.IntRange(1, 1000), default=3, show_default=True, help="replicates per evaluation")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True)
@click.option("--objective", default="energy_efficiency", show_default=True,
              type=click.Choice([m for m in E.METRICS if m != "tick"]), help="the final metric to maximise")
@click.option("--minimize", is_flag=True, help="minimise the objective instead")
@click.option("--robots", type=click.IntRange(1, 100_000), default=None)
@click.option("--ticks", type=click.IntRange(1, 10_000_000), default=None)
@SET_OPTION
@click.option("--workers", type=click.IntRange(1, 256), default=1, show_default=True)
@click.option("--elite", type=click.IntRange(0, 1000), default=1, show_default=True, help="individuals kept unchanged")
@click.option("-o", "--output", type=OutputPath(), default=None, help="write the best values for `run --params-file`")
@click.option("--json", "as_json", is_flag=True, help="print the result and history as JSON")
@force_option
@_verbosity
def tune(model, scenario, ranges, population, generations, trials, seed, objective, minimize, robots, ticks,
         workers, elite, output, as_json, force=False, sets=()):
    """Tune parameters with an elitist genetic algorithm (DEAP; roulette-wheel selection),
    evaluating each individual by simulation; prints the best values and the history."""
    from endocrine.lab.tune import params_file_text, tune as run_tune
    bounds = {}
    for r in ranges:
        name, eq, rng = r.partition("=")
        lo, dots, hi = rng.partition("..")
        try:
            lo_v, hi_v = float(lo), float(hi)
        except ValueError:
            raise click.UsageError(f"--param wants NAME=LOW..HIGH, got '{r}'") from None
        if not eq or not dots or not lo_v < hi_v:
            raise click.UsageError(f"--param wants NAME=LOW..HIGH with LOW < HIGH, got '{r}'")
        bounds[name] = (lo_v, hi_v)
    if elite >= population:
        raise click.UsageError("--elite must be smaller than --population")
    from endocrine.outputs import atomic_write, check_output
    if output is not None:
        check_output(output, [model, scenario], "-o", force=force)
    ctl, sim = load_everything(model, scenario, {}, robots, ticks, sets=parse_sets(sets))
    try:
        ctl.param_vector_for({k: v[0] for k, v in bounds.items()})
        ctl.param_vector_for({k: v[1] for k, v in bounds.items()})
    except ValueError as e:
        raise click.ClickException(str(e))
    total = (population + population * generations) * trials
    try:
        res = _tune_with_progress(run_tune, sim, bounds, population, generations, trials, seed, objective,
                                  minimize, workers, elite, total)
    except RUNTIME_ERRORS as e:
        raise click.ClickException(f"the model failed while running: {e}")
    except ValueError as e:
        raise click.ClickException(str(e))
    header = (f"endocrine tune {model} --scenario {sim.scenario.name}: {sim.n_robots} robots, "
              f"population {population}, {generations} generations, {trials} trials, seed {seed}, "
              f"objective {'-' if minimize else ''}{objective}")
    if output:
        atomic_write(output, params_file_text(res, header), ctl.input_files, "-o", force)
        _say(f"wrote {output}")
    if as_json:
        from endocrine._version import __version__
        click.echo(json.dumps({"best": res.best, "fitness": res.fitness, "history": res.history,
                               "evaluations": res.evaluations, "config": header, "version": __version__}))
        return
    click.echo(header)
    click.echo(f"{'gen':>4} {'best':>12} {'mean':>12}  best parameters")
    for h in res.history:
        ps = ", ".join(f"{k}={v:.4g}" for k, v in h["best_params"].items())
        click.echo(f"{h['generation']:>4} {h['best']:>12.5g} {h['mean']:>12.5g}  {ps}")
    click.echo("best: " + ", ".join(f"{k} = {v:.6g}" for k, v in res.best.items()) + f"  ({objective} {res.fitness:.6g})")

@click.command()
@click.argument("file", type=InputPath())
@click.option("--out", "out", type=OutputPath(file_okay=False), default=None,
              help="results folder (default: out/<experiment name>)")
@click.option("--workers", type=click.IntRange(1, 256), default=1, show_default=True, help="local processes")
@click.option("--scheduler", default=None, metavar="tcp://HOST:PORT", help="run on a Dask distributed cluster")
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE",
              help="change a scenario key for every condition, sweep and grid (dotted, repeatable; wins over "
                   "the file's set tables; a key a sweep or grid varies is refused)")
@_verbosity
def experiment(file, out, workers, scheduler, sets=()):
    """Run an experiment file: conditions, sweeps and full-factorial grids x swarm sizes x
    replicates, into SQLite. Running the same command again resumes: only what is missing
    runs (with the same --set values). Progress: a bar on a terminal, else a line every 10%
    or 30 s. A [reporters] table declares swarm-level values recorded like the metrics
    (resting = "count(state == rest)"). Format: docs/experiments.md. Python:
    ``endocrine.experiment(file, set={...})``."""
    from endocrine.lab.api import EndocrineError, _experiment_of, experiment as run_experiment
    scenario_sets = parse_sets(sets)
    try:
        exp, _, _ = _experiment_of(file, scenario_sets, "--set")
    except EndocrineError as e:
        raise _click_error(e) from None
    out = Path(out or Path("out") / exp.name)
    from endocrine.outputs import check_output
    check_output(out, [file], "--out", folder=True)
    progress, stop = _progress(exp.name)
    try:
        res = run_experiment(file, out, workers, scheduler, progress, set=scenario_sets or None).summary
    except EndocrineError as e:
        raise _click_error(e) from None
    except RUNTIME_ERRORS as e:
        raise click.ClickException(f"a model failed while running (finished replicates are kept): {e}")
    except ValueError as e:
        raise click.ClickException(str(e))
    finally:
        stop()
    rate = res["robot_ticks"] / res["seconds"] if res["seconds"] > 0 else 0
    click.echo(f"{exp.name}: {res['ran']} replicates run, {res['skipped']} already stored, "
               f"{res['jobs']} in all; {res['seconds']:.1f} s, {rate:.3g} robot-ticks/s -> {res['database']}")

@click.command()
@click.argument("db", type=InputPath())
@click.option("--metric", default="energy_efficiency", show_default=True)
@click.option("--json", "as_json", is_flag=True)
@click.option("--consistency", is_flag=True, help="how many replicates are enough: the cumulative-mean test "
                                                  "and the A-test consistency analysis, per condition")
def stats(db, metric, as_json, consistency):
    """Compare the conditions of a results database, per swarm size: medians, the rank-sum
    p-value and the Vargha-Delaney A-test."""
    from endocrine.lab.experiment import ExperimentError, consistency as run_consistency, summarise
    if consistency:
        try:
            rows = run_consistency(Path(db), metric)
        except ExperimentError as e:
            raise click.ClickException(str(e))
        if as_json:
            click.echo(json.dumps(rows))
            return
        click.echo(f"{'condition':<16} {'robots':>6} {'replicates':>10} {'enough (cum. mean)':>19}  A-test consistency (size: max A)")
        for r in rows:
            at = ", ".join(f"{a['size']}: {a['max_A']:.3f}{'' if a['consistent'] else ' (!)'}" for a in r["a_test_consistency"])
            click.echo(f"{r['condition']:<16} {str(r['robots']):>6} {r['replicates']:>10} "
                       f"{str(r['enough_by_cumulative_mean'] or 'not reached'):>19}  {at}")
        return
    try:
        rows = summarise(Path(db), metric)
    except ExperimentError as e:
        raise click.ClickException(str(e))
    if as_json:
        click.echo(json.dumps(rows))
        return
    if not rows:
        click.echo("fewer than two conditions to compare")
        return
    wa = max([14] + [len(str(r["a"])) for r in rows])     # a grid's names are long: columns fit them
    wb = max([14] + [len(str(r["b"])) for r in rows])
    click.echo(f"{'robots':>6}  {'a':<{wa}} {'b':<{wb}} {'median a':>10} {'median b':>10} {'p':>9} {'A':>6}  magnitude  better")
    for r in rows:
        click.echo(f"{str(r['robots']):>6}  {r['a']:<{wa}} {r['b']:<{wb}} {r['median_a']:>10.4g} {r['median_b']:>10.4g} "
                   f"{r['p']:>9.3g} {r['A']:>6.3f}  {r['magnitude']:<10} {r['better']}")

@click.command()
@click.argument("chapter", type=click.Choice(["ch3", "ch4", "ch5", "ch6", "all"]))
@click.option("--out", type=OutputPath(file_okay=False), default="out/reproduce", show_default=True)
@click.option("--quick", is_flag=True, help="a small version for CI: few replicates, short runs, coarse sweeps")
@click.option("--replicates", type=click.IntRange(1, 100_000), default=None, help="override every replicate count")
@click.option("--workers", type=click.IntRange(1, 256), default=1, show_default=True)
@click.option("--scheduler", default=None, metavar="tcp://HOST:PORT", help="run on a Dask distributed cluster")
@click.option("--allow-degenerate", is_flag=True, help="exit 0 even when a comparison is degenerate (identical "
                                                       "samples, a missing partner); they stay flagged")
@click.option("--thesis-wear", is_flag=True, help="Chapter 6's wear sweep reaches its loss after the thesis' "
                                                  "1.75 km (default: 175 m, what a robot covers in a run)")
@click.option("--report-only", is_flag=True, help="run nothing: report what OUT holds now (a partial or "
                                                  "still-running reproduction)")
@click.option("--readings", is_flag=True, help="also run the chapter's key studies under every reading of the "
                                               "thesis' open points (models/CH/readings.toml) and add a Readings "
                                               "table to the report")
@click.option("--readings-full-sweep", is_flag=True, help="with --readings: run the readings at every point of the "
                                                          "key studies' sweeps, not only at the points the readings "
                                                          "file's [run] table names (Chapter 6: targets 50, 100, 150)")
@_verbosity
def reproduce(chapter, out, quick, replicates, workers, scheduler, allow_degenerate, thesis_wear, report_only,
              readings, readings_full_sweep):
    """Run the thesis' protocols for a chapter (or all) and write report.md and results.json
    into OUT/<chapter>/. Resumable: running it again runs only what is missing."""
    from endocrine.lab.api import EndocrineError, reproduce as run_reproduce
    if readings_full_sweep and not readings:
        raise click.UsageError("--readings-full-sweep goes with --readings")
    chapters = ["ch3", "ch4", "ch5", "ch6"] if chapter == "all" else [chapter]
    t0 = time.perf_counter()
    total_rt = 0
    degenerate = 0
    for ch in chapters:
        progress, stop = _progress(ch)
        try:
            res = run_reproduce(ch, Path(out), quick, replicates, workers, scheduler, progress,
                                wear="thesis" if thesis_wear else "run", report_only=report_only,
                                readings=readings, readings_full_sweep=readings_full_sweep).results[ch]
        except EndocrineError as e:
            raise _click_error(e) from None
        except RUNTIME_ERRORS as e:
            raise click.ClickException(f"a model failed while running (finished replicates are kept): {e}")
        finally:
            stop()
        total_rt += res["robot_ticks"]
        n_better = sum(1 for c in res["comparisons"] if c["better"] not in ("neither",))
        click.echo(f"{ch}: {len(res['comparisons'])} comparisons ({n_better} significant), "
                   f"{res['wall_seconds']:.0f} s -> {Path(out) / ch / 'report.md'}")
        degenerate += res.get("degenerate", 0)
        if res.get("flags"):
            click.echo(f"{ch}: {len(res['flags'])} flags (see the report's Flags section)", err=True)
    wall = time.perf_counter() - t0
    click.echo(f"{wall:.0f} s in all, {total_rt:.3g} robot-ticks")
    if degenerate and not allow_degenerate:
        click.echo(f"{degenerate} degenerate comparisons (identical samples or a missing partner): exit 3; "
                   "--allow-degenerate to accept them", err=True)
        sys.exit(3)

@click.command()
@click.argument("db", type=InputPath())
@click.option("--metric", default="energy_efficiency", show_default=True)
@click.option("-o", "--output", type=OutputPath(), required=True, help="PNG or SVG; a box plot per condition and size")
@click.option("--over-time", is_flag=True, help="the metric over time, mean and 95% band, instead")
@click.option("--sweep", "sweeps", multiple=True, metavar="PARAM",
              help="a parameter sweep instead: once for the median with its IQR band over PARAM, twice for a "
                   "heatmap of the median over two parameters (a model parameter, a scenario key as set.KEY "
                   "or dotted, or robots); where other axes vary, one panel per combination of them "
                   "(at most 16), or an error naming them: pick with --where")
@click.option("--where", "wheres", multiple=True, metavar="AXIS=VALUE",
              help="only the replicates whose AXIS (a parameter, a scenario key, robots, or group: the sweep "
                   "or grid) has VALUE (repeatable)")
@click.option("--robots", type=click.IntRange(1, 100_000), default=None,
              help="--sweep with two parameters: the swarm size to show")
@PLOT_OPTIONS
@force_option
def plot(db, metric, output, over_time, sweeps, robots, title, xlabel, ylabel, style, force=False, wheres=()):
    """Plot a results database without rerunning anything: box plots per condition (default),
    the metric over time (--over-time), or a parameter sweep (--sweep: never pooled over
    the other axes of a grid; they make panels, or --where picks their values)."""
    from endocrine.lab.experiment import ExperimentError, Store
    from endocrine.lab.plots import PlotError, box_plot, sweep_heatmap, sweep_line, sweep_rows, time_series
    from endocrine.outputs import atomic_output, check_output
    _check_plot_options(output, style)
    if len(sweeps) > 2:
        raise click.UsageError("--sweep: one parameter (a line) or two (a heatmap), not more")
    if sweeps and over_time:
        raise click.UsageError("--sweep and --over-time draw different figures; choose one")
    if len(sweeps) == 2 and sweeps[0] == sweeps[1]:
        raise click.UsageError(f"--sweep {sweeps[0]} given twice; a heatmap needs two different parameters")
    where = {}
    for w in wheres:
        k, eq, v = w.partition("=")
        if not eq or not k.strip() or not v.strip():
            raise click.UsageError(f"--where wants AXIS=VALUE (e.g. gamma_A=0.4, robots.count=4), got '{w}'")
        where[k.strip()] = v.strip()
    if where and not sweeps:
        raise click.UsageError("--where picks the values of a sweep's other axes; give --sweep PARAM")
    check_output(output, [db], "-o", force=force)
    from endocrine.lab.experiment import check_metric
    try:
        store = Store(Path(db), readonly=True)
        rows = store.finals()
        if not rows:
            raise click.ClickException(f"{db} holds no results")
        check_metric(rows, metric, db)
    except ExperimentError as e:
        raise click.ClickException(str(e))
    from endocrine.lab.plots import default_title as _title
    meta = dict(store.db.execute("SELECT key, value FROM meta").fetchall())
    kind = "sweep" if sweeps else "time" if over_time else "box"
    default_title = _title(meta, metric, kind) if title is None else title
    labels = {"xlabel": xlabel, "ylabel": ylabel, "style": style}
    try:
        with atomic_output(output, [db], "-o", force) as tmp:
            if sweeps:
                srows = sweep_rows(store, where)
                if len(sweeps) == 1:
                    sweep_line(srows, sweeps[0], metric, tmp, default_title, **labels)
                else:
                    sweep_heatmap(srows, sweeps[0], sweeps[1], metric, tmp, default_title, robots=robots,
                                  **labels)
            elif over_time:
                time_series(store.series(), metric, tmp, default_title, **labels)
            else:
                groups = {}
                for r in rows:
                    groups.setdefault((r["condition"], r["robots"]), []).append(r[metric])
                box_plot(groups, metric, tmp, default_title, **labels)
    except PlotError as e:
        raise click.ClickException(f"{db}: {e}")
    except ExperimentError as e:
        raise click.ClickException(str(e))
    click.echo(f"wrote {output}", err=True)

@click.command()
@click.argument("db", type=InputPath())
@click.option("-o", "--output", type=OutputPath(), required=True, help="the file to write (.csv or .parquet)")
@click.option("--format", "fmt", type=click.Choice(["csv", "parquet"]), default=None,
              help="default: from the extension of -o")
@click.option("--table", type=click.Choice(["final", "series"]), default="final", show_default=True,
              help="final: one row per replicate; series: one row per stored sample")
@force_option
def export(db, output, fmt, table, force=False):
    """Export a results database as a table with one column per metric: the final values
    (one row per replicate, with condition, robots, replicate, seed and the parameters a
    condition set) or the stored samples. Parquet needs pyarrow (pip install "endocrine[data]").
    Python: ``endocrine.load_results(db).final``."""
    from endocrine.lab.api import EndocrineError, load_results
    from endocrine.outputs import atomic_output, check_output
    if fmt is None:
        fmt = Path(output).suffix.lstrip(".").lower()
        if fmt not in ("csv", "parquet"):
            raise click.UsageError(f"cannot tell the format from '{output}'; give --format csv|parquet")
    check_output(output, [db], "-o", force=force)
    if fmt == "parquet":
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            raise click.ClickException('--format parquet needs pyarrow: pip install "endocrine[data]" '
                                       "(or pyarrow)") from None
    try:
        res = load_results(db)
    except EndocrineError as e:
        raise _click_error(e) from None
    df = res.final if table == "final" else res.series
    if df.empty:
        raise click.ClickException(f"{db} holds no {'results' if table == 'final' else 'samples'}")
    with atomic_output(output, [db], "-o", force) as tmp:
        if fmt == "csv":
            df.to_csv(tmp, index=False)
        else:
            df.to_parquet(tmp, index=False)
    click.echo(f"wrote {output}: {len(df)} rows, {df.shape[1]} columns", err=True)

@click.command("plot-trace")
@click.argument("trace", type=InputPath())
@click.option("-o", "--output", type=OutputPath(), required=True, help="PNG or SVG")
@click.option("--model", "model", type=InputPath(), default=None,
              help="the traced model: its state order fixes the state colours (as in graph and --render) "
                   "and its host gives the units")
@click.option("--scenario", "scenario", default=None,
              help="the trace's scenario: its areas name the members of the host's family 'area' "
                   "(food[grass], not food[1])")
@PLOT_OPTIONS
@force_option
def plot_trace(trace, output, model, scenario, title, xlabel, ylabel, style, force=False):
    """Draw a trace CSV written by `endocrine run --trace`: hormones over time, states shaded,
    outputs with their units in a panel of their own; a panel per robot and traced replicate
    (`run --trace-replicates`), each labelled with its replicate."""
    from endocrine.lab.render import plot_trace_file
    from endocrine.outputs import atomic_output
    _check_plot_options(output, style)
    states, profile, traced = None, None, None
    if model:
        import endocrine
        res = endocrine.check_file(model)
        if res.model is None:
            raise click.ClickException(f"{model} has errors; run `endocrine check {model}`")
        states, profile, traced = [s.name for s in res.model.states], res.profile, res.model
    areas = None
    if scenario:
        from endocrine.sim.scenario import ScenarioError, load
        try:
            areas = [r.name for r in load(scenario).areas]
        except ScenarioError as e:
            raise click.ClickException(str(e))
    try:
        with atomic_output(output, [trace] + ([model] if model else []), "-o", force) as tmp:
            plot_trace_file(trace, tmp, states=states, profile=profile, title=title, xlabel=xlabel,
                            ylabel=ylabel, style=style, model=traced, areas=areas)
    except ValueError as e:
        raise click.ClickException(str(e))
    click.echo(f"wrote {output}", err=True)

@click.command()
@click.option("--workload", type=click.Choice(list(BENCH_WORKLOADS)), default="default", show_default=True,
              help="default: the Chapter 4 sleep model (robots rest most of the time); ch4-active: the Chapter 4 "
                   "timer that never sleeps, every robot foraging; hibas: Chapter 5 with its messages; ch3: a "
                   "point of Chapter 3's maze Th_b sweep (10 robots, 10 replicates of 16,000 ticks by default)")
@click.option("--model", "model", default=None, type=click.Path(),
              help="the default workload's model (default: models/ch4/sleep.endo)")
@click.option("--scenario", default=None, help="the default workload's scenario (default: ch4/octagon)")
@click.option("--robots", "sizes", multiple=True, type=click.IntRange(1, 200_000), help="sizes (repeatable)")
@click.option("--ticks", type=click.IntRange(10, 1_000_000), default=None, help="ticks per size (default: ~2e6 robot-ticks)")
@SET_OPTION
@_verbosity
def bench(workload, model, scenario, sizes, ticks, sets=()):
    """Robot-ticks per second per core for growing swarms at constant density, and the
    scaling exponent of the cost per tick from the smallest to the largest size.

    The arena, its walls, regions and items are scaled with the swarm (lengths by
    sqrt(N/N0), item counts by N/N0). Only the compiled tick loop is timed, one replicate,
    one thread; robot-ticks count the ticks the replicate ran (its stop rule may end it
    early). "per CPU-s": robot-ticks per CPU-second of the replicate's thread, set-up
    included (the figure to compare on a shared machine). Peak RSS is the process's so
    far; bytes per robot are the peak memory Python allocates for a replicate of that size
    (its arrays, grids and set-up, fixed costs included: a 100-tick replicate under
    tracemalloc) divided by the robots. The workloads are in docs/performance.md."""
    import resource
    from endocrine._resources import models_dir
    from endocrine.sim.scenario import load, scaled
    from endocrine.sim.runner import Simulation
    import endocrine
    w = BENCH_WORKLOADS[workload]
    if workload != "default" and (model or scenario):
        raise click.UsageError(f"--model and --scenario choose the default workload's model and scenario; "
                               f"--workload {workload} runs {w['model']} in {w['scenario']} (leave them out)")
    model = model or str(models_dir() / w["model"])
    from pydantic import ValidationError
    from endocrine.sim.scenario import ScenarioError
    sizes = sorted(sizes or w.get("sizes", (20, 200, 2000, 20000)))
    reps = w.get("reps", 1)
    try:
        from endocrine.lab.experiment import scenario_with
        sc0 = scenario_with(scenario or w["scenario"], parse_sets(sets),
                            _bench_scenario(load(scenario or w["scenario"]), w))
        ctl = endocrine.compile_model(model, params=w["params"] or None)
    except (ScenarioError, ValueError, ValidationError) as e:
        raise click.ClickException(str(e))
    rest = [s for s, b in zip(ctl.layout.states, ctl.layout.behaviours) if b == "idle"]
    _say(f"workload {workload}: {ctl.model.name} in {sc0.name}"
         + (f" ({', '.join(f'{k} = {v:g}' for k, v in w['params'].items())})" if w["params"] else ""))
    rows = []
    for n in sizes:
        try:
            sc = scaled(sc0, n)
        except ValidationError as e:
            raise click.ClickException(f"scenario '{sc0.name}' scaled to {n} robots is invalid: {e}")
        T = ticks or w.get("ticks") or max(20, int(2e6 / n))
        sim = Simulation(ctl, sc, robots=n, ticks=T)
        t_warm = time.perf_counter()
        Simulation(ctl, sc, robots=n, ticks=5).run_replicate(0, 0)          # compile / warm up
        _say(f"{n} robots: arena scaled by {math.sqrt(n / sc0.robots.count):.3g} in length; warm-up "
             f"{time.perf_counter() - t_warm:.2f} s; timing {T} ticks" + (f" x {reps} replicates" if reps > 1 else ""),
             verbose_only=True)
        cpu, dt, ran = 0.0, 0.0, 0
        delivered = 0
        for k in range(reps):                     # replicates 0, 1, ... of seed 1
            cpu0 = time.thread_time()
            r = sim.run_replicate(k, 1)
            cpu += time.thread_time() - cpu0      # CPU seconds of the replicates, set-up included
            dt += r.loop_seconds                  # the compiled tick loop, not the set-up
            ran += r.stop_tick
            delivered += r.delivered
        rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss     # KiB on Linux
        per_robot = _replicate_bytes(ctl, sc, n) / n
        rows.append((n, ran, dt, n * ran / dt))
        resting = 100.0 * sum(r.jam.get(f"time:{s}", 0.0) for s in rest)
        click.echo(f"{n:>7} robots  {ran:>7} ticks  {n * ran / dt:>12.3e} robot-ticks/s  {dt / ran * 1e3:8.3f} ms/tick"
                   + (f" ({reps} replicates)" if reps > 1 else "") +
                   f"  peak RSS {rss / 1024:7.1f} MiB  {per_robot:8.0f} B/robot"
                   f"  {n * ran / cpu:10.3e} per CPU-s  resting {resting:5.1f} %  delivered {delivered}"
                   + (f"  (stopped at tick {ran} of {T})" if ran < T * reps else ""))
    if len(rows) > 1:
        (n0, T0, d0, _), (n1, T1, d1, _) = rows[0], rows[-1]
        exp = math.log((d1 / T1) / (d0 / T0)) / math.log(n1 / n0)
        click.echo(f"scaling exponent of time per tick, {n0} -> {n1} robots: {exp:.2f} (1.00 = linear)")


#: the simulator's commands, in the order `endocrine --help` lists them
SIM_COMMANDS = (run, tune, experiment, stats, reproduce, plot, export, plot_trace, bench)


def register(main: click.Group):
    """Add the simulator's commands to the `endocrine` group."""
    for command in SIM_COMMANDS:
        main.add_command(command)


def _reporters(pairs) -> dict:
    """{name: expression} from --reporter NAME=EXPR options (checked against the model later)."""
    out = {}
    for p in pairs:
        name, eq, text = p.partition("=")
        name = name.strip()
        if not eq or not name or not text.strip():
            raise click.UsageError(f"--reporter wants NAME=EXPRESSION (e.g. mean_sleep=mean(sleep)), got '{p}'")
        if name in out:
            raise click.UsageError(f"--reporter {name} given twice")
        out[name] = text.strip()
    return out


def _numbers(text: str, option: str) -> list[int]:
    try:
        return [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise click.UsageError(f"{option} wants numbers like 0,2, got '{text}'") from None


def _print_reporters(sim, reps):
    """The reporters' final values, one row per replicate."""
    names = list(sim.reporters.names)
    head = ["replicate"] + names
    rows = [[str(rep["replicate"])] + [_fmt(round(rep["final"][k], 6)) if math.isfinite(rep["final"][k]) else
                                      str(rep["final"][k]) for k in names] for rep in reps]
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(head)]
    click.echo("reporters at the end:")
    click.echo("  ".join(h.rjust(w) for h, w in zip(head, widths)))
    for r in rows:
        click.echo("  ".join(c.rjust(w) for c, w in zip(r, widths)))


def _replicate_bytes(ctl, sc, n: int) -> int:
    """Peak bytes Python allocates (NumPy's arrays included) to set up and run a 100-tick replicate
    of n robots: the memory a replicate of that swarm needs beside the process's fixed part."""
    import tracemalloc
    from endocrine.sim.runner import Simulation
    tracemalloc.start()
    try:
        Simulation(ctl, sc, robots=n, ticks=100).run_replicate(0, 1)
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def workload(name: str):
    """(controller, scenario) of a ``bench`` workload, unscaled (``scenario.scaled`` sizes it):
    for benchmarks that run the same task (benchmarks/mesa_ch4.py)."""
    import endocrine
    from endocrine._resources import models_dir
    from endocrine.sim.scenario import load
    w = BENCH_WORKLOADS[name]
    return (endocrine.compile_model(str(models_dir() / w["model"]), params=w["params"] or None),
            _bench_scenario(load(w["scenario"]), w))


def _bench_scenario(sc, w):
    """The workload's scenario: its changes applied, and its robots.count set to the size its arena
    is taken for (the robot types keep their proportions)."""
    ch = w["changes"]
    if not ch and w["base"] is None:
        return sc
    data = sc.model_dump()
    if "stop" in ch:
        data["stop"] = ch["stop"]
    if "respawn" in ch:
        data["items"]["respawn"] = ch["respawn"]
    if w["base"] is not None:
        data["robots"]["count"] = w["base"]
    return type(sc).model_validate(data)


def _tune_with_progress(run_tune, sim, bounds, population, generations, trials, seed, objective, minimize,
                        workers, elite, total):
    from endocrine.progress import QUIET, level
    if level() == QUIET or not sys.stderr.isatty():
        return run_tune(sim, bounds, population, generations, trials, seed, objective, minimize, workers, elite)
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn
    with Progress(TextColumn("evaluations"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn(),
                  transient=True) as prog:
        task = prog.add_task("tune", total=total)
        return run_tune(sim, bounds, population, generations, trials, seed, objective, minimize, workers, elite,
                        progress=lambda: prog.advance(task))


def _print_jam(sim, reps):
    """The jam figures (spec section 4b): how much robots were blocked, how many carry an item at
    the end, how far they got from the nest, and where their time went."""
    states = list(sim.ctl.layout.states)
    jam = [("blocked %", "blocked_pct"), ("worst robot blocked %", "blocked_pct_max"), ("turning on the spot %", "turning_pct"),
           ("carrying at end", "carrying_end"), ("furthest from nest (m)", "max_dist_from_nest"),
           ("median furthest (m)", "median_max_dist_from_nest")]
    jam = [(h, k) for h, k in jam if all(k in rep["final"] for rep in reps)]     # those that apply
    head = ["replicate"] + [h for h, _ in jam] + [f"time in {s} %" for s in states]
    rows = [[str(rep["replicate"])] + [_fmt(round(rep["final"][k], 2)) for _, k in jam]
            + [_fmt(round(100 * rep["final"].get(f"time:{s}", 0.0), 1)) for s in states] for rep in reps]
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(head)]
    click.echo("jams and time per state (docs/simulator.md, 'Jams'):")
    click.echo("  ".join(h.rjust(w) for h, w in zip(head, widths)))
    for r in rows:
        click.echo("  ".join(c.rjust(w) for c, w in zip(r, widths)))
    dropped = sum(rep["final"].get("messages_dropped", 0) for rep in reps)
    if dropped:
        click.echo(f"warning: {dropped} range-and-bearing messages were dropped (more than "
                   f"{MAX_NEIGHBOURS} neighbours)", err=True)


def _fmt(v: float | None) -> str:
    if v is None or not math.isfinite(v):          # a metric that is undefined (JSON's null is NaN)
        return "nan" if v is None or math.isnan(v) else str(v)
    if float(v).is_integer() and abs(v) < 1e9:
        return str(int(v))
    return f"{v:.4g}"


def _run_with_progress(simulate, sim, seed, trials, workers, tids, path_every, model, trace_reps=(0,)):
    from endocrine.progress import QUIET, level
    if level() == QUIET or not sys.stderr.isatty() or trials * sim.n_robots * sim.n_ticks < 2e6:
        return simulate(sim, seed, trials, workers, tids, path_every, model=model, trace_replicates=trace_reps)
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn
    with Progress(TextColumn("replicates"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  TimeRemainingColumn(), transient=True) as prog:
        task = prog.add_task("run", total=trials)
        return simulate(sim, seed, trials, workers, tids, path_every, progress=lambda: prog.advance(task), model=model,
                        trace_replicates=trace_reps)


def _render_with_progress(render_run, sim, r, path, seed, every):
    """A GIF's frames with a progress bar on a terminal, a line saying how many otherwise."""
    if Path(path).suffix.lower() != ".gif":
        return render_run(sim, r, path, seed)
    n = int(np.sum(~np.all(np.isnan(r.paths[:, :, 0]), axis=1)))
    if not sys.stderr.isatty():
        click.echo(f"rendering {n} frames, one every {every} ticks ({every / 10:g} s)...", err=True)
        return render_run(sim, r, path, seed, every)
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn
    with Progress(TextColumn("rendering frames"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn(),
                  transient=True) as prog:
        task = prog.add_task("render", total=n)
        return render_run(sim, r, path, seed, every, progress=lambda done, total: prog.update(task, completed=done))


def write_trace(sim, results, tids, path):
    """The traces of ``results`` (ReplicateResults that kept one; a single one is taken too) as
    CSV: tick, robot, replicate, every traced value, state."""
    if not isinstance(results, (list, tuple)):
        results = [results]
    cols = sim.trace_columns()
    states = sim.ctl.layout.states
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["tick", "robot", "replicate"] + cols[:-1] + ["state"])
        for r in results:
            for t in range(r.trace.shape[0]):
                for q, rid in enumerate(tids):
                    vals = r.trace[t, q]
                    w.writerow([t, rid, r.replicate] + [repr(float(v)) for v in vals[:-1]] +
                               [states[int(vals[-1])] if states else ""])
