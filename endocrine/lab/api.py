"""The Python API: simulations, experiments and reproductions from Python (a notebook, a
script), with results as pandas DataFrames. The ``endocrine`` commands ``run``,
``experiment``, ``reproduce`` and ``export`` are thin layers over these functions.

- :func:`run` runs a model in a scenario and returns a :class:`RunResult` (``.final``,
  ``.series``, ``.trace``, ``.config``);
- :func:`experiment` runs (or resumes) an experiment file or dict into SQLite and returns an
  :class:`ExperimentResult`;
- :func:`reproduce` runs a chapter's thesis protocols (:class:`ReproduceResult`);
- :func:`load_results` reads a results database into DataFrames (:class:`Results`).

Bad input raises :class:`EndocrineError` (a ``ValueError``) with a message naming the file,
key or value; a model that fails while running raises :class:`endocrine.KernelError` (a value
became NaN or infinite) or ``ZeroDivisionError`` with its .endo location.

>>> import endocrine
>>> try:
...     endocrine.run("no/such/model.endo", "ch4/octagon")
... except endocrine.EndocrineError as e:
...     print(e)
no such model file: no/such/model.endo
>>> try:
...     endocrine.experiment({"name": "x", "replicates": 0, "conditions": []})
... except endocrine.EndocrineError as e:
...     print(e)
experiment: replicates: Input should be greater than or equal to 1 (got 0)
"""
from __future__ import annotations

import html
import json
import time
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Iterable

from endocrine._version import __version__
from endocrine.progress import VERBOSE, status
from endocrine.style import SIM_TICK_S

if TYPE_CHECKING:      # pragma: no cover
    import pandas as pd

__all__ = ["EndocrineError", "RunResult", "ExperimentResult", "ReproduceResult", "Results", "run", "prepare",
           "simulate", "experiment", "reproduce", "load_results", "TICK_SECONDS"]

#: the length of one simulator tick in seconds (the engine's dt)
TICK_SECONDS = SIM_TICK_S      # seconds per tick (the one declaration: endocrine.style)


class EndocrineError(ValueError):
    """Bad input (a missing file, a model with errors, a scenario that cannot serve a model, a
    bad parameter): ``str(e)`` is the message followed by ``e.details``, the rendered diagnostics
    of a model with errors (else ""); ``e.args[0]`` is the message alone; ``e.usage`` is True
    for a mistake in the call itself (exit 2 in the CLI)."""

    def __init__(self, message: str, details: str = "", usage: bool = False):
        super().__init__(message)
        self.details = details
        self.usage = usage

    def __str__(self) -> str:
        # a notebook or a log shows str(e): the diagnostics belong in it, not only in e.details
        message = super().__str__()
        return f"{message}\n{self.details}" if self.details else message


# ---- loading ------------------------------------------------------------------------------
def _scenario(scenario, ticks, sets=None):
    from endocrine.lab.experiment import short_run
    from endocrine.sim.scenario import Scenario, ScenarioError, load
    if isinstance(scenario, Scenario):
        sc = scenario
    else:
        try:
            sc = load(str(scenario))
        except ScenarioError as e:
            raise EndocrineError(str(e)) from None
        except UnicodeDecodeError:
            raise EndocrineError(f"scenario {scenario}: not UTF-8 text") from None
    if sets:
        sc = _scenario_set(sc, sets)
    return short_run(sc, ticks)


def _scenario_set(sc, sets):
    """The scenario with dotted keys changed, the result validated whole by the scenario's schema
    (never ``model_copy(update=...)``, which skips validation)."""
    from endocrine.lab.experiment import scenario_with
    from endocrine.sim.scenario import ScenarioError
    if not isinstance(sets, Mapping):
        raise EndocrineError(f"set must be a dict of scenario keys, e.g. {{'robots.count': 20}}, got "
                             f"{type(sets).__name__}", usage=True)
    bad = [k for k in sets if not isinstance(k, str) or not k]
    if bad:
        raise EndocrineError(f"set: a scenario key is a dotted name such as 'sensors.contact_range', got {bad[0]!r}",
                             usage=True)
    try:
        return scenario_with(sc.name, dict(sets), base=sc)
    except ScenarioError as e:
        raise EndocrineError(f"set: {e}") from None


