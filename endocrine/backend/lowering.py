"""One lowering of the IR to target-neutral statements: the tick of one robot, with its order,
casts, short-circuits, guarded divisions, reductions and error sites all explicit. Every target
is a printer of this (:mod:`.printer`); the reference interpreter is not (it walks the IR, as
the independent oracle).

A tick (docs/language.md, "Semantics"), as :func:`lower` writes it:

1. read the stored state: the current state, the inputs (cast to their types), the previous
   values of hormones and memories;
2. hormones and derived values in the dependency graph's order;
3. the transitions, then the memories;
4. the outputs and emitted fields (from the new state and memories);
5. write back hormones, memories, the previous values of derived values and the state.

Expressions (:class:`Lit`, :class:`Sym`, :class:`Un`, :class:`Bin`, :class:`Cond`,
:class:`Call`, :class:`Cast`, :class:`Rand`) have no side effects and no errors; whatever
needs a statement (a division, a short-circuit whose right side has statements, a reduction)
is a statement before the expression that uses its result. Names are symbolic (:class:`Sym`):
a printer decides how each kind is spelt (``h_hunger`` in Python, ``s->hunger`` in C).

>>> from endocrine.lang.frontend import check_text
>>> m = check_text('''model m host foraging
... input demand: float
... output speed = 10 / demand''').model
>>> prog = lower(m)
>>> [type(s).__name__ for s in prog.body][7:11]
['Set', 'DivGuard', 'Set', 'Set']
>>> prog.sites[0].col
21
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional, Union

from endocrine.lang import ir
from endocrine.lang.exprs import Bin, Call, Cast, Cond, Expr, Lit, Rand, Sym, Un, expr_nodes  # noqa: F401  (re-exported)
from endocrine.lang.builtins import BUILTINS
from endocrine.lang.graph import build_graph, evaluation_order
from endocrine.backend.layout import Layout, hoisted_constants, is_param_only, layout_of, strip_key


# ---- expressions: the nodes are endocrine.lang.exprs' (a builtin's body is built from them) ----


# ---- statements ------------------------------------------------------------------------------
@dataclass
class Comment:
    text: str                        # from the model (file names): printers escape it


@dataclass
class Set:
    """``target = value``; ``decl``: the first assignment of a local of that type."""
    target: Sym
    value: Expr
    decl: Optional[str] = None


@dataclass
class Decl:
    """A local declared before the branches that assign it (``family``: one per member)."""
    target: Sym
    type: str
    family: Optional[str] = None


@dataclass
class If:
    cond: Expr
    then: list
    other: list = field(default_factory=list)


@dataclass
class Loop:
    """``for var in 0 .. size(family) - 1``."""
    var: Sym
    family: str
    body: list


@dataclass
class MsgLoop:
    """For every message the robot received this tick; ``var`` names it."""
    var: Sym
    body: list


@dataclass
class DivGuard:
    """Stop the tick with a division-by-zero error at ``site`` (an index in ``Program.sites``)
    when ``divisor`` is zero."""
    divisor: Sym
    site: int


@dataclass
class Finite:
    """Checked mode: stop with error ``vid`` (an index in ``Program.values``) when ``value`` is
    NaN or infinite."""
    value: Sym
    vid: int


Stmt = Union[Comment, Set, Decl, If, Loop, MsgLoop, DivGuard, Finite]


@dataclass
class Program:
    model: ir.Model
    layout: Layout
    body: list                       # one robot's tick
    scratch: list                    # Decl of family-sized locals (may live outside a robot loop)
    sites: list                      # division sites: spans
    values: list                     # checked values: (what, name, span)
    states: dict                     # state name -> id
    checked: bool


def walk(stmts):
    """Every statement, depth first."""
    for s in stmts:
        yield s
        if isinstance(s, If):
            yield from walk(s.then)
            yield from walk(s.other)
        elif isinstance(s, (Loop, MsgLoop)):
            yield from walk(s.body)


def where(span) -> str:
    return f"{span.file}:{span.line}"


def _ty(t: str) -> str:
    """An IR type as a lowering type."""
    return "int" if t.startswith("index:") else ("bool" if t == "bool" else "float")


FLOAT0 = Lit(0.0, "float")
TRUE, FALSE = Lit(True, "bool"), Lit(False, "bool")


def num(x) -> Expr:
    """A numeric operand: booleans count as 0/1."""
    return Cast("float", x) if x.type == "bool" else x


def to_float(x) -> Expr:
    return x if x.type == "float" else Cast("float", x)


@dataclass(frozen=True)
class Env:
    late: bool = False               # outputs and emits: this tick's new state and memories
    loops: tuple = ()                # (IR loop variable, Sym)
    msg: Optional[Sym] = None        # inside a reduction over received messages

    def bind(self, var, sym) -> "Env":
        return Env(self.late, self.loops + ((var, sym),), self.msg)

    def loop(self, var) -> Sym:
        return dict(self.loops)[var]


class Lowering:
    def __init__(self, m: ir.Model, checked: bool = False):
        self.m = m
        self.checked = checked
        self.layout = layout_of(m)
        self.consts = {strip_key(e): k for k, e in enumerate(hoisted_constants(m))}
        self.state_ids = {s.name: k for k, s in enumerate(m.states)}
        self.hormones = {h.name: h for h in m.hormones}
        self.lets = {l.name: l for l in m.lets}
        self.order = [n.split(":", 1) for n in evaluation_order(build_graph(m))]
        self.n_tmp = 0
        self.sites: list = []
        self.values: list = []

    def loop_var(self, var: str) -> Sym:
        """A loop variable: a counter, then the model's name (unique however names look)."""
        self.n_tmp += 1
        return Sym("loop", f"{self.n_tmp}_{var.lstrip('_')}", "int")

    def tmp(self, stem: str, type: str = "float") -> Sym:
        self.n_tmp += 1
        return Sym("tmp", f"{stem}{self.n_tmp}", type)

    # ---- expressions: (statements, expression) ----
    def ex(self, e, env: Env) -> tuple[list, Expr]:
        # (only a parameter-only expression can be one of the hoisted constants: the others
        # skip the key, a JSON dump of the whole subexpression at every level of it)
        if self.consts and not isinstance(e, (ir.Num, ir.BoolConst)) and is_param_only(e):
            k = self.consts.get(strip_key(e))
            if k is not None:
                c = Sym("const", str(k))
                return [], Cast("bool", c) if e.type == "bool" else c
        return getattr(self, "ex_" + e.kind)(e, env)

    def ex_num(self, e: ir.Num, env):
        return [], Lit(int(e.value), "int") if e.type.startswith("index:") else Lit(float(e.value), "float")

    def ex_bool(self, e: ir.BoolConst, env):
        return [], Lit(bool(e.value), "bool")

    def ex_ref(self, e: ir.Ref, env: Env):
        t = e.target
        if t == "param":
            p = Sym("param", e.name)
            return [], Cast("bool", p) if e.type == "bool" else p
        if t == "member":
            return [], Lit(int(e.value), "int")
        if t == "loopvar":
            return [], env.loop(e.name)
        if t == "input":
            return [], Sym("x", e.name, _ty(e.type))
        if t == "memory":
            late = env.late and not e.prev
            return [], Sym("mem1" if late else "mem0", e.name, _ty(e.type))
        stmts, idx = ([], None)
        if e.index is not None:
            stmts, idx = self.ex(e.index, env)
        if t == "hormone":
            if not e.prev:
                return stmts, Sym("hnew", e.name, "float", idx, family=self.hormones[e.name].family)
            if idx is None:
                return stmts, Sym("hprev", e.name)
            return stmts, Sym("stored", e.name, "float", idx, slot="hormone")
        let = self.lets[e.name]
        if not e.prev:
            return stmts, Sym("let", e.name, _ty(let.type), idx, family=let.family)
        v = Sym("stored", e.name, "float", idx, slot="prevlet")
        return stmts, self.from_float(v, let.type)

    def from_float(self, v: Expr, t: str) -> Expr:
        """A value stored as float64 read back as its type."""
        return Cast(_ty(t), v) if _ty(t) != "float" else v

    def ex_field(self, e: ir.Field_, env: Env):
        j = env.msg
        if e.name in ("distance", "bearing"):
            return [], Sym(e.name, msg=j)
        stmts, idx = ([], None)
        if e.index is not None:
            stmts, idx = self.ex(e.index, env)
        return stmts, self.from_float(Sym("field", e.name, "float", idx, msg=j), e.type)

    def ex_unary(self, e: ir.Unary, env):
        s, x = self.ex(e.operand, env)
        return s, Un("not", x, "bool") if e.op == "not" else Un("neg", num(x), "float")

    def ex_binary(self, e: ir.Binary, env):
        ls, a = self.ex(e.left, env)
        rs, b = self.ex(e.right, env)
        op = e.op
        if op in ("and", "or"):
            if not rs:
                return ls, Bin(op, a, b, "bool")
            t = self.tmp("b", "bool")
            test = t if op == "and" else Un("not", t, "bool")
            return ls + [Set(t, a, decl="bool"), If(test, rs + [Set(t, b)])], t
        if op in ("==", "!=") and "int" in (a.type, b.type) and "float" not in (a.type, b.type):
            return ls + rs, Bin(op, a, b, "bool")
        if op == "/":
            if isinstance(b, Lit) and b.value != 0:
                return ls + rs, Bin("/", num(a), b, "float")
            d = self.tmp("d")
            self.sites.append(e.right.span)
            return ls + rs + [Set(d, num(b), decl="float"), DivGuard(d, len(self.sites) - 1)], Bin("/", num(a), d, "float")
        t = "float" if op in ("+", "-", "*", "**") else "bool"
        return ls + rs, Bin(op, num(a), num(b), t)

    def ex_if(self, e: ir.IfElse, env):
        cs, c = self.ex(e.cond, env)
        ts, a = self.ex(e.then, env)
        os_, b = self.ex(e.other, env)
        t = _ty(e.type)
        if t == "float":
            a, b = num(a), num(b)
        if not ts and not os_:
            return cs, Cond(c, a, b, t)
        v = self.tmp("v", t)
        return cs + [Decl(v, t), If(c, ts + [Set(v, a)], os_ + [Set(v, b)])], v

    def ex_call(self, e: ir.Call, env: Env):
        f = e.func
        if f == "in_state":
            return [], Bin("==", Sym("st1" if env.late else "st0", type="int"), Lit(self.state_ids[e.state], "int"), "bool")
        if f == "random":
            return [], Rand(e.site)
        if f == "random_index":
            return [], Rand(e.site, e.family)
        stmts, args = [], []
        for a in e.args:
            s, x = self.ex(a, env)
            stmts += s
            args.append(num(x))
        if BUILTINS[f].variadic:                 # min, max: left to right, two at a time
            out = args[0]
            for b in args[1:]:
                out = Call(f, (out, b))
            return stmts, out
        return stmts, Call(f, tuple(args))

    def ex_reduce(self, e: ir.Reduce, env: Env):
        op = e.op
        kind = "bool" if op in ("any", "all") else ("int" if op in ("argmin", "argmax") else "float")
        acc = self.tmp("acc", "bool" if op in ("any", "all") else "float")
        seen = self.tmp("seen", "bool")
        arg = self.tmp("arg", "int") if kind == "int" else None
        if e.source == "received":
            j = self.tmp("j", "int")
            inner = Env(env.late, env.loops, j)
            loopv = None
        else:
            k = self.loop_var(e.var)
            inner = env.bind(e.var, k)
            loopv = k
        init = {"sum": FLOAT0, "count": FLOAT0, "any": FALSE, "all": TRUE}.get(op, FLOAT0)
        pre = [Set(acc, init, decl=acc.type)]
        if op in ("min", "max", "argmin", "argmax"):
            pre.append(Set(seen, FALSE, decl="bool"))
        if arg is not None:
            pre.append(Set(arg, Lit(0, "int"), decl="int"))
        gs, cond = self.ex(e.where, inner) if e.where is not None else ([], None)
        if op == "count":
            body = [Set(acc, Bin("+", acc, Lit(1.0, "float"), "float"))]
        elif op == "any" and e.body is None:
            body = [Set(acc, TRUE)]
        else:
            bs, b = self.ex(e.body, inner)
            if op == "sum":
                body = bs + [Set(acc, Bin("+", acc, num(b), "float"))]
            elif op == "any":
                body = bs + [If(b, [Set(acc, TRUE)])]
            elif op == "all":
                body = bs + [If(Un("not", b, "bool"), [Set(acc, FALSE)])]
            else:
                v = self.tmp("v")
                better = Bin("<" if op in ("min", "argmin") else ">", v, acc, "bool")
                take = [Set(acc, v), Set(seen, TRUE)] + ([Set(arg, loopv)] if arg is not None else [])
                body = bs + [Set(v, num(b), decl="float"), If(Bin("or", Un("not", seen, "bool"), better, "bool"), take)]
        inside = gs + ([If(cond, body)] if cond is not None else body)
        loop = MsgLoop(j, inside) if e.source == "received" else Loop(loopv, e.source, inside)
        out = pre + [loop]
        if arg is not None:
            return out, arg
        if op in ("min", "max") and e.default is not None:
            ds, dv = self.ex(e.default, env)
            out += [If(Un("not", seen, "bool"), ds + [Set(acc, num(dv))])]
        return out, acc

    # ---- declarations ----
    def finite(self, v: Sym, what: str, name: str, span) -> list:
        if not self.checked:
            return []
        self.values.append((what, name, span))
        return [Finite(v, len(self.values) - 1)]

    def per_member(self, family, var, body_fn) -> list:
        """``body_fn(env, member)`` once, or in a loop over the family's members."""
        if not family:
            return body_fn(Env(), None)
        k = self.loop_var(var)
        return [Loop(k, family, body_fn(Env().bind(var, k), k))]

    def hormone(self, h: ir.Hormone) -> list:
        def body(env, k):
            prev = Sym("stored", h.name, "float", k, slot="hormone") if k is not None else Sym("hprev", h.name)
            v = self.tmp("h")
            bs, b = self.ex(h.base, env) if h.base is not None else ([], FLOAT0)
            ds, d = self.ex(h.decay, env)
            out = bs + ds + [Set(v, Bin("+", num(b), Bin("*", num(d), prev, "float"), "float"), decl="float")]
            for term in h.terms:
                ts, x = self.ex(term.expr, env)
                add = [Set(v, Bin("+" if term.sign > 0 else "-", v, num(x), "float"))]
                out.append(Comment(f"{where(term.span)} {'stimulus' if term.sign > 0 else 'inhibitor'}"))
                if term.cond is None:
                    out += ts + add
                else:
                    cs, c = self.ex(term.cond, env)
                    out += cs + [If(c, ts + add)]
            ls, lo = self.ex(h.lo, env)
            hs, hi = self.ex(h.hi, env)
            out += ls + hs + [Set(v, Call("clamp", (v, num(lo), num(hi))))]
            out += self.finite(v, "hormone", h.name, h.span)
            target = Sym("hnew", h.name, "float", k, family=h.family)
            return out + [Set(target, v, decl=None if h.family else "float")]
        head = [Comment(f"{where(h.span)} hormone {h.name}" + (f"[{h.var} in {h.family}]" if h.family else ""))]
        return head + self.per_member(h.family, h.var, body)

    def let(self, l: ir.Let) -> list:
        t = _ty(l.type)

        def body(env, k):
            s, x = self.ex(l.expr, env)
            if t == "float":
                x = num(x)
            target = Sym("let", l.name, t, k, family=l.family)
            if k is None and not self.checked:
                return s + [Set(target, x, decl=t)]
            v = self.tmp("l", t)
            return s + [Set(v, x, decl=t)] + (self.finite(v, "derived value", l.name, l.span) if t == "float" else []) + \
                [Set(target, v, decl=None if l.family else t)]
        return [Comment(f"{where(l.span)} let {l.name}")] + self.per_member(l.family, l.var, body)

    def transitions(self) -> list:
        st0, st1, fired = Sym("st0", type="int"), Sym("st1", type="int"), Sym("fired", type="bool")
        out = [Comment("state machine: the first transition out of the current state whose guard holds"),
               Set(st1, st0, decl="int"), Set(fired, FALSE, decl="bool")]
        by_src: dict[str, list] = {}
        for t in self.m.transitions:
            by_src.setdefault(t.src, []).append(t)
        for src, ts in by_src.items():
            block = []
            for t in ts:
                gs, g = self.ex(t.guard, Env())
                block += [Comment(f"{where(t.span)} {t.src} -> {t.dst}"),
                          If(Un("not", fired, "bool"), gs + [If(g, [Set(st1, Lit(self.state_ids[t.dst], "int")),
                                                                   Set(fired, TRUE)])])]
            out += [Comment(f"in state {src}"), If(Bin("==", st0, Lit(self.state_ids[src], "int"), "bool"), block)]
        return out

    def memory(self, mem: ir.Memory) -> list:
        t = _ty(mem.type)
        new, old = Sym("mem1", mem.name, t), Sym("mem0", mem.name, t)
        done = Sym("done", mem.name, "bool")
        out = [Comment(f"{where(mem.span)} memory {mem.name}"), Set(new, old, decl=t), Set(done, FALSE, decl="bool")]
        not_done = Un("not", done, "bool")
        for c in mem.clauses:
            es, x = self.ex(c.expr, Env())
            assign = es + [Set(new, x if t != "float" else num(x)), Set(done, TRUE)]
            if c.trigger == "every":
                out.append(If(not_done, assign))
            elif c.trigger == "enter":
                st = Lit(self.state_ids[c.state], "int")
                entered = Bin("and", Bin("and", not_done, Sym("fired", type="bool"), "bool"),
                              Bin("==", Sym("st1", type="int"), st, "bool"), "bool")
                out += [Comment(f"on entering {c.state}"), If(entered, assign)]
            else:
                cs, cond = self.ex(c.cond, Env())
                out.append(If(not_done, cs + [If(cond, assign)]))
        return out

    def outputs(self) -> list:
        late, out = Env(late=True), []
        for o in self.m.outputs:
            s, x = self.ex(o.expr, late)
            t = "int" if _ty(o.type) == "int" else "float"     # a family member stays a whole number
            v = self.tmp("o", t)
            out += [Comment(f"{where(o.span)} output {o.name}")] + s + [Set(v, x if t == "int" else to_float(x), decl=t)]
            out += (self.finite(v, "output", o.name, o.span) if t == "float" else []) + [Set(Sym("out", o.name, t), v)]
        for em in self.m.emits:
            def body(env, k, em=em):
                s, x = self.ex(em.expr, Env(True, env.loops))
                return s + [Set(Sym("emit", em.name, "float", k), to_float(x))]
            out += [Comment(f"{where(em.span)} emit {em.name}")] + self.per_member(em.family, em.var, body)
        return out

    def tick(self) -> Program:
        m, L = self.m, self.layout
        body: list = [Comment("read the stored state"),
                      Set(Sym("st0", type="int"), Sym("stored", "state", "int", slot="state"), decl="int")]
        for s in L.X:
            raw = Sym("input", s.name)
            t = _ty(s.dtype)
            body.append(Set(Sym("x", s.name, t), Cast(t, raw) if t != "float" else raw, decl=t))
        for h in m.hormones:
            if not h.family:
                body.append(Set(Sym("hprev", h.name), Sym("stored", h.name, slot="hormone"), decl="float"))
        for mem in m.memories:
            t = _ty(mem.type)
            stored = Sym("stored", mem.name, "int" if t == "int" else "float", slot="memory")
            body.append(Set(Sym("mem0", mem.name, t), Cast("bool", stored) if t == "bool" else stored, decl=t))
        scratch = []
        for h in m.hormones:
            if h.family:
                scratch.append(Decl(Sym("hnew", h.name, family=h.family), "float", h.family))
        for l in m.lets:
            if l.family:
                scratch.append(Decl(Sym("let", l.name, _ty(l.type), family=l.family), _ty(l.type), l.family))
        for kind, name in self.order:
            body += self.hormone(self.hormones[name]) if kind == "hormone" else self.let(self.lets[name])
        body += self.transitions()
        for mem in m.memories:
            body += self.memory(mem)
        body += self.outputs()
        body.append(Comment("write back"))
        for h in m.hormones:
            body += self.store("hormone", h.name, Sym("hnew", h.name, family=h.family), h.family)
        for mem in m.memories:
            t = _ty(mem.type)
            new = Sym("mem1", mem.name, t)
            body.append(Set(Sym("stored", mem.name, "int" if t == "int" else "float", slot="memory"),
                            to_float(new) if t == "bool" else new))
        for s in L.F:
            if s.kind == "prevlet":
                t = _ty(s.dtype)
                body += self.store("prevlet", s.name, Sym("let", s.name, t, family=s.family), s.family)
        body.append(Set(Sym("stored", "state", "int", slot="state"), Sym("st1", type="int")))
        return Program(m, L, body, scratch, self.sites, self.values, self.state_ids, self.checked)

    def store(self, slot, name, value: Sym, family) -> list:
        def body(env, k):
            v = Sym(value.kind, value.name, value.type, k, family=value.family)
            return [Set(Sym("stored", name, value.type, k, slot=slot), to_float(v) if slot == "prevlet" else v)]
        return self.per_member(family, "w", body)


