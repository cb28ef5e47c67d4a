"""Readings of the thesis' text: where ``../shared/thesis/methods.md`` leaves a point open (what
counts as a stimulus, a hormone's initial value, how a count is taken), each way of reading it
is a set of model parameters and scenario keys, declared in ``models/<chapter>/readings.toml``::

    [[reading]]
    name = "default"          # exactly one reading is the default: the values the models ship with
    default = true
    about = "E_stim"          # the open point
    text = "…the sentence of the thesis it reads…"
    why = "why the text supports it (the default) / what it changes (the others)"
    params = {}               # model parameters, applied to every model that declares them
    set = {}                  # scenario keys, dotted ({"demand.target_items" = 100})
    scenarios = []            # the scenarios it applies to ("ch6/square"); [] for all

    [run]                     # optional: where the readings run (the default: every point)
    points = { "set.demand.target_items" = [50, 100, 150] }   # swept parameter -> its values
    why = "…which comparisons of the text these points are…"

``endocrine reproduce CH --readings`` runs the chapter's key studies (``Study.readings``) once
more under every reading that is not the default, and the report gets a **Readings** table:
each comparison's outcome per reading, side by side (docs/fidelity.md). A reading is applied
only where it means something: a parameter to the models that declare it, a scenario key to
the scenarios that have it; a reading that changes nothing in a study is not run there.
Where the file has a ``[run]`` table, a key study's sweep over a parameter named in its
``points`` runs the readings only at those of its points (the protocol's values that are also
listed; the default reading's own run keeps every point); ``--readings-full-sweep`` runs them at
every point.
"""
from __future__ import annotations

import math
import tomllib
from functools import lru_cache
from pathlib import Path
from typing import Union

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from endocrine._resources import models_dir

Value = Union[bool, int, float, str]


class ReadingsError(ValueError):
    """A readings file that cannot be used (its path and the key are in the message)."""


