"""Experiments: conditions x swarm sizes x parameter values x replicates, run on a local process
pool or a Dask cluster, stored in SQLite, resumable.

An experiment file (TOML, validated; every model, scenario, parameter and metric checked
before anything runs)::

    name = "ch4_sleep_vs_timer"
    replicates = 25
    seed = 1

    [[conditions]]
    name = "hormone"
    model = "../models/ch4/sleep.endo"     # relative to this file
    scenario = "ch4/octagon"
    robots = [5, 10, 15, 20]

    [[conditions]]
    name = "timer"
    model = "../models/ch4/timer.endo"
    scenario = "ch4/octagon"
    params = { Th_A = 800, Th_S = 1200 }

    [[sweeps]]                               # one condition per value
    name = "th_b"
    model = "../models/ch3/system1.endo"
    scenario = "ch3/obstacles"
    param = "Th_b"
    values = { from = 0, to = 500, step = 10 }

    [[grids]]                                # the full product of its axes, one condition each
    name = "size_x_gamma"
    model = "../models/ch4/sleep.endo"
    scenario = "ch4/octagon"
    axes = { gamma_A = [0.1, 0.4], "robots.count" = [2, 4] }   # a parameter; a dotted scenario key

A ``set`` table (at the top, or in a condition, sweep or grid) changes scenario keys, each
checked by the scenario's schema; a condition's own ``set`` wins over the top one, and an axis
or a swept key over both.

A ``[reporters]`` table (``resting = "count(state == rest)"``) declares swarm-level values
recorded with the metrics of every condition (:mod:`endocrine.lab.reporters`); each is checked against
every condition's model and scenario.

Replicate k of a job uses the simulator's replicate k with the experiment's seed: the numbers
are those of ``endocrine run --seed S`` and do not depend on the executor or the number of
workers. Every replicate is written in one transaction (its row and its samples); a rerun of
the same command skips what is stored and never duplicates a row.
"""
from __future__ import annotations

import contextlib
import difflib
import json
import math
import os
import platform
import shutil
import sqlite3
import tempfile
import time
import tomllib
import urllib.parse
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Annotated, Optional, Union

import numpy as np
from pydantic import (BaseModel, ConfigDict, Discriminator, Field, PrivateAttr, Tag, ValidationError,
                      field_validator, model_validator)
from pydantic_core import InitErrorDetails, PydanticCustomError

from endocrine.sim import engine as E


# ---- limits (each named in the message that refuses a value) ------------------------------
MAX_SWEEP_POINTS = 10_000     # values of one sweep
MAX_JOBS = 1_000_000          # replicates of an experiment in all (conditions x sizes x values x replicates)
MAX_LIST = 1_000              # conditions, sweeps, swarm sizes of one condition, parameters, scenario keys
MAX_SEED = 2 ** 63 - 1        # what SQLite's INTEGER holds
MAX_GRID_POINTS = 10_000      # conditions of one grid (the product of its axes' lengths)
MAX_AXES = 32                 # axes of one grid


class _S(BaseModel):
    # every float finite: NaN and infinities are refused where they are read, with the key
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    @model_validator(mode="before")
    @classmethod
    def _no_coercion(cls, data):
        from endocrine.sim.scenario import no_coercion
        return no_coercion(cls, data)


class Range(_S):
    from_: float = Field(alias="from")
    to: float
    step: float = Field(gt=0)

    @model_validator(mode="after")
    def _points(self):
        if self.to < self.from_:
            raise ValueError(f"to ({self.to:g}) is below from ({self.from_:g}); a range goes up")
        n = self._steps()
        if not math.isfinite(n) or n + 1 > MAX_SWEEP_POINTS:
            raise ValueError(f"from {self.from_:g} to {self.to:g} by {self.step:g} is "
                             f"{'too many' if not math.isfinite(n) else f'{int(n) + 1:,}'} values; a sweep or a "
                             f"grid axis has at most {MAX_SWEEP_POINTS:,}")
        return self

    def _steps(self) -> float:
        # to / step - from / step: (to - from) could overflow to inf for values near 1e308
        return self.to / self.step - self.from_ / self.step

    def values(self) -> list[float]:
        n = int(round(self._steps()))
        out = []
        for k in range(n + 1):
            v = self.from_ + k * self.step
            if not math.isfinite(v):                 # k * step overflowed (values near 1e308)
                v = (self.from_ / self.step + k) * self.step
            out.append(round(v, 12))
        return out


def _kind(v) -> str:
    return {bool: "bool", int: "int", float: "float", str: "str"}.get(type(v), "str")


# a union whose branch is chosen by the value's type: an error names that branch only
SetValue = Annotated[Union[Annotated[float, Tag("float")], Annotated[int, Tag("int")],
                           Annotated[str, Field(max_length=1000), Tag("str")], Annotated[bool, Tag("bool")]],
                     Discriminator(_kind)]
UNION_TAGS = {"float", "int", "str", "bool", "list", "range"}


RobotCount = Annotated[int, Field(ge=1, le=100_000)]
Name = Annotated[str, Field(min_length=1, max_length=200)]


class Condition(_S):
    name: Name
    model: Name
    scenario: Name
    params: dict[str, float] = Field(default_factory=dict, max_length=MAX_LIST)
    robots: list[RobotCount] = Field(default_factory=list, max_length=MAX_LIST)
    ticks: Optional[int] = Field(None, ge=1, le=10_000_000)
    set: dict[str, SetValue] = Field(default_factory=dict, max_length=MAX_LIST,
                                     description="scenario keys to change, dotted: { 'demand.target_items' = 50 }")


class Sweep(_S):
    name: Name
    model: Name
    scenario: Name
    param: Name = Field(description="a model parameter, or a scenario key: 'set.KEY', or dotted ('robots.count')")
    values: Annotated[Union[Annotated[list[float], Field(min_length=1, max_length=MAX_SWEEP_POINTS), Tag("list")],
                            Annotated[Range, Tag("range")]],
                      Discriminator(lambda v: "range" if isinstance(v, (dict, Range)) else "list")] = Field(
        description="a list of values, or { from, to, step }")
    params: dict[str, float] = Field(default_factory=dict, max_length=MAX_LIST)
    robots: list[RobotCount] = Field(default_factory=list, max_length=MAX_LIST)
    ticks: Optional[int] = Field(None, ge=1, le=10_000_000)
    set: dict[str, SetValue] = Field(default_factory=dict, max_length=MAX_LIST)

    @model_validator(mode="before")
    @classmethod
    def _dotted_key(cls, data):
        # a dotted name is a scenario key, as on a grid's axis: robots.count means set.robots.count
        if isinstance(data, dict) and isinstance(data.get("param"), str) and "." in data["param"] and \
                not data["param"].startswith("set."):
            data = {**data, "param": "set." + data["param"]}
        return data

    def points(self) -> list[float]:
        return self.values.values() if isinstance(self.values, Range) else list(self.values)


def axis_key(name: str) -> tuple[str, str]:
    """("set", scenario key) or ("param", parameter name) for a grid axis: ``set.KEY`` or a
    dotted name (``robots.count``) is a scenario key, any other name a model parameter.

    >>> axis_key("gamma_A"), axis_key("robots.count"), axis_key("set.stop")
    (('param', 'gamma_A'), ('set', 'robots.count'), ('set', 'stop'))
    """
    if name.startswith("set."):
        return "set", name[4:]
    return ("set", name) if "." in name else ("param", name)