def _controller(model, params, checked):
    """(controller, files it was read from) for a path, an IR model or a compiled Controller."""
    from endocrine.lang import ir
    from endocrine.backend.runtime import Controller
    from endocrine.backend.targets import compile_model
    if isinstance(model, Controller):
        ctl = model
        if params:
            # a new controller on the same kernel: the caller's keeps its parameters
            new = Controller(ctl.model, ctl.kernel, ctl.target, dict(ctl.params), checked=ctl.checked,
                             source=ctl.source, spans=ctl.spans)
            try:
                new.set_params(params)
            except ValueError as e:
                raise EndocrineError(str(e)) from None
            ctl = new
        return ctl, list(getattr(model, "input_files", []) or [])
    if isinstance(model, ir.Model):
        try:
            return compile_model(model, params=params, checked=checked), [f for f in model.files if f]
        except ValueError as e:
            raise EndocrineError(str(e)) from None
    if not isinstance(model, (str, Path)):
        raise EndocrineError(f"model must be a path to a .endo file or a compiled Controller, got "
                             f"{type(model).__name__}", usage=True)
    if not Path(model).is_file():
        raise EndocrineError(f"no such model file: {model}", usage=True)
    from endocrine.lang.frontend import check_file
    res = check_file(model)
    if not res.ok:
        from endocrine.lang.diagnostics import render
        details = "\n".join(render(d, res.sources) for d in res.diagnostics)
        raise EndocrineError(f"{model} has errors; nothing run", details=details)
    try:
        ctl = compile_model(res.model, params=params, checked=checked)
    except ValueError as e:
        raise EndocrineError(str(e)) from None
    return ctl, [str(model)] + [f for f in res.model.files if f]


def _scenario_files(scenario) -> list[str]:
    """The scenario's file (a name such as ch4/octagon is its file under models/), if any."""
    from endocrine.sim.scenario import Scenario, ScenarioError, find
    if isinstance(scenario, Scenario):
        return []
    try:
        return [str(find(str(scenario)))]
    except (ScenarioError, OSError):
        return [str(scenario)] if str(scenario).endswith(".toml") else []


def prepare(model, scenario, params: Mapping[str, float] | None = None, robots: int | None = None,
            ticks: int | None = None, checked: bool = True, set: Mapping[str, object] | None = None):
    """(controller, simulation) ready to run: the model checked and compiled (or a compiled
    Controller taken as it is, with ``params`` applied to a copy), the scenario loaded (a name
    such as ``"ch4/octagon"``, a TOML file or a Scenario) with the scenario keys in ``set``
    changed (dotted, ``{"robots.count": 20}``; validated by the scenario's schema), and the two
    checked against each other. ``checked``: a value becoming NaN or infinite stops the run with
    robot, tick, value and .endo line. The controller's ``input_files`` lists the files read."""
    from endocrine.sim.runner import ScenarioMismatch, Simulation
    for name, v in (("robots", robots), ("ticks", ticks)):
        if v is not None:
            _check_count(name, v, high=LIMITS[name])
    if params is not None and not isinstance(params, Mapping):
        raise EndocrineError(f"params are a dict of parameter name -> number, got {type(params).__name__}",
                             usage=True)
    sc = _scenario(scenario, ticks, set)
    ctl, files = _controller(model, dict(params or {}), checked)
    if ctl.target != "numba":
        raise EndocrineError(f"the simulator runs compiled (numba) controllers; got target '{ctl.target}' "
                             "(compile_model(..., target='numba'))", usage=True)
    ctl.input_files = files + _scenario_files(scenario)
    try:
        sim = Simulation(ctl, sc, robots=robots, ticks=ticks)
    except (ScenarioMismatch, ValueError) as e:
        raise EndocrineError(str(e)) from None
    sim.scenario_set = dict(set or {})          # recorded in the run's config
    return ctl, sim


# ---- running ----------------------------------------------------------------------------------
def run(model, scenario, robots: int | None = None, trials: int = 1, params: Mapping[str, float] | None = None,
        seed: int = 0, ticks: int | None = None, workers: int = 1, trace=False, checked: bool = True,
        reporters: Mapping[str, str] | None = None, trace_replicates: Iterable[int] | None = None,
        set: Mapping[str, object] | None = None) -> "RunResult":
    """Run a model in a scenario of the simulator: ``trials`` replicates with ``seed`` (the
    numbers of ``endocrine run --seed``; the same whatever ``workers``).

    ``model``: a .endo path or a compiled :class:`~endocrine.Controller`; ``scenario``: a name
    (``"ch4/octagon"``), a TOML file or a Scenario; ``robots``, ``ticks``: default the
    scenario's; ``params``: parameter overrides; ``set``: scenario keys to change, dotted
    (``{"robots.count": 20, "sensors.contact_range": 0.2}``, what ``endocrine run --set`` does;
    the changed scenario is validated by its schema, and a bad key or value raises
    :class:`EndocrineError` naming it); ``trace``: True keeps every robot's hormones, state,
    inputs and outputs every tick of replicate 0 (``.trace``), or a list of robot numbers to
    keep; ``trace_replicates``: the replicates to trace (default ``[0]``; ``.traces``);
    ``reporters``: swarm-level values to record at every sample and at the end, ``{name:
    expression}`` such as ``{"mean_sleep": "mean(sleep)", "resting": "count(state == rest)"}``
    (docs/experiments.md, "Reporters"), checked against the model before anything runs.
    Returns a :class:`RunResult`.

    >>> try:
    ...     run("models/ch4/sleep.endo", "ch4/octagon", set={"sensors.contact_range": -1})
    ... except EndocrineError as e:
    ...     print(e)
    set: scenario 'octagon': sensors.contact_range = -1: Input should be greater than 0
    """
    _check_count("trials", trials, high=LIMITS["trials"])
    _check_count("workers", workers, high=LIMITS["workers"])
    _check_count("seed", seed, low=0)
    ctl, sim = prepare(model, scenario, params, robots, ticks, checked, set=set)
    set_reporters(sim, reporters, "run(reporters=...)")
    reps = _trace_replicates(trace_replicates, trials, "trace_replicates")
    if trace is True:
        tids = list(range(sim.n_robots))
    elif trace is False or trace is None:
        tids = []
    else:
        try:
            tids = [int(t) for t in trace]
        except (TypeError, ValueError):
            raise EndocrineError(f"trace must be True, False or robot numbers, got {trace!r}", usage=True) from None
    if trace_replicates is not None and not tids:
        tids = list(range(sim.n_robots))        # replicates asked for, robots not: every robot
    return simulate(sim, seed=seed, trials=trials, workers=workers, trace_robots=tids,
                    model=model if isinstance(model, (str, Path)) else None, trace_replicates=reps)