def lower(m: ir.Model, checked: bool = False) -> Program:
    """The tick of one robot as target-neutral statements."""
    return Lowering(m, checked).tick()


def params_program(m: ir.Model) -> tuple[list[tuple[int, list, Expr]], list]:
    """The parameter-only constants as (index, statements, expression): what a target that
    computes them itself (the C header's ``_update_params``) evaluates, in order."""
    lw = Lowering(m)
    lw.consts = {}
    out = []
    for k, e in enumerate(lw.layout.consts):
        s, x = lw.ex(e, Env())
        out.append((k, s, to_float(x)))
    return out, lw.sites


def constant(m: ir.Model, e) -> Expr:
    """A constant expression (an initial value) with parameters as symbols."""
    lw = Lowering(m)
    lw.consts = {}
    s, x = lw.ex(e, Env())
    assert not s, "initial values are literals and parameters"
    return x


def _nodes(e) -> list:
    """Every node of an expression (a Sym's index included; the nodes of ``expr_nodes``), as
    a list built with a stack: no generator per node, which the C generation of large models
    paid for every expression it read."""
    out, stack = [], [e]
    while stack:
        x = stack.pop()
        if x is None:
            continue
        out.append(x)
        if isinstance(x, Sym):
            stack.append(x.index)
        elif isinstance(x, Bin):
            stack += (x.a, x.b)
        elif isinstance(x, (Un, Cast)):
            stack.append(x.x)
        elif isinstance(x, Cond):
            stack += (x.c, x.a, x.b)
        elif isinstance(x, Call):
            stack += x.args
    return out