def stored_name(name: str) -> str:
    """The name an axis is stored under in the database (``param:<it>`` in exports): a
    parameter's name, ``set.KEY`` for a scenario key."""
    kind, key = axis_key(name)
    return key if kind == "param" else f"set.{key}"


def show_value(v) -> str:
    """A value in a condition's name: numbers with 6 significant digits, true/false, text."""
    if isinstance(v, bool):
        return "true" if v else "false"
    return f"{v:g}" if isinstance(v, (int, float)) else str(v)


AxisValues = Annotated[Union[Annotated[list[SetValue], Field(min_length=1, max_length=MAX_SWEEP_POINTS), Tag("list")],
                             Annotated[Range, Tag("range")]],
                       Discriminator(lambda v: "range" if isinstance(v, (dict, Range)) else "list")]


class Grid(_S):
    """A full-factorial grid: one condition per combination of its axes' values (the first
    axis varies slowest), each named ``NAME[axis=value,...]`` and stored with its value per
    axis. An axis is a model parameter, or a scenario key (dotted, or ``set.KEY``); its values
    a list or ``{ from, to, step }``."""
    name: Name
    model: Name
    scenario: Name
    axes: dict[Name, AxisValues] = Field(min_length=1, max_length=MAX_AXES,
                                         description="axis -> values: a list, or { from, to, step }")
    params: dict[str, float] = Field(default_factory=dict, max_length=MAX_LIST)
    robots: list[RobotCount] = Field(default_factory=list, max_length=MAX_LIST)
    ticks: Optional[int] = Field(None, ge=1, le=10_000_000)
    set: dict[str, SetValue] = Field(default_factory=dict, max_length=MAX_LIST)

    @model_validator(mode="after")
    def _axes(self):
        problems = []
        keys: dict[tuple, str] = {}
        size = 1
        for name, vals in self.axes.items():
            kind, key = axis_key(name)
            if (kind, key) in keys:
                problems.append((("axes", name), f"'{name}' and '{keys[(kind, key)]}' are the same scenario key"))
            keys.setdefault((kind, key), name)
            if kind == "set" and not key:
                problems.append((("axes", name), "'set.' names no scenario key (set.KEY, e.g. set.robots.count)"))
            if kind == "param" and key in self.params:
                problems.append((("axes", name), f"'{name}' is an axis and also a fixed value in params; give it "
                                 "one way"))
            if kind == "set" and key in self.set:
                problems.append((("axes", name), f"'{name}' is an axis and also a fixed value in set; give it one way"))
            if kind == "set" and key == "robots.count" and self.robots:
                problems.append((("axes", name), "the grid has swarm sizes (robots = [...]) and a robots.count axis; "
                                 "give the swarm sizes one way"))
            points = self.axis_values(name)
            if kind == "param":
                for i, v in enumerate(points):
                    if isinstance(v, (bool, str)):
                        hint = f"; for the scenario key write 'set.{name}'" if name in _scenario_tables() else ""
                        problems.append((("axes", name, i), f"a model parameter takes numbers (got {v!r}){hint}"))
                        break
            labels: dict[str, object] = {}
            for v in points:
                label = show_value(v)
                if label in labels:
                    problems.append((("axes", name), f"the values {labels[label]!r} and {v!r} both show as "
                                     f"'{label}' in a condition's name (6 significant digits); each value once"))
                    break
                labels[label] = v
            size *= len(points)
        if size > MAX_GRID_POINTS:
            lengths = " x ".join(str(len(self.axis_values(n))) for n in self.axes)
            problems.append((("axes",), f"the grid is {lengths} = {size:,} conditions; a grid has at most "
                             f"{MAX_GRID_POINTS:,} (split it, or use coarser steps)"))
        if problems:
            raise ValidationError.from_exception_data("Grid", [
                InitErrorDetails(type=PydanticCustomError("experiment", msg), loc=loc, input=None)
                for loc, msg in problems])
        return self

    def axis_values(self, name: str) -> list:
        v = self.axes[name]
        return v.values() if isinstance(v, Range) else list(v)

    def size(self) -> int:
        return math.prod(len(self.axis_values(n)) for n in self.axes)

    def points(self) -> list[tuple[str, dict, dict]]:
        """(condition name, parameters, scenario keys) for every combination, in order."""
        import itertools
        names = list(self.axes)
        out = []
        for combo in itertools.product(*(self.axis_values(n) for n in names)):
            params, sets = dict(self.params), dict(self.set)
            for n, v in zip(names, combo):
                kind, key = axis_key(n)
                if kind == "param":
                    params[key] = float(v)
                else:
                    sets[key] = v
            label = f"{self.name}[{','.join(f'{n}={show_value(v)}' for n, v in zip(names, combo))}]"
            out.append((label, params, sets))
        return out


class Stopping(_S):
    """Stop a condition's replicates early once its mean is known well enough: replicates run in
    blocks (``min_replicates``, then ``block`` more at a time, up to the experiment's
    ``replicates``), and a condition (at one swarm size) stops after a block when Robinson's
    cumulative-mean test on ``metric`` says its first n replicates are consistent: the 95%
    confidence interval's half-width is below ``threshold`` x |mean| (the thesis' consistency
    analysis, spec section 5). Which replicates run depends only on their results, never on the
    executor, so the numbers are the same for any number of workers."""
    metric: Name
    min_replicates: int = Field(20, ge=3, le=100_000)
    block: int = Field(10, ge=1, le=100_000)
    threshold: float = Field(0.05, gt=0, lt=1)