def set_reporters(sim, reporters, where: str = "reporters") -> None:
    """Check ``reporters`` ({name: expression}) against the simulation's model and scenario and
    set them on it (``sim.reporters``); an :class:`EndocrineError` naming ``where`` otherwise."""
    from endocrine.lab.reporters import ReporterError, reporter_set
    if reporters is not None and not isinstance(reporters, Mapping):
        raise EndocrineError(f"{where}: reporters are a dict of name -> expression, got "
                             f"{type(reporters).__name__}", usage=True)
    try:
        sim.reporters = reporter_set(sim, dict(reporters or {}), where)
    except ReporterError as e:
        raise EndocrineError(str(e), usage=True) from None


def _trace_replicates(reps, trials: int, where: str) -> list[int]:
    """The replicates to trace (default [0]), each a replicate of the run."""
    if reps is None:
        return [0]
    try:
        out = sorted({int(k) for k in reps}) if not isinstance(reps, (str, bytes)) else None
    except (TypeError, ValueError):
        out = None
    if out is None or (not isinstance(reps, (str, bytes)) and any(isinstance(k, bool) or (isinstance(k, float)
                                                                   and not k.is_integer()) for k in reps)):
        raise EndocrineError(f"{where} must be replicate numbers such as [0, 2], got {reps!r}", usage=True)
    bad = [k for k in out if not 0 <= k < trials]
    if bad:
        raise EndocrineError(f"{where}: replicate {bad[0]} is not among the {trials} replicates run (0.."
                             f"{trials - 1})", usage=True)
    if not out:
        raise EndocrineError(f"{where}: no replicate given", usage=True)
    return out


#: the largest counts a run takes, as `endocrine run` does (its --robots, --trials, --ticks, --workers)
LIMITS = {"robots": 100_000, "trials": 100_000, "ticks": 10_000_000, "workers": 256}


def _check_count(name, v, low=1, high=None):
    if isinstance(v, bool) or not isinstance(v, int) or v < low:
        raise EndocrineError(f"{name} must be a whole number >= {low}, got {v!r}", usage=True)
    if high is not None and v > high:
        raise EndocrineError(f"{name} must be at most {high:,}, got {v:,}", usage=True)


def simulate(sim, seed: int = 0, trials: int = 1, workers: int = 1, trace_robots: Iterable[int] = (),
             path_every: int = 0, progress=None, model=None, trace_replicates: Iterable[int] = (0,)) -> "RunResult":
    """Run a prepared simulation (:func:`prepare`, with reporters set by :func:`set_reporters`):
    what :func:`run` and ``endocrine run`` do after loading. ``progress()`` is called after
    each replicate; ``trace_robots`` are traced in each of ``trace_replicates``."""
    from endocrine.sim.runner import engine_is_compiled
    tids = list(trace_robots)
    bad = [t for t in tids if not 0 <= t < sim.n_robots]
    if bad:
        raise EndocrineError(f"trace: robot {bad[0]} is not in a swarm of {sim.n_robots}", usage=True)
    if not engine_is_compiled():
        status("compiling the simulator engine (once per installed version; about two minutes on a 2-core "
               "machine)...")
    status(f"running {sim.ctl.model.name} in {sim.scenario.name}: {sim.n_robots} robots, {sim.n_ticks} ticks, "
           f"{trials} replicate{'s' if trials != 1 else ''}, seed {seed}", at=VERBOSE)
    t0 = time.perf_counter()
    try:
        results = sim.run(seed, trials, workers, tids, path_every, progress=progress,
                          trace_replicates=tuple(trace_replicates))
    except ValueError as e:      # the scenario cannot hold this swarm (start region, items)
        raise EndocrineError(str(e)) from None
    wall = time.perf_counter() - t0
    ctl = sim.ctl
    config = {"model": str(model) if model is not None else ctl.model.name, "model_name": ctl.model.name,
              "scenario": sim.scenario.name, "robots": sim.n_robots, "ticks": sim.n_ticks, "trials": trials,
              "seed": seed, "params": dict(ctl.params), "sample_every": sim.scenario.sample_every,
              "version": __version__}
    if sim.reporters:
        config["reporters"] = {r.name: r.text for r in sim.reporters.reporters}
    if tids:
        config["trace_replicates"] = [k for k in sorted(set(trace_replicates)) if k < trials]
    if getattr(sim, "scenario_set", None):
        config["set"] = dict(sim.scenario_set)       # the scenario keys changed (run(set=...), --set)
    for r in results:
        status(f"  replicate {r.replicate}: {r.loop_seconds:.2f} s in the tick loop, stopped at tick {r.stop_tick}",
               at=VERBOSE)
    return RunResult(sim, results, config, tids, wall)


