"""Differential testing: drive a target and the reference interpreter with the same random
admissible input traces and compare every hormone, memory, output, emitted field and state.

Inputs respect their declared ranges (bool 0/1, numbers uniform in the model's or the host's
range, family members uniform); each robot receives messages from a random set of up to 6
others, with distances in the host's range and bearings in (-pi, pi]. Families the host sizes
get 3 members. The difference of two values is ``|a - b| / max(1, |a|, |b|)``: relative above
1, absolute below; any differing state, or a difference above ``tol`` (1e-12), fails.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from endocrine.lang import ir
from endocrine.lang.profiles import ProfileError, load_profile
from endocrine.backend.runtime import Controller, Messages
from endocrine.backend.targets import make_controller

TOL = 1e-12
DEFAULT_FAMILY_SIZE = 3


@dataclass
class VerifyReport:
    target: str
    robots: int
    ticks: int
    seed: int
    diffs: dict[str, float] = field(default_factory=dict)     # value -> largest difference
    state_mismatches: int = 0
    first_mismatch: str | None = None
    tol: float = TOL
    states_visited: list[str] = field(default_factory=list)
    not_finite: str | None = None     # the first NaN or infinite value, in the reference

    @property
    def ok(self) -> bool:
        return self.state_mismatches == 0 and all(d <= self.tol for d in self.diffs.values()) and \
            self.not_finite is None

    def table(self) -> str:
        w = max([len(k) for k in self.diffs] + [5])
        lines = [f"verify {self.target} against reference: {self.robots} robots, {self.ticks} ticks, seed {self.seed}",
                 f"{'value'.ljust(w)}  largest difference"]
        for k, d in self.diffs.items():
            flag = "" if d <= self.tol else "   <-- exceeds %g" % self.tol
            lines.append(f"{k.ljust(w)}  {d:.3e}{flag}")
        lines.append(f"{'state'.ljust(w)}  {self.state_mismatches} mismatching robot-ticks")
        if self.states_visited:
            lines.append(f"states visited: {', '.join(self.states_visited)}")
        if self.first_mismatch:
            lines.append(f"first mismatch: {self.first_mismatch}")
        if self.not_finite:
            lines.append(f"not a number: {self.not_finite} (NaN positions are compared: equal on both sides "
                         "counts as no difference, but the model is broken)")
        lines.append("OK" if self.ok else "FAILED")
        return "\n".join(lines)


def _diff(a: np.ndarray, b: np.ndarray) -> float:
    if a.size == 0:
        return 0.0
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    both_nan = np.isnan(a) & np.isnan(b)
    same_inf = np.isinf(a) & np.isinf(b) & (np.sign(a) == np.sign(b))
    d = np.abs(a - b) / np.maximum(1.0, np.maximum(np.abs(a), np.abs(b)))
    d = np.where(both_nan | same_inf, 0.0, d)
    d = np.where(np.isnan(d), np.inf, d)
    return float(d.max())


def _first_not_finite(rep: "VerifyReport", key: str, values, tick: int) -> None:
    if rep.not_finite is None:
        arr = np.asarray(values, float)
        bad = np.argwhere(~np.isfinite(arr))
        if bad.size:
            where = tuple(bad[0])
            rep.not_finite = f"{key} is {float(arr[where])} at tick {tick}, robot {int(where[0])}"


class TraceGenerator:
    """Random admissible inputs and messages for a model."""

    def __init__(self, ctl: Controller, n: int, seed: int, families: dict[str, int]):
        self.ctl, self.n, self.families = ctl, n, families
        self.rng = np.random.default_rng(seed)
        try:
            self.profile = load_profile(ctl.model.host) if ctl.model.host else None
        except ProfileError:
            self.profile = None
        self.ranges = {}
        for s in ctl.layout.X:
            lo, hi = s.lo, s.hi
            spec = self.profile.inputs.get(s.name) if self.profile else None
            if (lo is None or hi is None) and spec is not None and spec.range:
                lo = spec.range[0] if lo is None else lo
                hi = spec.range[1] if hi is None else hi
            self.ranges[s.name] = (lo if lo is not None else -10.0, hi if hi is not None else 10.0)
        msgs = self.profile.messages if self.profile else None
        self.dist = tuple(msgs.distance) if msgs else (0.0, 500.0)
        self.uses_messages = bool(ctl.layout.E) or any(
            isinstance(x, ir.Reduce) and x.source == "received"
            for _, _, e in ir.model_exprs(ctl.model) for x in ir.walk(e))

    def inputs(self) -> dict[str, np.ndarray]:
        out = {}
        for s in self.ctl.layout.X:
            if s.dtype == "bool":
                out[s.name] = self.rng.random(self.n) < 0.3
            elif s.dtype.startswith("index:"):
                out[s.name] = self.rng.integers(0, self.families[s.dtype[6:]], self.n)
            elif s.whole:
                lo, hi = self.ranges[s.name]
                a, b = int(np.ceil(lo)), int(np.floor(hi))
                out[s.name] = self.rng.integers(a, max(a, b) + 1, self.n).astype(float)
            else:
                lo, hi = self.ranges[s.name]
                v = self.rng.uniform(lo, hi, self.n)
                if self.rng.random() < 0.2:
                    v = np.round(v)
                    v = np.clip(v, lo, hi)
                out[s.name] = v
        return out

    def messages(self) -> Messages:
        if not self.uses_messages or self.n < 2:
            return Messages.none(self.n)
        per = []
        for r in range(self.n):
            k = int(self.rng.integers(0, min(6, self.n - 1) + 1))
            others = self.rng.choice(np.delete(np.arange(self.n), r), size=k, replace=False)
            per.append([(int(s), float(self.rng.uniform(*self.dist)), float(self.rng.uniform(-np.pi, np.pi)))
                        for s in others])
        return Messages.from_lists(per)


def verify(model: ir.Model, target: str = "numba", robots: int = 16, ticks: int = 300, seed: int = 0,
           tol: float = TOL, families: dict[str, int] | None = None,
           controller: Controller | None = None) -> VerifyReport:
    """Compare ``target`` (or a given ``controller``) with the reference interpreter."""
    ref = make_controller(model, "reference")
    sizes = {f.name: (len(f.members) if f.members is not None else (families or {}).get(f.name, DEFAULT_FAMILY_SIZE))
             for f in model.families}
    tgt = controller or make_controller(model, target, families=sizes)
    host_sizes = {k: v for k, v in sizes.items()
                  if next(f for f in model.families if f.name == k).members is None}
    s_ref = ref.init(robots, seed=seed, families=host_sizes)
    s_tgt = tgt.init(robots, seed=seed, families=host_sizes)
    gen = TraceGenerator(ref, robots, seed, sizes)
    rep = VerifyReport(target, robots, ticks, seed, tol=tol)
    L = ref.layout
    names = [f"hormone {s.name}" for s in L.F if s.kind == "hormone"] + \
            [f"memory {s.name}" for s in L.F + L.I if s.kind == "memory"] + \
            [f"output {s.name}" for s in L.O] + [f"emit {s.name}" for s in L.E]
    rep.diffs = {k: 0.0 for k in names}
    visited: set[int] = set()
    for t in range(ticks):
        inputs = gen.inputs()
        msgs = gen.messages()
        o_ref = ref.step(s_ref, inputs, msgs)
        o_tgt = tgt.step(s_tgt, inputs, msgs)
        for s in L.F + L.I:
            if s.kind not in ("hormone", "memory"):
                continue
            a = s_ref.hormone(s.name) if s.kind == "hormone" else s_ref.memory(s.name)
            b = s_tgt.hormone(s.name) if s.kind == "hormone" else s_tgt.memory(s.name)
            key = f"{s.kind} {s.name}"
            rep.diffs[key] = max(rep.diffs[key], _diff(a, b))
            _first_not_finite(rep, key, a, t)
        for s in L.O:
            key = f"output {s.name}"
            rep.diffs[key] = max(rep.diffs[key], _diff(o_ref[s.name], o_tgt[s.name]))
            _first_not_finite(rep, key, o_ref[s.name], t)
        for s in L.E:
            key = f"emit {s.name}"
            start = int(s_ref.off[s.index])
            rows = slice(start, start + (s_ref.families[s.family] if s.family else 1))
            rep.diffs[key] = max(rep.diffs[key], _diff(s_ref.EP[rows], s_tgt.EP[rows]))
        visited.update(int(x) for x in o_ref["state"])
        bad = np.nonzero(o_ref["state"] != o_tgt["state"])[0]
        if len(bad):
            rep.state_mismatches += len(bad)
            if rep.first_mismatch is None:
                r = int(bad[0])
                rep.first_mismatch = (f"tick {t}, robot {r}: reference in '{L.states[o_ref['state'][r]]}', "
                                      f"{target} in '{L.states[o_tgt['state'][r]]}'")
            # carry on from the reference's state so later differences are still measured
            s_tgt.F[:] = s_ref.F
            s_tgt.I[:] = s_ref.I
            s_tgt.EP[:] = s_ref.EP
    rep.states_visited = [L.states[k] for k in sorted(visited)] if L.states else []
    return rep