class Experiment(_S):
    name: str = Field(min_length=1, max_length=100, description="also the default results folder, out/<name>")
    replicates: int = Field(ge=1, le=100_000)
    seed: int = Field(0, ge=0, le=MAX_SEED)
    conditions: list[Condition] = Field(default_factory=list, max_length=MAX_LIST)
    sweeps: list[Sweep] = Field(default_factory=list, max_length=MAX_LIST)
    grids: list[Grid] = Field(default_factory=list, max_length=MAX_LIST)
    set: dict[str, SetValue] = Field(default_factory=dict, max_length=MAX_LIST,
                                     description="scenario keys changed for every condition, sweep and grid")
    record_samples: bool = True
    stop_when_consistent: Optional[Stopping] = None
    reporters: dict[str, Annotated[str, Field(min_length=1, max_length=500)]] = Field(
        default_factory=dict, max_length=MAX_LIST,
        description="swarm-level values recorded at every sample and at the end: { mean_sleep = 'mean(sleep)' }")
    _source: Optional[str] = PrivateAttr(None)        # the TOML file and its text, for messages
    _text: Optional[str] = PrivateAttr(None)

    @field_validator("name")
    @classmethod
    def _folder_name(cls, v):
        if v in (".", "..") or v.startswith(".") or any(c in v for c in "/\\") or not v.isprintable():
            raise ValueError("the name is also a folder name (out/<name>): no '/', '\\', leading '.' or control "
                             "characters")
        return v

    @model_validator(mode="after")
    def _names(self):
        problems = []
        names = [c.name for c in self.conditions] + [s.name for s in self.sweeps] + [g.name for g in self.grids]
        if not names:
            raise ValueError("an experiment needs at least one condition, sweep or grid")
        seen: dict[str, tuple] = {}
        for k, c in enumerate(self.conditions):
            if c.name in seen:
                problems.append((("conditions", k, "name"), f"two conditions or sweeps share the name '{c.name}'"))
            seen.setdefault(c.name, ("conditions", k, "name"))
        jobs = sum(len(c.robots) or 1 for c in self.conditions) * self.replicates
        for k, sw in enumerate(self.sweeps):
            if sw.name in seen:
                problems.append((("sweeps", k, "name"), f"two conditions or sweeps share the name '{sw.name}'"))
            seen.setdefault(sw.name, ("sweeps", k, "name"))
            points = sw.points()
            jobs += len(points) * (len(sw.robots) or 1) * self.replicates
            for v in points:          # each value is a condition named NAME=VALUE (6 digits)
                label = f"{sw.name}={v:g}"
                if label in seen:
                    problems.append((("sweeps", k, "values"), f"the value {v!r} makes the condition '{label}', "
                                     "which another value or condition already is (values are named with 6 "
                                     "significant digits)"))
                    break
                seen[label] = ("sweeps", k, "values")
        for k, g in enumerate(self.grids):
            if g.name in seen:
                problems.append((("grids", k, "name"), f"two conditions, sweeps or grids share the name '{g.name}'"))
            seen.setdefault(g.name, ("grids", k, "name"))
            jobs += g.size() * (len(g.robots) or 1) * self.replicates
            if jobs > MAX_JOBS:
                continue
            for label, _, _ in g.points():
                if label in seen:
                    problems.append((("grids", k, "name"), f"the grid makes the condition '{label}', which another "
                                     "condition already is"))
                    break
                seen[label] = ("grids", k, "axes")
        if jobs > MAX_JOBS:
            problems.append((("replicates",), f"{jobs:,} replicates in all (conditions x swarm sizes x sweep values "
                             f"x grid points x replicates); an experiment runs at most {MAX_JOBS:,}"))
        if problems:
            raise ValidationError.from_exception_data("Experiment", [
                InitErrorDetails(type=PydanticCustomError("experiment", msg), loc=loc, input=None)
                for loc, msg in problems])
        return self


@dataclass(frozen=True)
class Job:
    key: str
    condition: str
    model: str
    scenario: str
    robots: Optional[int]
    ticks: Optional[int]
    params: tuple                # sorted (name, value) pairs
    replicate: int
    seed: int
    set: tuple = ()              # sorted (scenario key, value) pairs
    reporters: tuple = ()        # (name, expression) pairs, in the experiment's order


class ExperimentError(Exception):
    pass


def stored_json(text, what: str = "value") -> dict:
    """A JSON object stored in a results database column (a replicate's ``final`` metrics, its
    ``params``, a sample's ``metrics``): names to values. Anything else - text that is not JSON,
    a list or a number, JSON nested deeper than Python's reader recurses - is a ValueError
    (so :meth:`Store.reading` refuses the database in one line)."""
    try:
        data = json.loads(text)
    except RecursionError:
        raise ValueError(f"its {what} column holds JSON nested too deeply to read") from None
    except (TypeError, ValueError):
        raise ValueError(f"its {what} column holds text that is not JSON") from None
    if not isinstance(data, dict) or not all(isinstance(k, str) for k in data):
        raise ValueError(f"its {what} column holds {type(data).__name__}, not an object of named values")
    numbers = what in ("final", "metrics")          # metrics are numbers (or null); params may be text
    for k, v in data.items():
        if isinstance(v, (dict, list)) or numbers and (isinstance(v, (bool, str))):
            raise ValueError(f"its {what} column holds {type(v).__name__} under '{k[:40]}', not "
                             f"{'a number' if numbers else 'a value'}")
    return data


def load(path: str | Path) -> tuple[Experiment, Path]:
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
        data = tomllib.loads(text)
    except UnicodeDecodeError as e:
        raise ExperimentError(f"{path}: not UTF-8 text (byte {e.start})") from None
    except OSError as e:
        raise ExperimentError(f"{path}: {e.strerror or e}") from None
    except tomllib.TOMLDecodeError as e:
        raise ExperimentError(f"{path}: {e}") from None
    except RecursionError:           # [[[[ ... ]]]] thousands deep: the TOML reader recurses
        raise ExperimentError(f"{path}: arrays or tables nested too deeply to read") from None
    try:
        exp = Experiment.model_validate(data)
    except ValidationError as e:
        raise ExperimentError(validation_message(e, path, text)) from None
    exp._source, exp._text = str(path), text
    return exp, path.resolve().parent


def validation_message(e: ValidationError, path, text: str | None = None) -> str:
    """One line per problem: file, line (when found), the dotted key, what is wrong and the value."""
    from endocrine.sim.scenario import _line_of, printable
    msgs = []
    for err in e.errors():
        loc = tuple(k for k in err["loc"] if k not in UNION_TAGS)
        line = _line_of(text, loc) if text else None
        got = err.get("input")
        shown = f" (got {repr(got)[:80]})" if err["type"] not in ("missing", "extra_forbidden", "experiment") and \
            not isinstance(got, (dict, list)) else ""
        detail = "unknown key" if err["type"] == "extra_forbidden" else err["msg"].removeprefix("Value error, ")
        msgs.append(f"{path}{':' + str(line) if line else ''}: {printable('.'.join(map(str, loc))) or '(top level)'}: "
                    f"{detail}{shown}")
    return "\n".join(msgs)


def jobs_of(exp: Experiment, base: Path) -> list[Job]:
    out = []
    units = []
    top = dict(exp.set)
    for c in exp.conditions:
        units.append((c.name, c.model, c.scenario, dict(c.params), {**top, **c.set}, c.robots or [None], c.ticks))
    for s in exp.sweeps:
        for v in s.points():
            if s.param.startswith("set."):
                units.append((f"{s.name}={v:g}", s.model, s.scenario, dict(s.params),
                              {**top, **s.set, s.param[4:]: v}, s.robots or [None], s.ticks))
            else:
                units.append((f"{s.name}={v:g}", s.model, s.scenario, {**s.params, s.param: v}, {**top, **s.set},
                              s.robots or [None], s.ticks))
    for g in exp.grids:
        for label, params, sets in g.points():
            units.append((label, g.model, g.scenario, params, {**top, **sets}, g.robots or [None], g.ticks))
    for name, model, scenario, params, sets, robots, ticks in units:
        model_path = str((base / model).resolve()) if not Path(model).is_absolute() else model
        for n in robots:
            for k in range(exp.replicates):
                key = json.dumps([name, n, k], separators=(",", ":"))
                out.append(Job(key, name, model_path, scenario, n, ticks, tuple(sorted(params.items())), k, exp.seed,
                               tuple(sorted(sets.items())), tuple(exp.reporters.items())))
    return out


def _flat_keys(data: dict, prefix: str = "") -> list[str]:
    out = []
    for k, v in data.items():
        out.append(prefix + str(k))
        if isinstance(v, dict):
            out += _flat_keys(v, f"{prefix}{k}.")
    return out