# ---- DataFrames ------------------------------------------------------------------------------
def _pd():
    import pandas as pd
    return pd


def _metric_order(names: Iterable[str]) -> list[str]:
    """The engine's metrics first (in their order), then the stop tick, occupancy, jam figures."""
    from endocrine.sim import engine as E
    names = list(dict.fromkeys(names))
    first = [m for m in E.METRICS if m != "tick" and m in names] + [m for m in ("stop_tick",) if m in names]
    rest = [m for m in names if m not in first]
    key = lambda m: (0 if m.startswith("occupancy:") else 2 if ":" in m else 1)
    return first + sorted(rest, key=key)


def _html_table(df, max_rows: int = 12) -> str:
    return df.to_html(max_rows=max_rows, float_format=lambda v: f"{v:.4g}", border=0)


class RunResult:
    """What :func:`run` returns.

    - ``final``: a DataFrame, one row per replicate (``replicate``, ``seed``, then one column
      per metric: the engine's metrics, ``stop_tick``, ``occupancy:<state>``, the jam figures
      and ``time:<state>``/``blocked:<state>``; see docs/simulator.md);
    - ``series``: long form, one row per replicate, sample and metric: ``replicate``,
      ``time`` (s), ``tick``, ``metric``, ``value``;
    - ``trace`` (with ``trace=``): replicate 0's traced robots every tick, an xarray Dataset
      (dims ``tick``, ``robot``) when xarray is installed, else the DataFrame ``trace_frame``
      (one row per replicate, tick and robot); ``traces``: {replicate: trace} for every
      replicate of ``trace_replicates``;
    - reporters (``reporters=``): a column of ``final`` and a ``metric`` of ``series`` each;
    - ``config``: model, scenario, robots, ticks, trials, seed, parameters, endocrine version;
    - ``to_csv(path, table="final")``, ``to_json()`` (what ``endocrine run --json`` prints).
    """

    def __init__(self, sim, replicates: list, config: dict, trace_robots=(), seconds: float = 0.0):
        self.sim = sim
        self.replicates = replicates          # the simulator's ReplicateResult objects
        self.config = config
        self.trace_robots = list(trace_robots)
        self.seconds = seconds
        self._final = self._series = self._trace_frame = None

    # plain data
    @property
    def model_name(self) -> str:
        return self.sim.ctl.model.name

    @property
    def state_names(self) -> list[str]:
        return list(self.sim.ctl.layout.states)

    @property
    def metric_names(self) -> list[str]:
        return [c for c in self.final.columns if c not in ("replicate", "seed")]

    def finals(self) -> list[dict]:
        """The final metrics of each replicate, as dicts (``endocrine.sim.runner.final_metrics``)."""
        from endocrine.sim.runner import final_metrics
        return [final_metrics(self.sim, r) for r in self.replicates]

    def series_dict(self, r) -> dict:
        """One replicate's samples: {metric: [value per sample]} (the ``tick`` column included)."""
        from endocrine.sim.runner import metric_columns, sample_rows
        rows = sample_rows(self.sim, r)
        return {c: rows[:, k].tolist() for k, c in enumerate(metric_columns(self.sim))}

    def to_json(self) -> dict:
        """{"config": ..., "replicates": [{"replicate", "final", "series"}]}: ``endocrine run --json``.
        A value that is not a number (a reporter's mean over no active robot) is null."""
        import math
        clean = lambda d: {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in d.items()}
        cleans = lambda d: {k: [None if isinstance(x, float) and not math.isfinite(x) else x for x in v]
                            for k, v in d.items()}
        return {"config": self.config,
                "replicates": [{"replicate": r.replicate, "final": clean(f), "series": cleans(self.series_dict(r))}
                               for r, f in zip(self.replicates, self.finals())]}

    @property
    def final(self) -> "pd.DataFrame":
        if self._final is None:
            pd = _pd()
            rows = self.finals()
            cols = _metric_order(k for row in rows for k in row)
            data = [{"replicate": r.replicate, "seed": self.config["seed"], **{c: f.get(c) for c in cols}}
                    for r, f in zip(self.replicates, rows)]
            self._final = pd.DataFrame(data, columns=["replicate", "seed"] + cols)
        return self._final

    @property
    def series(self) -> "pd.DataFrame":
        if self._series is None:
            pd = _pd()
            import numpy as np
            from endocrine.sim.runner import metric_columns, sample_rows
            metrics = metric_columns(self.sim)[1:]
            parts = []
            for r in self.replicates:
                s = sample_rows(self.sim, r)
                n = s.shape[0]
                ticks = s[:, 0].astype(np.int64)
                parts.append(pd.DataFrame({
                    "replicate": np.full(n * len(metrics), r.replicate, dtype=np.int64),
                    "time": np.tile(ticks * TICK_SECONDS, len(metrics)),
                    "tick": np.tile(ticks, len(metrics)),
                    "metric": np.repeat(metrics, n),
                    "value": s[:, 1:1 + len(metrics)].T.reshape(-1)}))
            df = pd.concat(parts, ignore_index=True) if parts else pd.DataFrame(
                columns=["replicate", "time", "tick", "metric", "value"])
            self._series = df.sort_values(["replicate", "metric", "tick"], kind="stable").reset_index(drop=True)
        return self._series

    @property
    def traced_replicates(self) -> list[int]:
        """The replicates that kept a trace (``trace_replicates``; none without ``trace=``)."""
        if not self.trace_robots:
            return []
        return [r.replicate for r in self.replicates if r.trace is not None]

    def _trace(self, k: int | None = None):
        done = self.traced_replicates
        if not done:
            raise EndocrineError("this run kept no trace; run it with trace=True (or trace=[robot numbers])")
        if k is None:
            k = done[0]
        if k not in done:
            raise EndocrineError(f"replicate {k} kept no trace; traced: {', '.join(map(str, done))} "
                                 "(run it with trace_replicates=[...])")
        return next(r.trace for r in self.replicates if r.replicate == k)

    @property
    def trace_frame(self) -> "pd.DataFrame":
        """The traces as a DataFrame: one row per traced replicate, tick and traced robot:
        ``tick``, ``time`` (s), ``robot``, ``replicate``, each hormone (by name),
        ``memory:<m>``, ``prev:<let>``, ``input:<x>``, ``output:<o>`` and ``state`` (the
        state's name)."""
        if self._trace_frame is None:
            pd = _pd()
            import numpy as np
            cols = self.sim.trace_columns()
            states = self.sim.ctl.layout.states
            parts = []
            for k in (self.traced_replicates or [None]):
                tr = self._trace(k)
                T, R, C = tr.shape
                flat = tr.reshape(T * R, C)
                data = {"tick": np.repeat(np.arange(T), R), "time": np.repeat(np.arange(T), R) * TICK_SECONDS,
                        "robot": np.tile(np.asarray(self.trace_robots[:R], dtype=np.int64), T),
                        "replicate": np.full(T * R, k, dtype=np.int64)}
                for j, c in enumerate(cols[:-1]):
                    data[c] = flat[:, j]
                data["state"] = pd.Categorical.from_codes(flat[:, -1].astype(np.int64), categories=list(states)) \
                    if states else [""] * (T * R)
                parts.append(pd.DataFrame(data))
            self._trace_frame = pd.concat(parts, ignore_index=True) if len(parts) > 1 else parts[0]
        return self._trace_frame

    @property
    def trace(self):
        """The trace of the first traced replicate (replicate 0 unless ``trace_replicates`` says
        otherwise): an xarray Dataset (dims ``tick`` and ``robot``; a variable per hormone, memory,
        input, output and ``state``; coordinate ``time`` in seconds; attribute ``replicate``)
        when xarray is installed (``pip install "endocrine[data]"``), else :attr:`trace_frame`.
        :attr:`traces` has every traced replicate."""
        return self.trace_of(None)

    @property
    def traces(self) -> dict:
        """{replicate: its trace} for every traced replicate (each as :attr:`trace` describes)."""
        return {k: self.trace_of(k) for k in self.traced_replicates}

    def trace_of(self, k: int | None):
        """The trace of replicate ``k`` (see :attr:`trace`); None: the first traced replicate."""
        try:
            import xarray as xr
        except ImportError:
            self._trace(k)                     # no such trace: the error
            f = self.trace_frame
            return f[f["replicate"] == (self.traced_replicates[0] if k is None else k)].reset_index(drop=True)
        import numpy as np
        tr = self._trace(k)
        rep = self.traced_replicates[0] if k is None else k
        T, R, _ = tr.shape
        cols = self.sim.trace_columns()
        kinds = {"memory:": "memory", "prev:": "previous value", "input:": "input", "output:": "output"}
        data = {}
        for j, c in enumerate(cols[:-1]):
            kind = next((v for p, v in kinds.items() if c.startswith(p)), "hormone")
            data[c] = (("tick", "robot"), tr[:, :, j].copy(), {"kind": kind})
        states = list(self.sim.ctl.layout.states)
        idx = tr[:, :, -1].astype(np.int64)
        data["state"] = (("tick", "robot"), np.asarray(states, dtype=object)[idx] if states else
                         np.full((T, R), "", dtype=object), {"kind": "state"})
        return xr.Dataset(data, coords={"tick": np.arange(T), "robot": np.asarray(self.trace_robots[:R]),
                                        "time": ("tick", np.arange(T) * TICK_SECONDS, {"units": "s"})},
                          attrs={"model": self.model_name, "scenario": self.config["scenario"],
                                 "seed": self.config["seed"], "replicate": rep, "endocrine": __version__})

    def to_csv(self, path, table: str = "final") -> Path:
        """Write ``final`` (default), ``series`` or ``trace`` (the :attr:`trace_frame`) as CSV,
        atomically, never onto the model or scenario file. Returns the path."""
        import click

        from endocrine.outputs import OutputError, atomic_output
        frames = {"final": lambda: self.final, "series": lambda: self.series, "trace": lambda: self.trace_frame}
        if table not in frames:
            raise EndocrineError(f"table must be one of {', '.join(frames)}, got {table!r}", usage=True)
        df = frames[table]()
        try:
            with atomic_output(path, getattr(self.sim.ctl, "input_files", [])) as tmp:
                df.to_csv(tmp, index=False)
        except click.ClickException as e:           # an OutputError, or a full disk
            raise EndocrineError(e.format_message(), usage=isinstance(e, OutputError)) from None
        return Path(path)

    def _summary(self) -> str:
        c = self.config
        return (f"{self.model_name} in {c['scenario']}: {c['robots']} robots, {c['ticks']} ticks, "
                f"{c['trials']} replicate{'s' if c['trials'] != 1 else ''}, seed {c['seed']}")

    def __repr__(self) -> str:
        f = self.final
        shown = [m for m in ("items_delivered", "energy", "energy_efficiency", "blocked_pct") if m in f]
        med = ", ".join(f"{m} {f[m].median():.4g}" for m in shown)
        tr = f"; trace of {len(self.trace_robots)} robots" if self.trace_robots else ""
        return (f"<RunResult {self._summary()}; median {med}{tr}; states {', '.join(self.state_names)}; "
                f".final {f.shape[0]}x{f.shape[1]}, .series {len(self.series)} rows>")

    def _repr_html_(self) -> str:
        return (f"<p><b>RunResult</b> {html.escape(self._summary())} (endocrine {__version__}, "
                f"{self.seconds:.1f} s)</p>" + _html_table(self.final))


