"""The typed abstract syntax tree: what a .endo file says, before names are resolved.

Produced by :mod:`endocrine.lang.lower` (the only code that sees Lark trees) and consumed by
:mod:`endocrine.lang.resolve`. Plain frozen dataclasses; every node carries its source span.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Union

from endocrine.lang.diagnostics import Span


# ---- expressions -------------------------------------------------------------------------
@dataclass(frozen=True)
class Num:
    value: float
    text: str
    span: Span


@dataclass(frozen=True)
class BoolLit:
    value: bool
    span: Span


@dataclass(frozen=True)
class Name:
    id: str
    span: Span


@dataclass(frozen=True)
class Unary:
    op: str          # "-" or "not"
    operand: "Expr"
    span: Span


@dataclass(frozen=True)
class Binary:
    op: str          # + - * / ** < <= > >= == != and or
    left: "Expr"
    right: "Expr"
    span: Span


@dataclass(frozen=True)
class IfElse:
    cond: "Expr"
    then: "Expr"
    other: "Expr"
    span: Span


@dataclass(frozen=True)
class Index:
    base: "Expr"
    index: "Expr"
    span: Span


@dataclass(frozen=True)
class Attr:
    base: "Expr"
    name: str
    name_span: Span
    span: Span


@dataclass(frozen=True)
class Keyword:
    name: str
    value: "Expr"
    span: Span


@dataclass(frozen=True)
class Comprehension:
    """``body for var in source [where cond]`` as a call argument."""
    body: "Expr"
    var: str
    source: str
    source_span: Span
    where: "Expr | None"
    span: Span


@dataclass(frozen=True)
class Selection:
    """``var in source [where cond]`` as a call argument (``count``, ``any``)."""
    var: str
    source: str
    source_span: Span
    where: "Expr | None"
    span: Span


@dataclass(frozen=True)
class Call:
    func: str
    func_span: Span
    args: tuple["Arg", ...]
    span: Span


Expr = Union[Num, BoolLit, Name, Unary, Binary, IfElse, Index, Attr, Call]
Arg = Union[Num, BoolLit, Name, Unary, Binary, IfElse, Index, Attr, Call, Keyword, Comprehension, Selection]


# ---- declarations ------------------------------------------------------------------------
@dataclass(frozen=True)
class Range:
    lo: Expr
    hi: Expr
    span: Span


@dataclass(frozen=True)
class FamilyIndex:
    var: str
    family: str
    span: Span
    family_span: Span


@dataclass(frozen=True)
class Import:
    path: str
    span: Span


@dataclass(frozen=True)
class FamilyDecl:
    name: str
    doc: str | None
    members: tuple[str, ...] | None   # None: the host gives the members at run time
    span: Span
    name_span: Span


@dataclass(frozen=True)
class ParamDecl:
    name: str
    default: Expr
    range: Range | None
    doc: str | None
    override: bool
    span: Span
    name_span: Span


@dataclass(frozen=True)
class InputDecl:
    name: str
    type: str
    type_span: Span
    range: Range | None
    doc: str | None
    span: Span
    name_span: Span


@dataclass(frozen=True)
class HormoneClause:
    kind: str                      # base | decay | init | stimulus | inhibitor
    expr: Expr
    cond: tuple[str, Expr] | None  # ("when" | "unless", condition)
    span: Span
    unit: str | None = None        # decay over EXPR UNIT: "s" or "ticks" (expr is then a duration)
    unit_span: Span | None = None


@dataclass(frozen=True)
class TickDecl:
    """``tick 0.1 s``: the length of one tick, for durations written in seconds."""
    seconds: float
    text: str
    span: Span


@dataclass(frozen=True)
class HormoneDecl:
    name: str
    index: FamilyIndex | None
    range: Range
    doc: str | None
    clauses: tuple[HormoneClause, ...]
    override: bool
    span: Span
    name_span: Span


@dataclass(frozen=True)
class LetDecl:
    name: str
    index: FamilyIndex | None
    expr: Expr
    doc: str | None
    override: bool
    span: Span
    name_span: Span


@dataclass(frozen=True)
class MemoryClause:
    kind: str                 # every | enter | when
    state: str | None
    state_span: Span | None
    cond: Expr | None
    expr: Expr
    span: Span


@dataclass(frozen=True)
class MemoryDecl:
    name: str
    type: str
    type_span: Span
    init: Expr
    doc: str | None
    clauses: tuple[MemoryClause, ...]
    override: bool
    span: Span
    name_span: Span


@dataclass(frozen=True)
class EmitDecl:
    name: str
    index: FamilyIndex | None
    expr: Expr | None         # None: emit the value of the same name
    override: bool
    span: Span
    name_span: Span


@dataclass(frozen=True)
class OutputDecl:
    name: str
    expr: Expr
    doc: str | None
    override: bool
    span: Span
    name_span: Span


@dataclass(frozen=True)
class StateDef:
    name: str
    behaviour: str
    behaviour_span: Span
    doc: str | None
    override: bool
    span: Span
    name_span: Span


@dataclass(frozen=True)
class StatesBlock:
    states: tuple[StateDef, ...]
    span: Span


@dataclass(frozen=True)
class InitialDecl:
    state: str
    override: bool
    span: Span
    name_span: Span


@dataclass(frozen=True)
class Transition:
    src: str
    dst: str
    guard: Expr
    override: bool
    span: Span
    src_span: Span
    dst_span: Span


@dataclass(frozen=True)
class Assignment:
    name: str
    expr: Expr
    span: Span
    name_span: Span


@dataclass(frozen=True)
class EntryBlock:
    state: str
    state_span: Span
    assignments: tuple[Assignment, ...]
    span: Span


Item = Union[Import, TickDecl, FamilyDecl, ParamDecl, InputDecl, HormoneDecl, LetDecl, MemoryDecl, EmitDecl,
             OutputDecl, StatesBlock, InitialDecl, Transition, EntryBlock]


@dataclass(frozen=True)
class Module:
    file: str
    name: str
    doc: str | None
    host: str | None
    host_span: Span | None
    items: tuple[Item, ...]
    span: Span
    name_span: Span