class Reading(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    name: str = Field(pattern=r"^[A-Za-z][A-Za-z0-9_]{0,47}$")
    default: bool = False
    about: str = Field(min_length=1, max_length=200)
    text: str = Field(min_length=1, max_length=4000)
    why: str = Field(min_length=1, max_length=4000)
    params: dict[str, float] = {}
    set: dict[str, Value] = {}
    #: the scenarios (by name, "ch6/square") the reading applies to; empty: every scenario
    scenarios: list[str] = Field(default_factory=list, max_length=64)

    @field_validator("params", "set")
    @classmethod
    def _finite(cls, v: dict) -> dict:
        for k, x in v.items():
            if isinstance(x, float) and not math.isfinite(x):
                raise ValueError(f"'{k}' must be a finite number, not {x}")
        return v


class RunAt(BaseModel):
    """Where a chapter's readings run: for each swept parameter (a sweep's ``param``, e.g.
    ``set.demand.target_items``) the points the readings run at."""
    model_config = ConfigDict(extra="forbid", frozen=True)
    points: dict[str, list[Value]] = Field(min_length=1, max_length=16)
    why: str = Field(min_length=1, max_length=4000)

    @field_validator("points")
    @classmethod
    def _some(cls, v: dict) -> dict:
        for k, xs in v.items():
            if not xs:
                raise ValueError(f"'{k}' lists no point (leave the key out to run every point)")
        return v


class Readings(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    reading: list[Reading] = Field(min_length=1, max_length=64)
    run: RunAt | None = None

    @field_validator("reading")
    @classmethod
    def _one_default(cls, v: list[Reading]) -> list[Reading]:
        defaults = [r.name for r in v if r.default]
        if len(defaults) != 1:
            raise ValueError(f"exactly one reading must have default = true (found {len(defaults)})")
        names = [r.name for r in v]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"two readings share the name {dup[0]!r}")
        d = next(r for r in v if r.default)
        if d.params or d.set:
            raise ValueError(f"the default reading {d.name!r} must change nothing (params = {{}}, set = {{}}): "
                             "it is what the models and scenarios ship with")
        return v


def readings_path(chapter: str) -> Path:
    return models_dir() / chapter / "readings.toml"


def _validated(path: Path) -> Readings:
    try:
        data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as e:
        raise ReadingsError(f"{path}: cannot read it ({e.strerror})") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise ReadingsError(f"{path}: not valid TOML: {e}") from None
    try:
        return Readings.model_validate(data)
    except ValidationError as e:
        err = e.errors()[0]
        loc = ".".join(str(p) for p in err["loc"])
        raise ReadingsError(f"{path}: {loc}: {err['msg']} (see the format in docs/fidelity.md)") from None


def load(path: Path) -> list[Reading]:
    """The readings of one file, checked (a message naming the file and the key otherwise).

    >>> rs = load(readings_path("ch3"))
    >>> sum(r.default for r in rs)
    1
    """
    return list(_validated(path).reading)


def of_chapter(chapter: str) -> list[Reading]:
    """The chapter's readings, [] where it has no readings file."""
    p = readings_path(chapter)
    return load(p) if p.is_file() else []


def run_at(chapter: str) -> RunAt | None:
    """The chapter's ``[run]`` table (where its readings run), None where it has none.

    >>> run_at("ch6").points["set.demand.target_items"]
    [50, 100, 150]
    """
    p = readings_path(chapter)
    return _validated(p).run if p.is_file() else None


def at_points(exp, run: RunAt | None, where: str = "readings"):
    """``exp`` with each sweep over a parameter named in ``run.points`` cut to the protocol's
    values that are also listed there (in the protocol's order); ``exp`` itself where ``run``
    is None or names none of its sweeps. A sweep left with no point is an error naming ``where``
    and the key: the readings would run none of it."""
    if run is None:
        return exp
    sweeps, changed = [], False
    for sw in exp.sweeps:
        want = run.points.get(sw.param)
        if want is None:
            sweeps.append(sw)
            continue
        keep = [v for v in sw.points() if any(_same(v, w) for w in want)]
        if not keep:
            raise ReadingsError(f"{where}: run.points.{sw.param} = {want} names none of the points of sweep "
                                f"'{sw.name}' ({', '.join(f'{v:g}' for v in sw.points())}); list some of them, or "
                                "run the readings at every point (--readings-full-sweep)")
        changed |= len(keep) != len(sw.points())
        sweeps.append(sw.model_copy(update={"values": keep}))
    return exp.model_copy(update={"sweeps": sweeps}) if changed else exp


def _same(a, b) -> bool:
    try:
        return float(a) == float(b)
    except (TypeError, ValueError):
        return a == b


@lru_cache(maxsize=256)
def _model_params(model: str) -> frozenset[str]:
    import endocrine
    res = endocrine.check_file(model)
    return frozenset(p.name for p in res.model.params) if res.ok else frozenset()


@lru_cache(maxsize=256)
def _scenario_data(scenario: str) -> dict:
    from endocrine.sim.scenario import load as load_scenario
    return load_scenario(scenario).model_dump()


def _has_key(data: dict, key: str) -> bool:
    node = data
    for part in key.split("."):
        if not isinstance(node, dict) or part not in node:
            return False
        node = node[part]
    return True


def applied(exp, reading: Reading):
    """``exp`` (an Experiment) under ``reading``: each condition and sweep gets the reading's
    parameters its model declares and the scenario keys its scenario has; None where the
    reading changes nothing in it.

    A condition's own parameters win over the reading's (they are the protocol's: a swept
    parameter, a tuned value)."""
    from endocrine.lab.experiment import Experiment
    changed = False
    conds, sweeps = [], []
    for c in list(exp.conditions) + list(exp.sweeps):
        if reading.scenarios and c.scenario not in reading.scenarios:
            (sweeps if hasattr(c, "param") else conds).append(c)
            continue
        names = _model_params(str(c.model))
        params = {k: v for k, v in reading.params.items() if k in names and k not in c.params
                  and getattr(c, "param", None) != k}
        sets = {k: v for k, v in reading.set.items() if _has_key(_scenario_data(c.scenario), k) and k not in c.set
                and getattr(c, "param", None) != f"set.{k}"}
        changed |= bool(params or sets)
        new = c.model_copy(update={"params": {**c.params, **params}, "set": {**c.set, **sets}})
        (sweeps if hasattr(c, "param") else conds).append(new)
    if not changed:
        return None
    return Experiment.model_validate({**exp.model_dump(), "name": f"{exp.name}@{reading.name}",
                                      "conditions": [c.model_dump() for c in conds],
                                      "sweeps": [s.model_dump() for s in sweeps]})


def table(default_cmp: list[dict], by_reading: dict[str, list[dict]], readings: list[Reading]) -> str:
    """The Readings table: one row per (study, comparison, swarm size) and reading, the default's
    first. ``default_cmp``: the chapter's comparisons; ``by_reading``: each reading's."""
    default = next(r.name for r in readings if r.default)
    keys = []
    for cmps in by_reading.values():
        for c in cmps:
            k = (c["study"], c["a"], c["b"], c["metric"], c.get("robots"))
            if k not in keys:
                keys.append(k)
    index = {(c["study"], c["a"], c["b"], c["metric"], c.get("robots")): c for c in default_cmp}
    rows = ["| study | a vs b | metric | robots | reading | median a | median b | p | A | better |",
            "|---|---|---|---:|---|---:|---:|---:|---:|---|"]

    def fmt(x, spec):
        return "-" if x is None else format(x, spec)
    for k in keys:
        study, a, b, metric, n = k
        entries = [(f"**{default}**", index.get(k))] + [
            (name, next((c for c in cmps if (c["study"], c["a"], c["b"], c["metric"], c.get("robots")) == k), None))
            for name, cmps in by_reading.items()]
        for name, c in entries:
            if c is None:
                rows.append(f"| {study} | {a} vs {b} | {metric} | {n} | {name} | - | - | - | - | not run |")
                continue
            rows.append(f"| {study} | {a} vs {b} | {metric} | {n} | {name} | {fmt(c['median_a'], '.4g')} | "
                        f"{fmt(c['median_b'], '.4g')} | {fmt(c['p'], '.3g')} | {c['A']:.3f} | {c['better']} |")
    return "\n".join(rows)