# ---- experiments -------------------------------------------------------------------------------
def _experiment_of(spec, sets=None, where: str = "set"):
    """(Experiment, base folder, input file or None) from a TOML path, a dict or an Experiment;
    ``sets``: scenario keys changed for every condition (:func:`endocrine.lab.experiment.with_overrides`)."""
    if sets:
        from endocrine.lab.experiment import ExperimentError, with_overrides
        exp, base, file = _experiment_of(spec)
        if not isinstance(sets, Mapping):
            raise EndocrineError(f"set must be a dict of scenario keys, got {type(sets).__name__}", usage=True)
        try:
            return with_overrides(exp, dict(sets), where), base, file
        except ExperimentError as e:
            raise EndocrineError(str(e)) from None
    from pydantic import ValidationError
    from endocrine.lab.experiment import Experiment, ExperimentError, load
    if isinstance(spec, Experiment):
        return spec, Path.cwd(), None
    if isinstance(spec, Mapping):
        try:
            return Experiment.model_validate(dict(spec)), Path.cwd(), None
        except ValidationError as e:
            from endocrine.lab.experiment import validation_message
            raise EndocrineError(validation_message(e, "experiment")) from None
    if not isinstance(spec, (str, Path)):
        raise EndocrineError(f"an experiment is a TOML file or a dict, got {type(spec).__name__}", usage=True)
    if not Path(spec).is_file():
        raise EndocrineError(f"no such experiment file: {spec}", usage=True)
    try:
        exp, base = load(spec)
    except ExperimentError as e:
        raise EndocrineError(str(e)) from None
    return exp, base, str(spec)