def scenario_with(name: str, sets: dict, base=None):
    """A scenario with dotted keys changed (``demand.target_items``, ``robots.wear_zeta``);
    ``base``: the scenario ``name`` already loaded. The changed scenario is validated whole by
    the scenario's schema (:class:`sim.scenario.Scenario`), as a scenario file is: an unknown
    key, a table given a value, or a value the schema refuses is a ScenarioError naming the key.

    >>> scenario_with("ch4/octagon", {"sensors.contact_range": 0.2}).sensors.contact_range
    0.2
    >>> try:
    ...     scenario_with("ch4/octagon", {"sensors.contact_range": -1})
    ... except Exception as e:
    ...     print(e)
    scenario 'octagon': sensors.contact_range = -1: Input should be greater than 0
    >>> try:
    ...     scenario_with("ch4/octagon", {"sensors.contact_rang": 1})
    ... except Exception as e:
    ...     print(e)
    scenario 'octagon' has no key 'sensors.contact_rang'; did you mean 'sensors.contact_range'?
    """
    from endocrine.sim.scenario import Scenario, ScenarioError, load as load_scenario, printable
    sc = base if base is not None else load_scenario(name)
    if not sets:
        return sc
    data = sc.model_dump()

    def unknown(key):
        close = difflib.get_close_matches(key, _flat_keys(data), n=1)
        return ScenarioError(f"scenario '{sc.name}' has no key '{printable(key)}'"
                             + (f"; did you mean '{close[0]}'?" if close else ""))
    for key, value in sets.items():
        node = data
        parts = key.split(".")
        for part in parts[:-1]:
            if not isinstance(node, dict) or part not in node:
                raise unknown(key)
            node = node[part]
        if not isinstance(node, dict) or parts[-1] not in node:
            raise unknown(key)
        if isinstance(node[parts[-1]], dict) and not isinstance(value, dict):
            inner = ", ".join(f"{key}.{k}" for k in list(node[parts[-1]])[:6])
            raise ScenarioError(f"scenario '{sc.name}': '{printable(key)}' is a table, not a value; set one of "
                                f"its keys" + (f" ({inner}{', ...' if len(node[parts[-1]]) > 6 else ''})"
                                               if inner else ""))
        node[parts[-1]] = value
    try:
        return Scenario.model_validate(data)
    except ValidationError as e:
        msgs = []
        for err in e.errors():
            key = ".".join(map(str, err["loc"])) or "(top level)"
            detail = err["msg"].removeprefix("Value error, ")
            if key in sets:
                msgs.append(f"{printable(key)} = {sets[key]!r}: {detail}")
            else:
                given = ", ".join(f"{k} = {v!r}" for k, v in sets.items())
                msgs.append(f"{printable(key)}: {detail} (with {printable(given)[:200]})")
        raise ScenarioError(f"scenario '{sc.name}': " + "; ".join(msgs[:5])) from None


def validate(exp: Experiment, base: Path) -> list[str]:
    """Every model checks, every scenario loads and can serve its model, every parameter
    exists (with a suggestion for typos). Returns the problems, nothing if all is well."""
    import endocrine
    from endocrine.sim.runner import ScenarioMismatch, Simulation
    from endocrine.sim.scenario import ScenarioError
    problems = []
    seen = {}
    known_metrics = list(E.METRICS[1:]) + list(exp.reporters)
    if exp.stop_when_consistent and exp.stop_when_consistent.metric not in known_metrics:
        m = exp.stop_when_consistent.metric
        close = difflib.get_close_matches(m, known_metrics, n=1)
        problems.append(f"stop_when_consistent: no metric '{m}'" + (f"; did you mean '{close[0]}'?" if close else
                        f"; metrics: {', '.join(known_metrics)}"))
    top = dict(exp.set)
    entries = [(c.name, c.model, c.scenario, c.params, None, {**top, **c.set}, None) for c in exp.conditions] + \
              [(s.name, s.model, s.scenario, s.params, s.param if not s.param.startswith("set.") else None,
                {**top, **s.set, **({s.param[4:]: s.points()[0]}
                                    if s.param.startswith("set.") else {})}, s) for s in exp.sweeps] + \
              [(g.name, g.model, g.scenario, g.points()[0][1], None, {**top, **g.points()[0][2]}, g) for g in exp.grids]
    for name, model, scenario, params, swept, sets, sweep in entries:
        path = (base / model) if not Path(model).is_absolute() else Path(model)
        if not path.is_file():
            problems.append(f"{name}: no model file {path}")
            continue
        res = endocrine.check_file(path)
        if not res.ok:
            problems.append(f"{name}: {path} has errors (run endocrine check)")
            continue
        names = [p.name for p in res.model.params]
        for k in list(params) + ([swept] if swept else []):
            if k not in names:
                close = difflib.get_close_matches(k, names, n=1)
                hint = f"; did you mean '{close[0]}'?" if close else ""
                if not close and isinstance(sweep, Grid) and k in _scenario_tables():
                    hint = f"; a scenario key is dotted ({k}.KEY, e.g. robots.count) or set.KEY"
                problems.append(f"{name}: model '{res.model.name}' has no parameter '{k}'" + hint)
        try:
            sc = scenario_with(scenario, sets)
            ctl = endocrine.compile_model(res.model) if (model, scenario) not in seen else seen[(model, scenario)]
            seen[(model, scenario)] = ctl
            probe = Simulation(ctl, sc, ticks=1)
            problems += _reporter_problems(exp, name, probe)
            known = all(k in names for k in list(params) + ([swept] if swept else []))
            if known:
                ctl.param_vector_for(dict(params))
        except (ScenarioError, ScenarioMismatch, ValueError) as e:
            problems.append(f"{name}: {e}")
            continue
        if isinstance(sweep, Grid):
            if known:
                problems += _grid_problems(sweep, scenario, ctl, top)
        elif sweep is not None and known:          # every value of a sweep, not only its first
            problems += _sweep_problems(sweep, scenario, ctl, params)
    return problems


def reporter_where(exp: Experiment) -> dict:
    """{reporter name: where it is declared}: ``FILE:LINE: reporters.NAME`` for an experiment read
    from a file, else ``experiment: reporters.NAME``."""
    from endocrine.sim.scenario import _line_of
    src, text = getattr(exp, "_source", None), getattr(exp, "_text", None)
    out = {}
    for name in exp.reporters:
        line = _line_of(text, ("reporters", name)) if text else None
        out[name] = f"{src or 'experiment'}{':' + str(line) if src and line else ''}: reporters.{name}"
    return out


def _reporter_problems(exp: Experiment, condition: str, sim) -> list[str]:
    """The experiment's reporters that this condition's model and scenario cannot serve."""
    from endocrine.lab.reporters import ReporterError, parse_reporter
    out = []
    where = reporter_where(exp)
    for name, text in exp.reporters.items():
        try:
            parse_reporter(sim, name, text, f"{where[name]} (condition {condition})")
        except ReporterError as e:
            out.append(str(e))
    return out


def _scenario_tables() -> set:
    from endocrine.sim.scenario import Scenario
    return set(Scenario.model_fields)