def _ops_in(e) -> int:
    """The operations, comparisons and calls in an expression (its Un, Bin, Cond, Call and Rand nodes)."""
    return sum(1 for x in _nodes(e) if isinstance(x, (Un, Bin, Cond, Call, Rand)))


def count_ops(prog: Program, sizes: dict[str, int]) -> dict[str, int]:
    """Arithmetic operations, comparisons and calls of one tick (loops over a family counted
    once per member), and those done once per received message."""
    out = {"per_tick": 0, "per_message": 0}

    def visit(stmts, times, key):
        for s in stmts:
            exprs = [getattr(s, a) for a in ("value", "cond") if getattr(s, a, None) is not None]
            for e in exprs:
                out[key] += times * _ops_in(e)
            if isinstance(s, DivGuard):
                out[key] += times
            if isinstance(s, If):
                visit(s.then, times, key)
                visit(s.other, times, key)
            elif isinstance(s, Loop):
                visit(s.body, times * sizes[s.family], key)
            elif isinstance(s, MsgLoop):
                visit(s.body, times, "per_message")
    visit(prog.body, 1, "per_tick")
    return out


def reads(stmts) -> set:
    """The symbols (without their index) that statements read."""
    out = set()

    def see(e):
        for n in _nodes(e):
            if isinstance(n, Sym):
                out.add((n.kind, n.name))
                if n.msg is not None:
                    out.add((n.msg.kind, n.msg.name))
    for s in walk(stmts):
        if isinstance(s, Set):
            see(s.value)
            if s.target.index is not None:
                see(s.target.index)
        elif isinstance(s, If):
            see(s.cond)
        elif isinstance(s, (DivGuard, Finite)):
            see(s.divisor if isinstance(s, DivGuard) else s.value)
    return out