def experiment(spec, out=None, workers: int = 1, scheduler: str | None = None, progress=None,
               set: Mapping[str, object] | None = None) -> "ExperimentResult":
    """Run (or resume) an experiment: conditions, sweeps and grids x swarm sizes x replicates,
    stored in ``out/results.sqlite`` (default ``out/<name>``). ``spec``: a TOML file (models
    relative to it) or a dict of the same keys (models relative to the current folder). Only
    what is not stored yet runs. ``set``: scenario keys changed for every condition, sweep and
    grid (``endocrine experiment --set``; they win over the file's ``set`` tables, and a key a
    sweep or grid varies is refused). ``progress``: a callback ``(n, total)``, or True for
    progress lines on stderr. Returns an :class:`ExperimentResult`; its ``final`` and
    ``series`` load the database.
    """
    from endocrine.outputs import OutputError, check_output
    from endocrine.lab.experiment import ExperimentError, run_study
    _check_count("workers", workers)
    exp, base, file = _experiment_of(spec, set)
    out = Path(out) if out is not None else Path("out") / exp.name
    try:
        check_output(out, [file] if file else [], "out", folder=True)
    except OutputError as e:
        raise EndocrineError(str(e), usage=True) from None
    if progress is True:
        from endocrine.progress import LineProgress
        progress = LineProgress(exp.name)
    try:
        res = run_study(exp, base, out, workers, scheduler, progress or None)
    except ExperimentError as e:
        msg = str(e)
        if file and msg.startswith("the experiment cannot run"):     # (the problems name the condition)
            msg = f"{file}: {msg}"
        raise EndocrineError(msg) from None
    return ExperimentResult(exp.name, Path(res["database"]), res)