#: combinations of a grid's scenario-key values also built as a simulation before the run
#: (whether the scenario can serve the model; ~30 ms each); every combination is validated by
#: the schema (~4 ms each), and one beyond these that cannot serve the model stops the run
#: when it is reached, keeping what is stored
SIMULATION_CHECKS = 100


def _grid_problems(grid, scenario: str, ctl, top: dict) -> list[str]:
    """The values of a grid the model or the scenario refuses: each parameter value as the
    model's parameter, each combination of scenario-key values as the scenario it makes (the
    schema, then, for the first SIMULATION_CHECKS, whether it can serve the model)."""
    import itertools
    from endocrine.sim.runner import ScenarioMismatch, Simulation
    from endocrine.sim.scenario import ScenarioError, load as load_scenario
    out = []
    names = list(grid.axes)
    first = grid.points()[0][1]
    for n in names:
        kind, key = axis_key(n)
        if kind != "param":
            continue
        for v in grid.axis_values(n)[1:]:
            try:
                ctl.param_vector_for({**first, key: float(v)})
            except ValueError as e:
                out.append(f"{grid.name}: {n} = {show_value(v)}: {e}")
                break
    set_axes = [n for n in names if axis_key(n)[0] == "set"]
    if not set_axes:
        return out
    base = load_scenario(scenario)
    for k, combo in enumerate(itertools.product(*(grid.axis_values(n) for n in set_axes))):
        if k == 0:
            continue                    # the first combination was checked with the grid
        sets = {**top, **grid.set, **{axis_key(n)[1]: v for n, v in zip(set_axes, combo)}}
        try:
            sc = scenario_with(scenario, sets, base)
            if k < SIMULATION_CHECKS:
                Simulation(ctl, sc, ticks=1)
        except (ScenarioError, ScenarioMismatch, ValueError) as e:
            shown = ",".join(f"{n}={show_value(v)}" for n, v in zip(set_axes, combo))
            out.append(f"{grid.name}[{shown}]: {e}")
        if len(out) >= 5:
            out.append(f"{grid.name}: (further values not listed)")
            break
    return out


def with_overrides(exp: Experiment, sets: dict, where: str = "--set") -> Experiment:
    """The experiment with scenario keys changed for every condition, sweep and grid (what
    ``endocrine experiment --set KEY=VALUE`` does): these win over the file's ``set`` tables; a
    key that a sweep or a grid varies is refused. The result is validated as a whole again (and
    stored with the results, so a resume with other values is refused as another experiment)."""
    if not sets:
        return exp
    for s in exp.sweeps:
        if s.param.startswith("set.") and s.param[4:] in sets:
            raise ExperimentError(f"{where} {s.param[4:]}: the sweep '{s.name}' varies this key; leave it out or "
                                  "change the sweep")
    for g in exp.grids:
        for n in g.axes:
            kind, key = axis_key(n)
            if kind == "set" and key in sets:
                raise ExperimentError(f"{where} {key}: the grid '{g.name}' varies this key (axis '{n}'); leave it "
                                      "out or change the grid")
    data = exp.model_dump(by_alias=True)
    data["set"] = {**data.get("set", {}), **sets}
    for kind in ("conditions", "sweeps", "grids"):
        for unit in data[kind]:
            unit["set"] = {**unit.get("set", {}), **sets}
    try:
        new = Experiment.model_validate(data)
    except ValidationError as e:
        raise ExperimentError(validation_message(e, where)) from None
    new._source, new._text = exp._source, exp._text        # for the reporters' messages
    return new


def _sweep_problems(sweep, scenario: str, ctl, params) -> list[str]:
    """The values of a sweep the scenario or the model refuses (each scenario key value is
    validated as the scenario it makes; each parameter value as the model's parameter)."""
    from endocrine.sim.scenario import ScenarioError, load as load_scenario
    out = []
    base = load_scenario(scenario) if sweep.param.startswith("set.") else None
    for v in sweep.points()[1:]:
        try:
            if sweep.param.startswith("set."):
                scenario_with(scenario, {**sweep.set, sweep.param[4:]: v}, base)
            else:
                ctl.param_vector_for({**params, sweep.param: v})
        except (ScenarioError, ValueError) as e:
            out.append(f"{sweep.name}={v:g}: {e}")
            if len(out) >= 5:
                out.append(f"{sweep.name}: (further values not listed)")
                break
    return out


# ---- running one job (in a worker process, a thread or on a Dask worker) ----------------
@lru_cache(maxsize=64)
def _simulation(model: str, scenario: str, robots, ticks, sets: tuple = (), reporters: tuple = ()):
    import endocrine
    from endocrine.lab.reporters import reporter_set
    from endocrine.sim.runner import Simulation
    ctl = endocrine.compile_model(model, checked=True)     # a NaN is an error with its .endo line
    sim = Simulation(ctl, short_run(scenario_with(scenario, dict(sets)), ticks), robots=robots, ticks=ticks)
    sim.reporters = reporter_set(sim, dict(reporters))
    return sim


def short_run(sc, ticks):
    """A scenario whose sample interval is no longer than the run, so that a run shorter than
    one interval still records its final values."""
    if ticks is not None and ticks < sc.sample_every:
        return sc.model_copy(update={"sample_every": int(ticks)})
    return sc


def run_jobs(jobs: list[Job]) -> list[dict]:
    """Several jobs (replicates of one condition) in one call: one task for an executor."""
    return [run_job(j) for j in jobs]


def run_job(job: Job) -> dict:
    sim = _simulation(job.model, job.scenario, job.robots, job.ticks, job.set, job.reporters)
    P = sim.ctl.param_vector_for(dict(job.params))
    t0 = time.perf_counter()
    r = sim.run_replicate(job.replicate, job.seed, P=P)
    from endocrine.sim.runner import final_metrics, metric_columns, sample_rows
    cols = metric_columns(sim)           # the metrics that apply, then the reporters
    final = final_metrics(sim, r)
    return {"key": job.key, "final": final, "samples": sample_rows(sim, r).tolist(), "columns": cols,
            "robots": sim.n_robots, "ticks": sim.n_ticks, "seconds": time.perf_counter() - t0,
            "robot_ticks": r.stop_tick * sim.n_robots}


# ---- the results database ---------------------------------------------------------------
SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS replicates (
    job TEXT PRIMARY KEY, condition TEXT NOT NULL, robots INTEGER, params TEXT NOT NULL,
    replicate INTEGER NOT NULL, seed INTEGER NOT NULL, final TEXT NOT NULL, seconds REAL,
    robot_ticks INTEGER, finished REAL NOT NULL);
CREATE TABLE IF NOT EXISTS samples (
    job TEXT NOT NULL REFERENCES replicates(job), sample INTEGER NOT NULL, tick INTEGER NOT NULL,
    metrics TEXT NOT NULL, PRIMARY KEY (job, sample));
