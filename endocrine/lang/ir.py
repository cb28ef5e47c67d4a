"""Stage 4: the validated intermediate representation (frozen pydantic models).

Every node carries the source span it came from. An IR is JSON-serialisable
(``model.model_dump_json()``), round-trips (``Model.model_validate_json``), and has a
published JSON schema (``endocrine compile --target ir-schema`` / :func:`json_schema`).

Types of expressions are strings: ``bool``, ``float`` (ints and floats are both float64 at
run time), ``index:<family>`` (a member of a family, an integer 0..K-1) and ``error`` (an
expression that failed to resolve; never present in an IR without errors).

Reference timing (``Ref.prev``) is explicit, so no later stage needs to know the rules:
``prev=True`` reads the value a hormone, derived value or memory had at the end of the
previous tick; ``prev=False`` reads this tick's value.
"""
from __future__ import annotations

from typing import Annotated, Literal, Optional, Union

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, model_serializer

from endocrine.lang.diagnostics import Span

IR_VERSION = 1


class Node(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", defer_build=True)
    span: Span


# ---- expressions -------------------------------------------------------------------------
class Num(Node):
    kind: Literal["num"] = "num"
    value: float
    type: str = "float"


class BoolConst(Node):
    kind: Literal["bool"] = "bool"
    value: bool
    type: str = "bool"


RefTarget = Literal["param", "input", "hormone", "let", "memory", "loopvar", "member"]


class Ref(Node):
    """A name: a parameter, an input, a hormone, a derived value (let), a memory, a loop
    variable, or a member constant of a declared family (``value`` holds its index)."""
    kind: Literal["ref"] = "ref"
    target: RefTarget
    name: str
    prev: bool = False
    index: Optional["Expr"] = None
    value: Optional[int] = None
    type: str


class Field_(Node):
    """``m.NAME`` inside a reduction over received messages: an emitted field of the sender
    (emitted at the end of the previous tick), or the host's ``distance`` / ``bearing``."""
    kind: Literal["field"] = "field"
    var: str
    name: str
    index: Optional["Expr"] = None
    type: str


class Unary(Node):
    kind: Literal["unary"] = "unary"
    op: Literal["neg", "not"]
    operand: "Expr"
    type: str


BinOp = Literal["+", "-", "*", "/", "**", "<", "<=", ">", ">=", "==", "!=", "and", "or"]


class Binary(Node):
    kind: Literal["binary"] = "binary"
    op: BinOp
    left: "Expr"
    right: "Expr"
    type: str


class IfElse(Node):
    kind: Literal["if"] = "if"
    cond: "Expr"
    then: "Expr"
    other: "Expr"
    type: str


def _builtin(name: str) -> str:
    from endocrine.lang.builtins import BUILTINS      # the one table of builtins (a new one needs nothing here)
    if name not in BUILTINS:
        raise ValueError(f"'{name}' is not a builtin; builtins are {', '.join(BUILTINS)}")
    return name


CallFn = Annotated[str, AfterValidator(_builtin)]     # a name in endocrine.lang.builtins.BUILTINS


class Call(Node):
    """A built-in function. ``in_state`` carries its state in ``state``; ``random_index``
    its family in ``family``."""
    kind: Literal["call"] = "call"
    func: CallFn
    args: list["Expr"] = []
    state: Optional[str] = None
    family: Optional[str] = None
    site: int = 0          # random(): a number unique in the model, separating streams
    type: str


ReduceOp = Literal["sum", "count", "min", "max", "any", "all", "argmax", "argmin"]


class Reduce(Node):
    """A reduction over the messages received this tick (``source == "received"``) or over
    the members of a family (``source`` is the family's name)."""
    kind: Literal["reduce"] = "reduce"
    op: ReduceOp
    var: str
    source: str
    where: Optional["Expr"] = None
    body: Optional["Expr"] = None
    default: Optional["Expr"] = None
    type: str


Expr = Annotated[Union[Num, BoolConst, Ref, Field_, Unary, Binary, IfElse, Call, Reduce],
                 Field(discriminator="kind")]


# ---- declarations ------------------------------------------------------------------------
class Family(Node):
    name: str
    members: Optional[list[str]] = None     # None: the host gives the size at run time
    doc: Optional[str] = None


class Param(Node):
    name: str
    default: Expr                           # literals and other parameters only
    lo: Optional[Expr] = None
    hi: Optional[Expr] = None
    doc: Optional[str] = None
    type: str = "float"                     # float, or bool for a switch (true/false)


class Input(Node):
    name: str
    type: str                               # bool | float | index:<family>
    lo: Optional[float] = None
    hi: Optional[float] = None
    doc: Optional[str] = None
    whole: bool = False                     # declared `int`: a whole number (float64 at run time)


class Term(Node):
    """One stimulus (sign +1) or inhibitor (sign -1): ``sign * expr`` added when ``cond``."""
    sign: Literal[1, -1]
    expr: Expr
    cond: Optional[Expr] = None


class Hormone(Node):
    """``H(t) = clamp(base + decay * H(t-1) + sum(terms), lo, hi)``."""
    name: str
    family: Optional[str] = None
    var: Optional[str] = None
    lo: Expr
    hi: Expr
    base: Optional[Expr] = None
    decay: Expr
    init: Optional[Expr] = None
    terms: list[Term] = []
    doc: Optional[str] = None


class Let(Node):
    name: str
    family: Optional[str] = None
    var: Optional[str] = None
    expr: Expr
    type: str
    doc: Optional[str] = None


class Clause(Node):
    """A memory update: ``every`` tick, on ``enter`` of ``state``, or ``when`` ``cond``.
    The first clause whose trigger fires this tick gives the new value."""
    trigger: Literal["every", "enter", "when"]
    state: Optional[str] = None
    cond: Optional[Expr] = None
    expr: Expr


class Memory(Node):
    name: str
    type: str
    init: Expr
    clauses: list[Clause] = []
    doc: Optional[str] = None


class Emit(Node):
    name: str
    family: Optional[str] = None
    var: Optional[str] = None
    expr: Expr
    type: str


class Output(Node):
    name: str
    expr: Expr
    type: str
    doc: Optional[str] = None


class State(Node):
    name: str
    behaviour: str
    doc: Optional[str] = None


class Transition(Node):
    src: str
    dst: str
    guard: Expr


class Model(Node):
    ir_version: int = IR_VERSION
    name: str
    doc: Optional[str] = None
    host: Optional[str] = None
    host_span: Optional[Span] = None
    tick_s: Optional[float] = Field(None, description="seconds per tick, where the model declares it "
                                                      "('tick 0.1 s'); absent otherwise")
    files: list[str] = []
    families: list[Family] = []
    params: list[Param] = []
    inputs: list[Input] = []
    hormones: list[Hormone] = []
    lets: list[Let] = []
    memories: list[Memory] = []
    emits: list[Emit] = []
    outputs: list[Output] = []
    states: list[State] = []
    initial: Optional[str] = None
    transitions: list[Transition] = []

    @model_serializer(mode="wrap")
    def _without_unset_tick(self, handler):
        # a model that declares no tick serialises as before (the kernel cache keys on this text)
        data = handler(self)
        if isinstance(data, dict) and data.get("tick_s", 0) is None:
            del data["tick_s"]
        return data

    # lookups (not serialised state; cheap to recompute)
    def hormone(self, name: str) -> Hormone | None:
        return next((h for h in self.hormones if h.name == name), None)

    def by_name(self) -> dict[str, Node]:
        out: dict[str, Node] = {}
        for group in (self.params, self.inputs, self.hormones, self.lets, self.memories):
            for d in group:
                out[d.name] = d
        return out


for _cls in (Ref, Field_, Unary, Binary, IfElse, Call, Reduce, Param, Term, Hormone, Let, Clause,
             Memory, Emit, Output, Transition, Model):
    _cls.model_rebuild()


def json_schema() -> dict:
    """The published JSON schema of the IR."""
    from endocrine.lang.builtins import BUILTINS
    schema = Model.model_json_schema()
    schema["$defs"]["Call"]["properties"]["func"]["enum"] = list(BUILTINS)     # the table's names, as validated
    schema["$id"] = f"https://endocrine.dev/schema/ir-v{IR_VERSION}.json"
    schema["title"] = "endocrine IR"
    return schema


def walk(expr) -> "list":
    """All expression nodes under ``expr`` (itself included), depth first."""
    out, stack = [], [expr]
    while stack:
        e = stack.pop()
        if e is None:
            continue
        out.append(e)
        if isinstance(e, Ref):
            stack.append(e.index)
        elif isinstance(e, Field_):
            stack.append(e.index)
        elif isinstance(e, Unary):
            stack.append(e.operand)
        elif isinstance(e, Binary):
            stack.extend((e.left, e.right))
        elif isinstance(e, IfElse):
            stack.extend((e.cond, e.then, e.other))
        elif isinstance(e, Call):
            stack.extend(e.args)
        elif isinstance(e, Reduce):
            stack.extend((e.where, e.body, e.default))
    return out


def reads_messages(m: Model) -> bool:
    """Whether any expression of the model reduces over the messages it receives.

    >>> import endocrine
    >>> reads_messages(endocrine.load_model("models/ch5/hibas.endo")), reads_messages(endocrine.load_model("models/ch4/sleep.endo"))
    (True, False)
    """
    return any(isinstance(e, Reduce) and e.source == "received"
               for _, _, top in model_exprs(m) for e in walk(top))


def reads_bearing(m: Model) -> bool:
    """Whether any expression of the model reads a received message's ``bearing`` (a host that
    computes bearings may skip them for a model that never reads one).

    >>> import endocrine
    >>> reads_bearing(endocrine.load_model("models/ch3/system1.endo")), reads_bearing(endocrine.load_model("models/ch5/hibas.endo"))
    (True, False)
    """
    return any(isinstance(e, Field_) and e.name == "bearing" for _, _, top in model_exprs(m) for e in walk(top))


def bearing_sign_only(m: Model) -> bool:
    """Whether the model reads received bearings only by comparing them with 0 (``m.bearing > 0``,
    ``0 >= m.bearing`` ...), so that a host may hand it any number of the same sign (and 0 where
    the bearing is 0) in place of a bearing far from 0 and from pi.

    >>> import endocrine
    >>> bearing_sign_only(endocrine.load_model("models/ch3/system1.endo"))
    True
    """
    reads, compared = [], set()
    for _, _, top in model_exprs(m):
        for e in walk(top):
            if isinstance(e, Field_) and e.name == "bearing":
                reads.append(e)
            elif isinstance(e, Binary) and e.op in ("<", "<=", ">", ">=", "==", "!="):
                for a, b in ((e.left, e.right), (e.right, e.left)):
                    if isinstance(a, Field_) and a.name == "bearing" and isinstance(b, Num) and b.value == 0.0:
                        compared.add(id(a))
    return bool(reads) and all(id(e) in compared for e in reads)


def model_exprs(m: Model):
    """(owner, role, expr) for every top-level expression in a model."""
    for p in m.params:
        yield p, "default", p.default
        if p.lo is not None:
            yield p, "lo", p.lo
        if p.hi is not None:
            yield p, "hi", p.hi
    for h in m.hormones:
        yield h, "lo", h.lo
        yield h, "hi", h.hi
        yield h, "decay", h.decay
        if h.base is not None:
            yield h, "base", h.base
        if h.init is not None:
            yield h, "init", h.init
        for t in h.terms:
            yield h, "stimulus" if t.sign > 0 else "inhibitor", t.expr
            if t.cond is not None:
                yield h, "condition", t.cond
    for l in m.lets:
        yield l, "expr", l.expr
    for mem in m.memories:
        yield mem, "init", mem.init
        for c in mem.clauses:
            yield mem, "clause", c.expr
            if c.cond is not None:
                yield mem, "condition", c.cond
    for e in m.emits:
        yield e, "emit", e.expr
    for o in m.outputs:
        yield o, "output", o.expr
    for t in m.transitions:
        yield t, "guard", t.guard