class Results:
    """A results database read into DataFrames (:func:`load_results`).

    - ``final``: one row per replicate: ``condition``, ``robots``, ``replicate``, ``seed``,
      ``param:<name>`` for each parameter (and scenario key, ``param:set.<key>``) set by a
      condition, sweep or grid (one column per grid axis), ``seconds``, then one column per metric;
    - ``series``: one row per stored sample: ``condition``, ``robots``, ``replicate``,
      ``tick``, ``time`` (s), then one column per metric;
    - ``meta``: the experiment and the versions that ran it.
    """

    def __init__(self, path: Path, final, series, meta: dict):
        self.path, self.final, self.series, self.meta = Path(path), final, series, meta

    @property
    def metric_names(self) -> list[str]:
        skip = ("condition", "robots", "replicate", "seed", "seconds")
        return [c for c in self.final.columns if c not in skip and not c.startswith("param:")]

    @property
    def conditions(self) -> list[str]:
        return list(dict.fromkeys(self.final["condition"]))

    def compare(self, metric: str = "energy_efficiency"):
        """Every pair of conditions at each swarm size compared on a final metric (medians,
        rank-sum p, Vargha-Delaney A, magnitude, which is better): ``endocrine stats DB``
        as a DataFrame."""
        from endocrine.lab.experiment import ExperimentError, summarise
        try:
            rows = summarise(self.path, metric)
        except ExperimentError as e:
            raise EndocrineError(str(e)) from None
        return _pd().DataFrame(rows)

    def __repr__(self) -> str:
        return (f"<Results {self.path.name}: {len(self.final)} replicates, conditions "
                f"{', '.join(self.conditions) or '-'}; {len(self.metric_names)} metrics; "
                f"{len(self.series)} samples>")

    def _repr_html_(self) -> str:
        return f"<p><b>Results</b> {html.escape(str(self.path))}</p>" + _html_table(self.final)


def load_results(db) -> Results:
    """Read a results database (``endocrine experiment`` or :func:`experiment`) into DataFrames,
    one column per metric; the database is opened read-only. See :class:`Results`."""
    pd = _pd()
    from endocrine.lab.experiment import ExperimentError, Store
    try:
        store = Store(Path(db), readonly=True)
    except ExperimentError as e:
        raise EndocrineError(str(e)) from None
    try:
        with store.reading():
            return _read_results(store, pd)
    except ExperimentError as e:
        raise EndocrineError(str(e)) from None
    finally:
        store.close()


def _read_results(store, pd) -> Results:
    from endocrine.lab.experiment import stored_json
    db = store.path
    con = store.db
    meta = dict(con.execute("SELECT key, value FROM meta").fetchall())
    rows = con.execute("SELECT job, condition, robots, params, replicate, seed, final, seconds FROM replicates "
                       "ORDER BY condition, robots, replicate").fetchall()
    finals, params = [], []
    for job, cond, n, ps, k, seed, fin, secs in rows:
        p = stored_json(ps, "params")
        params += [q for q in p if q not in params]
        finals.append(({"condition": cond, "robots": n, "replicate": k, "seed": seed, "seconds": secs},
                       {f"param:{q}": v for q, v in p.items()}, stored_json(fin, "final")))
    metrics = _metric_order(m for _, _, f in finals for m in f)
    head = ["condition", "robots", "replicate", "seed"] + [f"param:{q}" for q in params] + ["seconds"]
    final = pd.DataFrame([{**a, **b, **f} for a, b, f in finals], columns=head + metrics)
    srows = con.execute("SELECT r.condition, r.robots, r.replicate, s.tick, s.metrics FROM samples s JOIN "
                        "replicates r ON r.job = s.job ORDER BY r.condition, r.robots, r.replicate, s.sample").fetchall()
    recs = [{"condition": c, "robots": n, "replicate": k, "tick": t, "time": t * TICK_SECONDS, **stored_json(m, "metrics")}
            for c, n, k, t, m in srows]
    smetrics = _metric_order(m for r in recs for m in r if m not in ("condition", "robots", "replicate", "tick", "time"))
    series = pd.DataFrame(recs, columns=["condition", "robots", "replicate", "tick", "time"] + smetrics)
    return Results(Path(db), final, series, meta)