"""


#: the marker of a results database written by endocrine: SQLite's application_id ("ENDO")
#: and user_version (the schema's version). Any other SQLite file is refused, never written.
APPLICATION_ID = 0x454E444F
SCHEMA_VERSION = 1
COLUMNS = {"meta": ["key", "value"],
           "replicates": ["job", "condition", "robots", "params", "replicate", "seed", "final", "seconds",
                          "robot_ticks", "finished"],
           "samples": ["job", "sample", "tick", "metrics"]}
SQLITE_MAGIC = b"SQLite format 3\x00"


def db_error(path, e: BaseException, doing: str = "read") -> str:
    """One line for an SQLite error on a results database: a full disk, a damaged file, another."""
    text = " ".join(str(e).split())
    low = text.lower()
    if "full" in low or getattr(e, "errno", None) == 28 or "no space" in low:
        return (f"{path}: the disk is full ({text}); the replicates stored so far are intact: free some space and "
                "run the same command again to resume")
    if "malformed" in low or "not a database" in low or "corrupt" in low:
        return (f"{path} is damaged ({text}) and cannot be {doing}; it was not changed (sqlite3 '{path}' .recover "
                "may save its rows)")
    if "disk i/o" in low:
        why = "the disk failed"
        with contextlib.suppress(OSError):
            if shutil.disk_usage(Path(path).parent).free < 1 << 20:
                why = "the disk is full"
        with contextlib.suppress(ImportError, OSError, ValueError):
            import resource
            soft = resource.getrlimit(resource.RLIMIT_FSIZE)[0]
            if soft != resource.RLIM_INFINITY and why != "the disk is full":
                why = f"a file reached this process's file-size limit (ulimit -f: {soft:,} bytes)"
        return (f"{path}: {why} ({text}); the replicates stored so far are intact: make room and run the same "
                "command again to resume")
    return f"{path}: {text}"


def _describe_tables(found: dict, tables: set) -> str:
    """What differs from endocrine's tables, briefly."""
    if not tables:
        return "no tables"
    parts = []
    missing = [t for t in COLUMNS if t not in found]
    if missing:
        parts.append(f"tables {', '.join(sorted(tables))[:120]}")
    for t, cols in found.items():
        if cols != COLUMNS[t]:
            parts.append(f"table {t} has columns {', '.join(cols)[:120]}")
    return "; ".join(parts) or f"tables {', '.join(sorted(tables))[:120]}"


