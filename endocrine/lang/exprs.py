"""The target-neutral expression nodes: what the lowering (:mod:`endocrine.backend.lowering`)
turns the IR's expressions into and every target's printer prints, and what a builtin's body
(:mod:`endocrine.lang.builtins`: ``min`` is ``b if b < a else a``) is built from. They live in
the language layer because the builtins table does; the lowering re-exports them."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Union


# ---- expressions ---------------------------------------------------------------------------
@dataclass(frozen=True)
class Lit:
    value: Union[float, bool, int]
    type: str                        # float | bool | int


@dataclass(frozen=True)
class Sym:
    """A named value. ``kind``: param, const, input (stored, float), x (this tick's input),
    stored (a slot between ticks: ``slot`` is hormone, memory, prevlet, state, seed), hprev
    (a scalar hormone's previous value), hnew, let, mem0, mem1, field / distance / bearing (of
    received message ``msg``), out, emit, size (a family's), loop (a loop variable), st0, st1,
    fired, done, tmp."""
    kind: str
    name: str = ""
    type: str = "float"
    index: Optional["Expr"] = None
    slot: str = ""
    family: Optional[str] = None
    msg: Optional["Sym"] = None


@dataclass(frozen=True)
class Un:
    op: str                          # neg | not
    x: "Expr"
    type: str


@dataclass(frozen=True)
class Bin:
    op: str                          # + - * / ** < <= > >= == != and or
    a: "Expr"
    b: "Expr"
    type: str


@dataclass(frozen=True)
class Cond:
    c: "Expr"
    a: "Expr"
    b: "Expr"
    type: str


@dataclass(frozen=True)
class Call:
    func: str                        # a pure builtin (min and max with two arguments)
    args: tuple
    type: str = "float"


@dataclass(frozen=True)
class Cast:
    to: str                          # float (from bool or int), bool (from float: != 0), int
    x: "Expr"

    @property
    def type(self) -> str:
        return self.to


@dataclass(frozen=True)
class Rand:
    """``random()`` at a call site; with ``family``, ``random_index(family)``."""
    site: int
    family: Optional[str] = None

    @property
    def type(self) -> str:
        return "int" if self.family else "float"


Expr = Union[Lit, Sym, Un, Bin, Cond, Call, Cast, Rand]


def expr_nodes(e):
    """Every expression node under e (itself included)."""
    yield e
    for c in _expr_children(e):
        if c is not None:
            yield from expr_nodes(c)


def _expr_children(e):
    if isinstance(e, Sym):
        return (e.index,)
    if isinstance(e, Un):
        return (e.x,)
    if isinstance(e, Bin):
        return (e.a, e.b)
    if isinstance(e, Cond):
        return (e.c, e.a, e.b)
    if isinstance(e, Call):
        return e.args
    if isinstance(e, Cast):
        return (e.x,)
    return ()