class ExperimentResult:
    """What :func:`experiment` returns: ``name``, ``database`` (the SQLite file), ``summary``
    (jobs, ran, skipped, seconds, robot_ticks), and the stored results as DataFrames:
    ``final``, ``series`` (see :class:`Results`) and ``compare(metric)``."""

    def __init__(self, name: str, database: Path, summary: dict):
        self.name, self.database, self.summary = name, Path(database), summary
        self._results = None

    @property
    def results(self) -> Results:
        if self._results is None:
            self._results = load_results(self.database)
        return self._results

    @property
    def final(self):
        return self.results.final

    @property
    def series(self):
        return self.results.series

    def compare(self, metric: str = "energy_efficiency"):
        """The conditions compared on a final metric (:meth:`Results.compare`)."""
        return self.results.compare(metric)

    def __repr__(self) -> str:
        s = self.summary
        return (f"<ExperimentResult {self.name}: {s['ran']} replicates run, {s['skipped']} already stored, "
                f"{s['jobs']} in all -> {self.database}>")

    def _repr_html_(self) -> str:
        return f"<p><b>ExperimentResult</b> {html.escape(repr(self)[18:-1])}</p>" + _html_table(self.final)


# ---- reproductions -----------------------------------------------------------------------------
CHAPTERS = ("ch3", "ch4", "ch5", "ch6")


class ReproduceResult:
    """What :func:`reproduce` returns: ``results`` ({chapter: the content of its
    results.json}), ``out`` (the folder), ``reports`` ({chapter: report.md}) and
    ``comparisons``, a DataFrame of every comparison (with a ``chapter`` column)."""

    def __init__(self, results: dict, out: Path):
        self.results, self.out = results, Path(out)

    @property
    def reports(self) -> dict:
        return {ch: self.out / ch / "report.md" for ch in self.results}

    @property
    def comparisons(self):
        pd = _pd()
        rows = [{"chapter": ch, **c} for ch, r in self.results.items() for c in r["comparisons"]]
        return pd.DataFrame(rows)

    @property
    def degenerate(self) -> int:
        return sum(r.get("degenerate", 0) for r in self.results.values())

    def __repr__(self) -> str:
        parts = [f"{ch}: {len(r['comparisons'])} comparisons" for ch, r in self.results.items()]
        return f"<ReproduceResult {'; '.join(parts)} -> {self.out}>"

    def _repr_html_(self) -> str:
        return f"<p><b>ReproduceResult</b> {html.escape(repr(self)[17:-1])}</p>" + _html_table(self.comparisons)


def reproduce(chapter: str = "all", out="out/reproduce", quick: bool = False, replicates: int | None = None,
              workers: int = 1, scheduler: str | None = None, progress=None, wear: str = "run",
              report_only: bool = False, readings: bool = False, readings_full_sweep: bool = False) -> ReproduceResult:
    """Run the thesis' protocols of a chapter (``"ch3"`` .. ``"ch6"``, or ``"all"``) and write
    ``report.md`` and ``results.json`` into ``out/<chapter>/`` (resumable). ``quick``: the
    small version for CI. ``progress``: a callback ``(n, total)`` (restarted for each study), or
    True for progress lines on stderr. ``wear``: ``"run"`` (Chapter 6's wear loss reached over the
    175 m a robot covers in a run) or ``"thesis"`` (over 1.75 km). ``report_only``: run nothing,
    report what ``out`` holds now (a partial or still-running reproduction). ``readings``: also
    run the key studies under every reading of ``models/<ch>/readings.toml`` (a Readings table), at
    the points its ``[run]`` table names; ``readings_full_sweep``: at every point of the protocol."""
    from endocrine.lab.experiment import ExperimentError, process_pool
    from endocrine.lab.readings import ReadingsError
    from endocrine.lab.reproduce import run_chapter
    if wear not in ("run", "thesis"):
        raise EndocrineError(f"wear must be 'run' or 'thesis', got {wear!r}", usage=True)
    chapters = list(CHAPTERS) if chapter == "all" else [chapter]
    if any(ch not in CHAPTERS for ch in chapters):
        raise EndocrineError(f"chapter must be one of {', '.join(CHAPTERS)} or all, got {chapter!r}", usage=True)
    if replicates is not None:
        _check_count("replicates", replicates)
    _check_count("workers", workers)
    results = {}
    # one process pool for every study (workers keep their compiled simulations)
    pool = process_pool(workers) if workers > 1 and not scheduler and not report_only else None
    try:
        for ch in chapters:
            cb = progress
            if progress is True:
                from endocrine.progress import LineProgress
                cb = LineProgress(ch)
            try:
                results[ch] = run_chapter(ch, Path(out), quick, replicates, workers, scheduler, cb or None,
                                          wear=wear, pool=pool, report_only=report_only, readings=readings,
                                          readings_full_sweep=readings_full_sweep)
            except ExperimentError as e:
                raise EndocrineError(str(e)) from None
            except ReadingsError as e:
                raise EndocrineError(str(e), usage=True) from None
    finally:
        if pool is not None:
            pool.shutdown()
    return ReproduceResult(results, Path(out))
