"""Where every value of a compiled model lives: the slots of the batch arrays (F, I, X, O, E),
their rows for given family sizes, and the parameter-only constants appended to P.

The layout is decided at compile time from the IR, and is shared by every target's code
generation (:mod:`endocrine.backend.lowering`, :mod:`endocrine.backend.reference`, the C
target) and by the run-time :class:`~endocrine.backend.runtime.Controller`, which allocates the
arrays it describes.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np

from endocrine.lang import ir
from endocrine.lang.analysis import const_value, param_values
from endocrine.lang.builtins import PURE

PARAM_ONLY_FUNCS = PURE

#: the model kernel's error record (``err``, int64 (4,)), which every target writes the same way:
#: its fields, and the kinds of error (``err[KE["kind"]]``; 0: none). The NaN and infinity checks
#: are the kernels' (``endocrine check``'s finite-value guards); the last three only the C target's.
#: The simulator's slot constants ``KE_*`` and ``KERR_*`` are made from these.
KERNEL_ERROR_FIELDS = (("robot", "the robot"), ("tick", "the tick"),
                       ("value", "the value's id (the model's spans), the C division's site + 1, or the family size"),
                       ("kind", "a KERR_ kind"))
KERNEL_ERRORS = (("none", "no error"), ("nan", "a value became NaN"), ("inf", "a value became infinite"),
                 ("division", "the C target: division by zero"),
                 ("families", "the C target: compiled for other family sizes"),
                 ("memory", "the C target: its message buffer could not be allocated"))
#: field name -> index in ``err``; kind name -> the number in ``err[KE["kind"]]``
KE = {name: k for k, (name, _) in enumerate(KERNEL_ERROR_FIELDS)}
KERR = {name: k for k, (name, _) in enumerate(KERNEL_ERRORS)}


# ---- what is where -----------------------------------------------------------------------
@dataclass(frozen=True)
class Slot:
    """One named value in the state arrays."""
    name: str
    kind: str                 # hormone memory prevlet state seed input output emit
    array: str                # F I X O E
    index: int                # entry in `off` (F, I, E) or the row itself (X, O)
    family: str | None
    dtype: str                # bool float index:<family> state
    lo: float | None = None
    hi: float | None = None
    doc: str | None = None
    whole: bool = False       # an `int` input: whole numbers only


@dataclass
class Layout:
    """Names, arrays, rows and types of everything a model keeps, reads and writes."""
    model: str
    families: list[str]
    F: list[Slot]
    I: list[Slot]
    X: list[Slot]
    O: list[Slot]
    E: list[Slot]
    params: list[str]
    consts: list[ir.Node]     # parameter-only subexpressions, appended to P in this order
    states: list[str]
    behaviours: list[str]
    initial: int

    @property
    def inputs(self) -> list[Slot]:
        return self.X

    @property
    def outputs(self) -> list[Slot]:
        return self.O

    @property
    def hormones(self) -> list[Slot]:
        return [s for s in self.F if s.kind == "hormone"]

    @property
    def memories(self) -> list[Slot]:
        return [s for s in self.F + self.I if s.kind == "memory"]

    def slot_order(self) -> list[Slot]:
        """The slots of `off`, in order: F slots, then I slots, then E slots."""
        return self.F + self.I + self.E

    def rows(self, fam_sizes: Mapping[str, int]) -> tuple[np.ndarray, int, int, int]:
        """(off, rows of F, rows of I, rows of E) for the given family sizes."""
        off = []
        counts = {"F": 0, "I": 0, "E": 0}
        for s in self.slot_order():
            off.append(counts[s.array])
            counts[s.array] += fam_sizes[s.family] if s.family else 1
        return np.asarray(off, dtype=np.int64), counts["F"], counts["I"], counts["E"]

    def describe(self) -> str:
        lines = [f"layout of {self.model}:"]
        for title, group in (("inputs", self.X), ("outputs", self.O), ("hormones", self.hormones),
                             ("memories", self.memories)):
            lines.append(f"  {title}:")
            for s in group:
                shape = f"(n_robots, {s.family})" if s.family else "(n_robots,)"
                rng = f" in {s.lo:g}..{s.hi:g}" if s.lo is not None and s.hi is not None else ""
                lines.append(f"    {s.name}: {s.dtype}{rng} {shape}")
        lines.append(f"  states: {', '.join(f'{n} ({b})' for n, b in zip(self.states, self.behaviours))}")
        return "\n".join(lines)

    def __repr__(self) -> str:
        return self.describe()


def is_param_only(e) -> bool:
    """An expression of literals, parameters and pure functions of them."""
    if isinstance(e, (ir.Num, ir.BoolConst)):
        return True
    if isinstance(e, ir.Ref):
        return e.target in ("param", "member") and e.index is None
    if isinstance(e, ir.Unary):
        return is_param_only(e.operand)
    if isinstance(e, ir.Binary):
        return is_param_only(e.left) and is_param_only(e.right)
    if isinstance(e, ir.IfElse):
        return is_param_only(e.cond) and is_param_only(e.then) and is_param_only(e.other)
    if isinstance(e, ir.Call):
        return e.func in PARAM_ONLY_FUNCS and all(is_param_only(a) for a in e.args)
    return False


def hoisted_constants(m: ir.Model) -> list[ir.Node]:
    """Maximal parameter-only subexpressions that are not a bare literal or parameter:
    evaluated once per step in Python, identically for every target."""
    out, seen = [], set()

    def visit(e):
        if e is None:
            return
        if is_param_only(e):
            if not isinstance(e, (ir.Num, ir.BoolConst)) and not (isinstance(e, ir.Ref) and e.target == "param") \
                    and not (isinstance(e, ir.Ref) and e.target == "member"):
                k = strip_key(e)
                if k not in seen:
                    seen.add(k)
                    out.append(e)
            return
        for child in _children(e):
            visit(child)

    for owner, role, e in ir.model_exprs(m):
        if isinstance(owner, ir.Param) or role in ("lo", "hi", "init") and isinstance(owner, (ir.Hormone, ir.Memory)):
            continue
        visit(e)
    for h in m.hormones:
        visit(h.lo)
        visit(h.hi)
    return out


def strip_key(e) -> str:
    import json
    def strip(d):
        if isinstance(d, dict):
            return {k: strip(v) for k, v in d.items() if k != "span"}
        if isinstance(d, list):
            return [strip(v) for v in d]
        return d
    return json.dumps(strip(e.model_dump()), sort_keys=True)


def _children(e):
    if isinstance(e, ir.Ref):
        return [e.index]
    if isinstance(e, ir.Field_):
        return [e.index]
    if isinstance(e, ir.Unary):
        return [e.operand]
    if isinstance(e, ir.Binary):
        return [e.left, e.right]
    if isinstance(e, ir.IfElse):
        return [e.cond, e.then, e.other]
    if isinstance(e, ir.Call):
        return list(e.args)
    if isinstance(e, ir.Reduce):
        return [e.where, e.body, e.default]
    return []


def prev_lets(m: ir.Model) -> list[str]:
    names = []
    for owner, role, e in ir.model_exprs(m):
        for n in ir.walk(e):
            if isinstance(n, ir.Ref) and n.target == "let" and n.prev and n.name not in names:
                names.append(n.name)
    return [l.name for l in m.lets if l.name in names]


def layout_of(m: ir.Model) -> Layout:
    lets = {l.name: l for l in m.lets}
    F, I, E, X, O = [], [], [], [], []
    defaults = param_values(m)
    for h in m.hormones:     # the declared range, at the default parameters
        F.append(Slot(h.name, "hormone", "F", 0, h.family, "float", const_value(h.lo, defaults),
                      const_value(h.hi, defaults), doc=h.doc))
    for mem in m.memories:
        if mem.type.startswith("index:"):
            I.append(Slot(mem.name, "memory", "I", 0, None, mem.type, doc=mem.doc))
        else:
            F.append(Slot(mem.name, "memory", "F", 0, None, mem.type, doc=mem.doc))
    for name in prev_lets(m):
        F.append(Slot(name, "prevlet", "F", 0, lets[name].family, lets[name].type))
    I.insert(0, Slot("state", "state", "I", 0, None, "state"))
    I.append(Slot("seed", "seed", "I", 0, None, "seed"))
    for em in m.emits:
        E.append(Slot(em.name, "emit", "E", 0, em.family, em.type))
    j = 0
    numbered = []
    for s in F + I + E:
        numbered.append(Slot(**{**s.__dict__, "index": j}))
        j += 1
    F, I, E = numbered[:len(F)], numbered[len(F):len(F) + len(I)], numbered[len(F) + len(I):]
    for k, i in enumerate(m.inputs):
        lo, hi = (0.0, 1.0) if i.type == "bool" else (i.lo, i.hi)
        X.append(Slot(i.name, "input", "X", k, None, i.type, lo, hi, i.doc, whole=i.whole))
    for k, o in enumerate(m.outputs):
        O.append(Slot(o.name, "output", "O", k, None, o.type, doc=o.doc))
    states = [s.name for s in m.states]
    return Layout(model=m.name, families=[f.name for f in m.families], F=F, I=I, X=X, O=O, E=E,
                  params=[p.name for p in m.params], consts=hoisted_constants(m), states=states,
                  behaviours=[s.behaviour for s in m.states],
                  initial=states.index(m.initial) if m.initial in states else 0)


def family_bounds(m: ir.Model, family: str) -> tuple[int, int | None]:
    """(fewest, most) members the model's host profile allows a host-sized family."""
    if not m.host:
        return 1, None
    from endocrine.lang.profiles import ProfileError, load_profile
    try:
        spec = load_profile(m.host).families.get(family)
    except ProfileError:
        return 1, None
    return (spec.min_size, spec.max_size) if spec is not None else (1, None)


def check_family_size(m: ir.Model, family: str, k) -> int:
    lo, hi = family_bounds(m, family)
    if not isinstance(k, (int, np.integer)) or isinstance(k, bool) or k < lo or (hi is not None and k > hi):
        allowed = f"{lo}..{hi}" if hi is not None else f">= {lo}"
        raise ValueError(f"family '{family}' needs a whole number of members {allowed}"
                         + (f" (host '{m.host}')" if hi is not None else "") + f", got {k!r}")
    return int(k)