class Store:
    def __init__(self, path: str | Path, readonly: bool = False):
        """The results database at ``path``; ``readonly`` (stats, plot, export) opens an existing one
        without changing it. Only a database endocrine wrote is opened (its application_id and
        schema version, and the exact tables and columns); any other file is refused with a
        one-line ExperimentError, and never written to."""
        self.path = Path(path)
        self.db = None
        try:
            if readonly:
                if not self.path.is_file():
                    raise ExperimentError(f"{path}: no such results database")
                self._check_header()
                uri = "file:" + urllib.parse.quote(str(self.path.resolve())) + "?mode=ro"
                self.db = sqlite3.connect(uri, uri=True, isolation_level=None)
                self._check_schema()
                return
            if not self.path.exists() and not self.path.is_symlink():
                self._create()
            elif not self.path.is_file():
                raise ExperimentError(f"{path} is not a file; endocrine writes its results database there")
            else:
                self._check_header()
            self.db = sqlite3.connect(self.path, isolation_level=None)
            legacy = self._check_schema()
            self.db.execute("PRAGMA journal_mode=WAL")
            self.db.execute("PRAGMA synchronous=FULL")
            if legacy:             # a results database of an endocrine before the marker: marked now
                self.db.execute(f"PRAGMA application_id = {APPLICATION_ID}")
                self.db.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")
        except ExperimentError:
            self.close()
            raise
        except sqlite3.Error as e:
            self.close()
            raise ExperimentError(db_error(path, e, "read" if readonly else "opened")) from None
        except OSError as e:
            self.close()
            raise ExperimentError(f"{path}: {e.strerror or e}") from None

    def close(self):
        if self.db is not None:
            try:
                self.db.close()
            except sqlite3.Error:
                pass
            self.db = None

    def _check_header(self):
        with open(self.path, "rb") as fh:
            head = fh.read(100)
        if not head:
            raise ExperimentError(f"{self.path} is an empty file, not a results database written by endocrine; "
                                  "refusing to use it (remove it, or give another --out)")
        if not head.startswith(SQLITE_MAGIC):
            raise ExperimentError(f"{self.path} is not an SQLite database, so not a results database written by "
                                  "endocrine; refusing to use it")

    def _check_schema(self) -> bool:
        """Is this endocrine's database (True: one written before the marker existed)? Else an
        ExperimentError saying what it is."""
        db = self.db
        app = db.execute("PRAGMA application_id").fetchone()[0]
        version = db.execute("PRAGMA user_version").fetchone()[0]
        tables = {r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type='table'")}
        found = {t: [r[1] for r in db.execute(f"PRAGMA table_info({t})")] for t in COLUMNS if t in tables}
        same = found == COLUMNS
        legacy = False
        if app == APPLICATION_ID:
            if version > SCHEMA_VERSION:
                raise ExperimentError(f"{self.path} was written by a newer endocrine (results schema {version}; this "
                                      f"one reads {SCHEMA_VERSION}); use that version, or another --out")
            if not same:
                raise ExperimentError(f"{self.path} carries endocrine's marker but not its tables and columns "
                                      f"({_describe_tables(found, tables)}); refusing to use it")
        else:
            # before the marker: exactly the three tables and their columns, and the versions
            # endocrine records in meta
            legacy = app == 0 and same and tables <= set(COLUMNS) | {"sqlite_sequence"} and \
                db.execute("SELECT count(*) FROM meta WHERE key = 'endocrine'").fetchone()[0] == 1
            if not legacy:
                what = "another program's SQLite database" if not same else "an SQLite database endocrine did not mark"
                raise ExperimentError(f"{self.path} is {what} ({_describe_tables(found, tables)}"
                                      f"{f', application_id {app:#x}' if app else ''}), not a results database "
                                      "written by endocrine; refusing to use it")
        ok = db.execute("PRAGMA quick_check(1)").fetchone()[0]
        if ok != "ok":
            ok = " ".join(str(ok).split())
            raise ExperimentError(f"{self.path} is damaged ({ok[:200]}) and cannot be used; it was not changed "
                                  f"(sqlite3 '{self.path}' .recover may save its rows)")
        return legacy

    def _create(self):
        """A new database, written whole under a temporary name and then linked into place: the
        file at ``path`` is never one endocrine did not create, and never half made."""
        fd, tmp = tempfile.mkstemp(prefix=f".{self.path.name}.", suffix=".new", dir=self.path.parent)
        os.close(fd)
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(tmp, 0o666 & ~mask)          # what sqlite3.connect would have created
        try:
            con = sqlite3.connect(tmp, isolation_level=None)
            try:
                con.execute(f"PRAGMA application_id = {APPLICATION_ID}")
                con.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")
                con.executescript(SCHEMA)
            finally:
                con.close()
            try:
                os.link(tmp, self.path)          # fails if a file appeared there meanwhile
            except FileExistsError:
                raise ExperimentError(f"{self.path} appeared while endocrine was creating it; run again") from None
            except OSError:
                if self.path.exists():
                    raise
                os.replace(tmp, self.path)       # a file system without hard links
        except sqlite3.Error as e:
            raise ExperimentError(db_error(self.path, e, "created")) from None
        except OSError as e:
            raise ExperimentError(f"cannot create {self.path}: {e.strerror or e}") from None
        finally:
            with contextlib.suppress(OSError):
                os.unlink(tmp)

    def set_meta(self, exp: Experiment, base: Path):
        import numba

        from endocrine._version import __version__
        # grids, a top-level set and reporters are left out when empty: a database written before
        # they existed holds the same experiment (so older results resume)
        empty = {k for k in ("grids", "set", "reporters") if not getattr(exp, k)}
        meta = {"experiment": exp.model_dump_json(by_alias=True, exclude=empty), "base": str(base), "endocrine": __version__,
                "numba": numba.__version__, "numpy": np.__version__, "python": platform.python_version()}
        old = dict(self.db.execute("SELECT key, value FROM meta").fetchall())
        if old.get("experiment") and old["experiment"] != meta["experiment"]:
            raise ExperimentError(f"{self.path} holds results of a different experiment (the file, or its --set "
                                  "values, changed since); use another --out, or the same file and --set to resume")
        with self.db:
            self.db.execute("BEGIN")
            for k, v in meta.items():
                self.db.execute("INSERT OR REPLACE INTO meta VALUES (?, ?)", (k, v))

    @contextlib.contextmanager
    def reading(self):
        """Reading rows: a damaged page or a row endocrine did not write is an ExperimentError."""
        try:
            yield
        except sqlite3.Error as e:
            raise ExperimentError(db_error(self.path, e)) from None
        except (ValueError, TypeError) as e:       # a stored value that is not endocrine's JSON
            raise ExperimentError(f"{self.path} holds a row endocrine did not write ({e}); refusing to "
                                  "use it") from None

    def done(self) -> set[str]:
        with self.reading():
            return {r[0] for r in self.db.execute("SELECT job FROM replicates")}

    def write(self, job: Job, res: dict, samples: bool = True):
        """One replicate and its samples, in one transaction."""
        self.db.execute("BEGIN IMMEDIATE")
        try:
            self.db.execute("INSERT INTO replicates VALUES (?,?,?,?,?,?,?,?,?,?)",
                            (job.key, job.condition, res["robots"],
                             json.dumps({**dict(job.params), **{f"set.{k}": v for k, v in job.set}}, sort_keys=True),
                             job.replicate, job.seed, json.dumps(res["final"], sort_keys=True), res["seconds"],
                             res["robot_ticks"], time.time()))
            if samples:
                cols = res["columns"]
                self.db.executemany("INSERT INTO samples VALUES (?,?,?,?)", [
                    (job.key, i, int(row[0]), json.dumps(dict(zip(cols[1:], row[1:])), sort_keys=True))
                    for i, row in enumerate(res["samples"])])
            self.db.execute("COMMIT")
        except BaseException:
            # SQLite may have rolled back itself (a full disk): only an open transaction is undone
            with contextlib.suppress(sqlite3.Error):
                if self.db.in_transaction:
                    self.db.execute("ROLLBACK")
            raise

    def series(self) -> dict:
        """{(condition, robots): [[{tick, metric: value, ...} per sample] per replicate]}"""
        out: dict = {}
        with self.reading():
            rows = self.db.execute("SELECT r.condition, r.robots, r.replicate, s.sample, s.tick, s.metrics FROM samples "
                                   "s JOIN replicates r ON r.job = s.job ORDER BY r.condition, r.robots, r.replicate, "
                                   "s.sample")
            for c, n, k, i, t, m in rows:
                reps = out.setdefault((c, n), {})
                reps.setdefault(k, []).append({"tick": t, **stored_json(m, "metrics")})
        return {key: [reps[k] for k in sorted(reps)] for key, reps in out.items()}

    def finals(self) -> list[dict]:
        with self.reading():
            rows = self.db.execute("SELECT condition, robots, replicate, final FROM replicates "
                                   "ORDER BY condition, robots, replicate").fetchall()
            return [{"condition": c, "robots": n, "replicate": k, **stored_json(f, "final")} for c, n, k, f in rows]


def batches(todo: list[Job], workers: int, most: int = 16) -> list[list[Job]]:
    """Consecutive jobs of one condition and swarm size, grouped into tasks of at most ``most``
    replicates (and small enough that every worker gets several tasks)."""
    size = max(1, min(most, len(todo) // max(1, 4 * workers)))
    out: list[list[Job]] = []
    for j in todo:
        if out and len(out[-1]) < size and (out[-1][0].condition, out[-1][0].robots) == (j.condition, j.robots):
            out[-1].append(j)
        else:
            out.append([j])
    return out


def process_pool(workers: int):
    """A process pool for :func:`run_study`'s ``pool`` (spawned workers keep their compiled
    simulations between studies)."""
    import multiprocessing as mp
    import os
    from concurrent.futures import ProcessPoolExecutor
    # one BLAS thread per worker: the workers already fill the cores, and idle OpenBLAS threads
    # spin (seen in perf on this 2-core machine); a value the user set is kept
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    return ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"))


def _results(todo: list[Job], workers: int, scheduler: str | None, pool=None):
    """Run jobs and yield their results as they finish: on a Dask cluster, in a local process
    pool (``pool``, or one made for this call), or in this process. Which one never changes the
    numbers. Jobs travel in batches of replicates of one condition (:func:`batches`)."""
    if scheduler:
        from distributed import Client, as_completed
        with Client(scheduler) as client:
            for fut in as_completed(client.map(run_jobs, batches(todo, 8), pure=False)):
                yield from fut.result()
    elif workers <= 1 and pool is None:
        for j in todo:
            yield run_job(j)
    else:
        from concurrent.futures import as_completed as done_in_order
        own = pool is None
        pool = process_pool(workers) if own else pool
        try:
            for fut in done_in_order([pool.submit(run_jobs, b) for b in batches(todo, workers)]):
                yield from fut.result()
        finally:
            if own:       # stopping early (an error): the queued batches are cancelled, not run
                pool.shutdown(cancel_futures=True)


def run_experiment(path, out: Path, workers: int = 1, scheduler: str | None = None, progress=None) -> dict:
    exp, base = load(path)
    return run_study(exp, base, out, workers, scheduler, progress)


def run_study(exp: Experiment, base: Path, out: Path, workers: int = 1, scheduler: str | None = None,
              progress=None, db_name: str = "results.sqlite", pool=None) -> dict:
    """Run (or resume) an experiment given as an object; results in ``out/db_name``."""
    from endocrine.sim.scenario import ScenarioError
    problems = validate(exp, base)
    if problems:
        raise ExperimentError("the experiment cannot run:\n  " + "\n  ".join(problems))
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise ExperimentError(f"cannot create the results folder '{out}': {e.strerror or e}") from None
    lock_path = out / (db_name + ".lock")
    had_lock = lock_path.exists()
    lock = _claim(lock_path)
    refused = False
    try:
        return _run_locked(exp, base, out, workers, scheduler, progress, db_name, pool)
    except StoreRefused:
        refused = True
        raise
    except ScenarioError as e:          # a scenario a job made that validation did not foresee
        raise ExperimentError(f"{e} (the replicates stored so far are kept)") from None
    except sqlite3.Error as e:
        raise ExperimentError(db_error(out / db_name, e, "written")) from None
    except OSError as e:
        if e.errno == 28:
            raise ExperimentError(f"{e.filename or out}: the disk is full; the replicates stored so far are intact: "
                                  "free some space and run the same command again to resume") from None
        raise
    finally:
        lock.close()
        if refused and not had_lock:       # leave nothing behind in a folder that is not ours
            with contextlib.suppress(OSError):
                lock_path.unlink()


def _claim(path: Path):
    """An exclusive lock on the results folder for this process (released when it ends, even
    by kill -9): a second run on the same --out refuses instead of writing the same replicates."""
    try:
        fh = open(path, "a+")
    except OSError as e:
        raise ExperimentError(f"cannot write in '{path.parent}': {e.strerror or e}") from None
    try:
        import fcntl
    except ImportError:      # not on POSIX: no lock; the database's primary key still refuses duplicates
        return fh
    try:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        fh.seek(0)
        who = fh.read().strip() or "another process"
        fh.close()
        raise ExperimentError(f"another experiment run ({who}) is writing to {path.parent}; wait for it to "
                              "finish (then run again to resume), or use another --out") from None
    fh.seek(0)
    fh.truncate()
    fh.write(f"process {os.getpid()}")
    fh.flush()
    return fh


class StoreRefused(ExperimentError):
    """The results file is not a database endocrine wrote (or is damaged)."""


def _run_locked(exp, base, out, workers, scheduler, progress, db_name, pool=None) -> dict:
    try:
        store = Store(out / db_name)
    except ExperimentError as e:
        raise StoreRefused(str(e)) from None
    try:
        return _run_stored(store, exp, base, out, workers, scheduler, progress, db_name, pool)
    finally:
        store.close()          # also when a write failed: the file is not held open by a traceback


def _run_stored(store, exp, base, out, workers, scheduler, progress, db_name, pool=None) -> dict:
    store.set_meta(exp, base)
    jobs = jobs_of(exp, base)
    done = store.done()
    t0 = time.perf_counter()
    robot_ticks, ran = 0, 0
    rule = exp.stop_when_consistent
    units: dict = {}
    for j in jobs:
        units.setdefault((j.condition, j.robots), []).append(j)
    # rounds: everything at once, or (stopping early) the first min_replicates of every unit,
    # then a block more of the units whose mean is not yet consistent
    counts = [exp.replicates] if rule is None else \
        sorted({min(exp.replicates, rule.min_replicates + k * rule.block)
                for k in range(max(1, -(-(exp.replicates - rule.min_replicates) // rule.block) + 1))})
    active = set(units)
    planned = {u: 0 for u in units}
    by_key = {j.key: j for j in jobs}
    for count in counts:
        todo = [j for u in units if u in active for j in units[u][:count] if j.key not in done]
        for u in active:
            planned[u] = min(count, len(units[u]))
        if progress:           # (completed, total): the total grows as rounds are added
            progress(sum(planned.values()) - len(todo), sum(planned.values()))
        for res in _results(todo, workers, scheduler, pool):
            j = by_key[res["key"]]
            if j.key in done:          # a task that ran twice (a lost worker's, rerun elsewhere): stored once
                continue
            store.write(j, res, exp.record_samples)
            done.add(j.key)
            robot_ticks += res["robot_ticks"]
            ran += 1
            if progress:
                progress(1, None)
        if rule is None:
            break
        # by the job's own unit: a condition without explicit swarm sizes is stored with the
        # scenario's robot count, but its unit key says None
        finals: dict = {}
        with store.reading():
            for key, final in store.db.execute("SELECT job, final FROM replicates").fetchall():
                j = by_key.get(key)
                if j is not None:
                    finals.setdefault((j.condition, j.robots), {})[j.replicate] = \
                        stored_json(final, "final").get(rule.metric)
        for u in sorted(active, key=str):
            vals = [finals.get(u, {}).get(k) for k in range(planned[u])]
            if planned[u] >= len(units[u]) or consistent([v for v in vals if v is not None], rule.threshold):
                active.discard(u)
        if not active:
            break
    wall = time.perf_counter() - t0
    result = {"jobs": sum(planned.values()), "planned": len(jobs), "ran": ran, "skipped": sum(planned.values()) - ran,
              "seconds": wall, "robot_ticks": robot_ticks, "database": str(out / db_name)}
    if rule is not None:
        result["replicates"] = {f"{c}@{n}": planned[(c, n)] for (c, n) in units}
    return result


def consistent(values, threshold: float = 0.05) -> bool:
    """Robinson's test at the last replicate: the 95% confidence interval of the mean is
    narrower than ``threshold`` x |mean| (a mean of 0 with no spread counts as consistent).

    >>> consistent([10.0, 10.1, 9.9, 10.0])
    True
    >>> consistent([1.0, 9.0, 3.0, 20.0])
    False
    """
    from endocrine.lab.stats import cumulative_mean_consistency
    if len(values) < 3:
        return False
    rows, _ = cumulative_mean_consistency(values, threshold=threshold)
    return rows[-1][4] < threshold


def check_metric(rows: list[dict], metric: str, db) -> None:
    """ExperimentError naming a metric the results do not have, with a suggestion or the list."""
    if not rows or metric in rows[0]:
        return
    names = [k for k in rows[0] if k not in ("condition", "robots", "replicate")]
    close = difflib.get_close_matches(metric, names, n=1)
    raise ExperimentError(f"no metric '{metric}' in {db}" + (f"; did you mean '{close[0]}'?" if close else
                          f"; metrics: {', '.join(names)}"))


def summarise(db: Path, metric: str = "energy_efficiency") -> list[dict]:
    """Per condition and swarm size: the median of a metric; every pair of conditions at one
    swarm size compared by rank-sum and A-test."""
    from endocrine.lab.stats import compare
    store = Store(db, readonly=True)
    rows = store.finals()
    if not rows:
        return []
    check_metric(rows, metric, db)
    groups: dict[tuple, list[float]] = {}
    for r in rows:
        groups.setdefault((r["robots"], r["condition"]), []).append(r[metric])
    out = []
    sizes = sorted({k[0] for k in groups}, key=lambda x: (x is None, x))
    for n in sizes:
        conds = [c for (m, c) in groups if m == n]
        for i, a in enumerate(conds):
            for b in conds[i + 1:]:
                c = compare(groups[(n, a)], groups[(n, b)], a, b, metric)
                out.append({"robots": n, **c.to_json()})
    return out


def consistency(db: Path, metric: str = "energy_efficiency") -> list[dict]:
    """Per condition and swarm size: Robinson's cumulative-mean test (the replicates from which
    the relative deviation of the mean stays below 0.05) and the A-test consistency analysis
    (subsamples of 5, 50, 75 and 100 replicates)."""
    from endocrine.lab.stats import a_test_consistency, cumulative_mean_consistency
    rows = Store(db, readonly=True).finals()
    check_metric(rows, metric, db)
    groups: dict = {}
    for r in rows:
        groups.setdefault((r["condition"], r["robots"]), []).append(r[metric])
    out = []
    for (c, n), vals in groups.items():
        _, enough = cumulative_mean_consistency(vals) if len(vals) > 2 else (None, None)
        at = a_test_consistency(vals, sizes=(5, 50, 75, 100)) if len(vals) > 1 else []
        out.append({"condition": c, "robots": n, "replicates": len(vals), "enough_by_cumulative_mean": enough,
                    "a_test_consistency": at})
    return out
