"""Reporters: swarm-level values a user declares, recorded at every sample and at the end.

A reporter is an aggregate over the swarm's active robots of a per-robot .endo expression::

    mean(sleep)                       # the swarm-mean of a hormone
    count(state == rest)              # robots in a state (also: in_state(rest))
    fraction(hunger > 100)            # the share of active robots for which a condition holds
    mean(speed_now)                   # a host input (declared by the model or not)
    max(food[grass]) - min(food[0])   # family members by name or number; + - * / between aggregates

Aggregates: ``mean``, ``sum``, ``min``, ``max``, ``median``, ``std`` (population) of a number
(a condition counts as 0 or 1), and ``count``, ``fraction`` of a condition. Outside the
aggregates a reporter may use numbers, ``+ - * /``, unary ``-`` and parentheses.

Inside an aggregate stands an ordinary .endo expression (parsed by the .endo parser, typed
here, evaluated by the reference interpreter :mod:`endocrine.backend.reference`) over the robot's
hormones, memories, stored derived values, parameters, the host inputs of the model's host
profile (declared by the model or not), the model's outputs, and ``state == NAME`` /
``state != NAME`` / ``in_state(NAME)``. A name is first the model's, then the host's.

The values are those at the end of the sample's tick: the sample labelled tick ``T`` holds the
hormones, state, inputs and outputs of tick ``T - 1`` (row ``T - 1`` of a trace). Nothing is
evaluated with Python's ``eval``.

How values leave the engine: when reporters are declared, the tick loop copies the per-robot
rows they need (and which robots are active) at every sample into an array of
``samples x rows x robots`` float64 (:func:`sim.engine.loop.snapshot`); with none declared
it copies nothing.
"""
from __future__ import annotations

import difflib
import math
import re

import numpy as np

from endocrine.lang import ir
from endocrine.lang.diagnostics import Span

AGGREGATES = ("mean", "sum", "min", "max", "median", "std", "count", "fraction")
#: the .endo builtins a reporter's per-robot expression may call (random ones excluded: a
#: reporter must not draw from the robots' streams)
FUNCTIONS = ("abs", "min", "max", "clamp", "sign", "exp", "log", "sqrt", "floor")
MAX_TEXT = 500
NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_PREFIX = "let reporter_value = "


class ReporterError(ValueError):
    """A reporter that cannot be recorded: the message names where it was declared."""


def _suggest(name: str, names) -> str:
    close = difflib.get_close_matches(name, list(names), n=1)
    return f"did you mean '{close[0]}'?" if close else ""


class _Ctx:
    """What names mean for one model in one simulation."""

    def __init__(self, sim):
        from endocrine.sim.host import INPUTS, offers
        ctl = sim.ctl
        self.sim, self.model, self.layout = sim, ctl.model, ctl.layout
        m = self.model
        offer = offers(m.host) if m.host else {"inputs": set(), "outputs": set()}
        self.slots = {(s.kind, s.name): s for s in self.layout.F + self.layout.I}
        self.hormones = {h.name: h for h in m.hormones}
        self.memories = {x.name: x for x in m.memories}
        self.lets = {x.name: x for x in m.lets}
        self.params = {p.name: p for p in m.params}
        self.states = [s.name for s in m.states]
        types = {v.name: v.type for v in INPUTS}
        sc = sim.scenario
        self.inputs = {}
        for name in sorted(offer["inputs"]):
            if name in ("floor", "in_area", "area_demand") and not sc.areas:
                continue
            if name == "demand" and sc.demand.target_items <= 0:
                continue
            t = types[name]
            self.inputs[name] = {"area": "index:area", "int": "float"}.get(t, t)
        self.outputs = {s.name: s.dtype for s in self.layout.O}
        self.host_outputs = set(offer["outputs"])
        self.members: dict[str, tuple[str, int]] = {}
        self.family_members: dict[str, list[str]] = {}
        for f in m.families:
            if f.members is not None:
                self.family_members[f.name] = list(f.members)
            elif f.name == "area":
                self.family_members[f.name] = [r.name for r in sc.areas]
        for fam, names in self.family_members.items():
            for k, nm in enumerate(names):
                self.members.setdefault(nm, (fam, k))

    def groups(self) -> list[tuple[str, list[str]]]:
        """The names a reporter can read, by kind."""
        stored_lets = [n for n in self.lets if ("prevlet", n) in self.slots]
        out = [("hormones", list(self.hormones)), ("memories", list(self.memories)), ("kept lets", stored_lets),
               ("inputs", list(self.inputs)), ("outputs", [n for n in self.outputs if n not in self.inputs]),
               ("parameters", list(self.params))]
        return [(k, v) for k, v in out if v]

    def names(self) -> list[str]:
        return [n for _, v in self.groups() for n in v] + ["state"]

    def listing(self) -> str:
        return "; ".join(f"{k}: {', '.join(v)}" for k, v in self.groups()) + \
            (f"; states (state == NAME): {', '.join(self.states)}" if self.states else "")


class Reporter:
    """One parsed and checked reporter: ``name``, ``text``, and its swarm-level tree (tuples
    of ("num", v), ("neg", x), ("bin", op, a, b), ("agg", fn, ir_expr))."""

    def __init__(self, name: str, text: str, where: str, tree, needs: set):
        self.name, self.text, self.where, self.tree, self.needs = name, text, where, tree, needs


class _Checker:
    def __init__(self, ctx: _Ctx, name: str, text: str, where: str):
        self.ctx, self.name, self.text, self.where = ctx, name, text, where
        self.needs: set = set()        # ("slot", kind, name) | ("input", name) | ("output", name) | ("state",)

    # -- errors --
    def fail(self, msg: str, node=None, hint: str = "") -> ReporterError:
        col = ""
        if node is not None and getattr(node, "span", None) is not None:
            col = f" (column {max(1, node.span.col - len(_PREFIX))})"
        return ReporterError(f"{self.where}: reporter '{self.name}' = \"{self.text}\"{col}: {msg}" +
                             (f"; {hint}" if hint else ""))

    def span(self, node) -> Span:
        s = node.span
        return Span(file=f"reporter {self.name}", line=1, col=max(1, s.col - len(_PREFIX)), end_line=1,
                    end_col=max(2, s.end_col - len(_PREFIX)))

    # -- the swarm level --
    def swarm(self, node):
        from endocrine.lang import syntax as S
        if isinstance(node, S.Num):
            return ("num", float(node.value))
        if isinstance(node, S.Unary) and node.op == "-":
            return ("neg", self.swarm(node.operand))
        if isinstance(node, S.Binary) and node.op in ("+", "-", "*", "/"):
            return ("bin", node.op, self.swarm(node.left), self.swarm(node.right))
        if isinstance(node, S.Call) and node.func in AGGREGATES:
            if len(node.args) != 1 or not isinstance(node.args[0], (S.Num, S.BoolLit, S.Name, S.Unary, S.Binary,
                                                                   S.IfElse, S.Index, S.Call)):
                raise self.fail(f"{node.func}(...) takes one per-robot expression", node,
                                f"e.g. {node.func}({'state == ' + self.ctx.states[0] if node.func in ('count', 'fraction') and self.ctx.states else 'X'})")
            e = self.robot(node.args[0])
            if node.func in ("count", "fraction") and e.type != "bool":
                raise self.fail(f"{node.func}(...) counts robots for which a condition holds; "
                                f"'{self._src(node.args[0])}' is a number", node.args[0],
                                f"compare it: {node.func}({self._src(node.args[0])} > 0), or use mean(...)")
            if e.type.startswith("index:"):
                raise self.fail(f"{node.func}(...) of a family member index has no meaning", node.args[0],
                                f"compare it with a member: {node.func}(... == NAME)")
            return ("agg", node.func, e)
        if isinstance(node, S.Name) or isinstance(node, S.Index):
            raise self.fail(f"'{self._src(node)}' is a value per robot; a reporter is one value for the swarm",
                            node, f"aggregate it: mean({self._src(node)}), or count(...)/fraction(...) of a condition "
                                  f"(aggregates: {', '.join(AGGREGATES)})")
        raise self.fail("a reporter is an aggregate over the robots, or numbers and + - * / of aggregates", node,
                        f"aggregates: {', '.join(AGGREGATES)}, e.g. mean(H) or count(state == S)")

    def _src(self, node) -> str:
        s = node.span
        lo, hi = s.col - 1 - len(_PREFIX), s.end_col - 1 - len(_PREFIX)
        return self.text[max(0, lo):max(0, hi)] if s.line == s.end_line else self.text

    # -- per robot --
    def robot(self, node):
        from endocrine.lang import syntax as S
        sp = self.span(node)
        if isinstance(node, S.Num):
            return ir.Num(value=float(node.value), span=sp)
        if isinstance(node, S.BoolLit):
            return ir.BoolConst(value=bool(node.value), span=sp)
        if isinstance(node, S.Name):
            return self.name_ref(node, sp)
        if isinstance(node, S.Index):
            return self.index_ref(node, sp)
        if isinstance(node, S.Unary):
            x = self.robot(node.operand)
            if node.op == "not":
                self.want(x, "bool", node.operand, "'not' takes a condition")
                return ir.Unary(op="not", operand=x, type="bool", span=sp)
            self.want(x, "float", node.operand, "'-' takes a number")
            return ir.Unary(op="neg", operand=x, type="float", span=sp)
        if isinstance(node, S.Binary):
            return self.binary(node, sp)
        if isinstance(node, S.IfElse):
            c = self.robot(node.cond)
            self.want(c, "bool", node.cond, "'if' takes a condition")
            a, b = self.robot(node.then), self.robot(node.other)
            if (a.type == "bool") != (b.type == "bool"):
                raise self.fail("the two branches of 'if' have different types (a condition and a number)", node)
            t = "bool" if a.type == "bool" else ("float" if a.type != b.type else a.type)
            return ir.IfElse(cond=c, then=a, other=b, type=t, span=sp)
        if isinstance(node, S.Call):
            return self.call(node, sp)
        raise self.fail(f"'{self._src(node)}' cannot stand in a reporter (fields, comprehensions and reductions "
                        "over messages or families are the model's)", node, "name a let in the model and report that")

    def want(self, e, t: str, node, msg: str):
        ok = (e.type == "bool") if t == "bool" else (e.type != "bool" and not e.type.startswith("index:"))
        if not ok:
            got = "a condition" if e.type == "bool" else ("a family member" if e.type.startswith("index:")
                                                         else "a number")
            raise self.fail(f"{msg}; '{self._src(node)}' is {got}", node)

    def binary(self, node, sp):
        from endocrine.lang import syntax as S
        op = node.op
        if op in ("==", "!=") and any(isinstance(x, S.Name) and x.id == "state" and x.id not in self.ctx.names()[:-1]
                                      for x in (node.left, node.right)):
            other = node.right if isinstance(node.left, S.Name) and node.left.id == "state" else node.left
            if not isinstance(other, S.Name) or other.id not in self.ctx.states:
                raise self.fail(f"'state' is compared with a state name; '{self._src(other)}' is not a state of "
                                f"model '{self.ctx.model.name}'", other,
                                (_suggest(getattr(other, "id", ""), self.ctx.states) + " " if
                                 isinstance(other, S.Name) and _suggest(other.id, self.ctx.states) else "") +
                                f"states: {', '.join(self.ctx.states)}")
            self.needs.add(("state",))
            e = ir.Call(func="in_state", state=other.id, type="bool", span=sp)
            return e if op == "==" else ir.Unary(op="not", operand=e, type="bool", span=sp)
        a, b = self.robot(node.left), self.robot(node.right)
        if op in ("and", "or"):
            self.want(a, "bool", node.left, f"'{op}' joins conditions")
            self.want(b, "bool", node.right, f"'{op}' joins conditions")
            return ir.Binary(op=op, left=a, right=b, type="bool", span=sp)
        if op in ("==", "!="):
            if a.type.startswith("index:") or b.type.startswith("index:"):
                if a.type != b.type:
                    raise self.fail(f"'{op}' compares a family member with something else", node)
            elif (a.type == "bool") != (b.type == "bool"):
                raise self.fail(f"'{op}' compares a condition with a number", node)
            return ir.Binary(op=op, left=a, right=b, type="bool", span=sp)
        self.want(a, "float", node.left, f"'{op}' takes numbers")
        self.want(b, "float", node.right, f"'{op}' takes numbers")
        return ir.Binary(op=op, left=a, right=b, type="bool" if op in ("<", "<=", ">", ">=") else "float", span=sp)

    def call(self, node, sp):
        from endocrine.lang import syntax as S
        f = node.func
        if f in AGGREGATES and f not in FUNCTIONS or (f in ("min", "max") and len(node.args) == 1):
            raise self.fail(f"aggregates do not nest: '{self._src(node)}' stands inside another aggregate", node,
                            "write the per-robot value inside one aggregate, e.g. mean(max(a, b))")
        if f == "in_state":
            arg = node.args[0] if len(node.args) == 1 else None
            if not isinstance(arg, S.Name) or arg.id not in self.ctx.states:
                raise self.fail(f"in_state(...) takes a state of model '{self.ctx.model.name}'", node,
                                f"states: {', '.join(self.ctx.states)}")
            self.needs.add(("state",))
            return ir.Call(func="in_state", state=arg.id, type="bool", span=sp)
        if f not in FUNCTIONS:
            raise self.fail(f"no function '{f}' in a reporter", node,
                            (_suggest(f, FUNCTIONS + AGGREGATES) + " " if _suggest(f, FUNCTIONS + AGGREGATES) else "")
                            + f"functions: {', '.join(FUNCTIONS)}, in_state; aggregates: {', '.join(AGGREGATES)}")
        arity = {"clamp": 3, "min": 2, "max": 2}.get(f, 1)
        if len(node.args) != arity or any(isinstance(a, (S.Keyword, S.Comprehension, S.Selection)) for a in node.args):
            raise self.fail(f"{f}(...) takes {arity} number{'s' if arity > 1 else ''}", node)
        args = [self.robot(a) for a in node.args]
        for a, n in zip(args, node.args):
            self.want(a, "float", n, f"{f}(...) takes numbers")
        return ir.Call(func=f, args=args, type="float", span=sp)

    def name_ref(self, node, sp):
        c, name = self.ctx, node.id
        if name in c.hormones:
            if c.hormones[name].family:
                raise self.fail(f"hormone '{name}' is one per member of family '{c.hormones[name].family}'", node,
                                f"pick a member: {name}[0] or {name}[{(c.family_members.get(c.hormones[name].family) or ['NAME'])[0]}]")
            self.needs.add(("slot", "hormone", name))
            return ir.Ref(target="hormone", name=name, prev=True, type="float", span=sp)
        if name in c.memories:
            self.needs.add(("slot", "memory", name))
            return ir.Ref(target="memory", name=name, type=c.memories[name].type, span=sp)
        if name in c.lets:
            if ("prevlet", name) not in c.slots or c.lets[name].family:
                raise self.fail(f"the derived value '{name}' is computed within a tick and not kept, so a reporter "
                                "cannot read it", node, "report the hormones, memories or inputs it is made of")
            self.needs.add(("slot", "prevlet", name))
            return ir.Ref(target="let", name=name, prev=True, type=c.lets[name].type, span=sp)
        if name in c.params:
            return ir.Ref(target="param", name=name, type=c.params[name].type, span=sp)
        if name in c.inputs:
            self.needs.add(("input", name))
            return ir.Ref(target="input", name=name, type=c.inputs[name], span=sp)
        if name in c.outputs:
            self.needs.add(("output", name))
            return ir.Ref(target="input", name="output:" + name, type=c.outputs[name], span=sp)
        if name in c.members:
            fam, k = c.members[name]
            return ir.Ref(target="member", name=name, value=k, type=f"index:{fam}", span=sp)
        if name == "state":
            raise self.fail("'state' is compared with a state name", node,
                            f"write state == {c.states[0] if c.states else 'NAME'} (or in_state(NAME))")
        if name in c.states:
            raise self.fail(f"'{name}' is a state; a robot is in it or not", node, f"write state == {name}")
        if name in c.host_outputs:
            raise self.fail(f"model '{c.model.name}' has no output '{name}'", node,
                            "a reporter reads the outputs the model declares")
        from endocrine.sim.host import INPUTS, OUTPUTS, offers
        if c.model.host and name in offers(c.model.host)["inputs"]:
            raise self.fail(f"host input '{name}' has no value in scenario '{c.sim.scenario.name}' (no foraging "
                            "areas or no item target)", node)
        other = next((v for v in INPUTS + OUTPUTS if v.name == name), None)
        if other is not None:
            kind = "an input" if other in INPUTS else "an output"
            raise self.fail(f"'{name}' is {kind} of the host{'s' if len(other.profiles) > 1 else ''} "
                            f"{', '.join(other.profiles)}, not of '{c.model.host}' (model '{c.model.name}')", node,
                            c.listing())
        hint = _suggest(name, c.names())
        raise self.fail(f"model '{c.model.name}' has no '{name}'", node, (hint + " " if hint else "") + c.listing())

    def index_ref(self, node, sp):
        from endocrine.lang import syntax as S
        c = self.ctx
        base = node.base
        if not isinstance(base, S.Name) or base.id not in c.hormones or not c.hormones[base.id].family:
            raise self.fail(f"'{self._src(base)}' is not a family hormone; only those take [member]", node)
        fam = c.hormones[base.id].family
        members = c.family_members.get(fam, [])
        size = len(members) or int(c.sim.families.get(fam, 0))
        ix = node.index
        if isinstance(ix, S.Num) and float(ix.value).is_integer() and 0 <= int(ix.value) < size:
            k = int(ix.value)
        elif isinstance(ix, S.Name) and ix.id in members:
            k = members.index(ix.id)
        else:
            raise self.fail(f"'{self._src(ix)}' is not a member of family '{fam}'", ix,
                            f"members: {', '.join(members) if members else f'0..{size - 1}'} (or their numbers "
                            f"0..{size - 1})")
        self.needs.add(("slot", "hormone", base.id))
        return ir.Ref(target="hormone", name=base.id, prev=True,
                      index=ir.Num(value=float(k), type=f"index:{fam}", span=sp), type="float", span=sp)


def parse_reporter(sim, name: str, text: str, where: str) -> Reporter:
    """Parse and check one reporter against the simulation's model and scenario."""
    from lark.exceptions import UnexpectedInput
    from endocrine.lang.lower import Lower, LowerError
    from endocrine.lang.parse import parser
    head = f"{where}: reporter '{name}'"
    if not isinstance(name, str) or not NAME_RE.match(name):
        raise ReporterError(f"{where}: reporter name {name!r} is not a name (letters, digits and _, not starting "
                            "with a digit)")
    if not isinstance(text, str):
        raise ReporterError(f"{head}: the expression is text, got {type(text).__name__}")
    if not text.strip():
        raise ReporterError(f"{head}: the expression is empty; e.g. mean(H) or count(state == S)")
    if len(text) > MAX_TEXT or "\n" in text or not text.isprintable():
        raise ReporterError(f"{head}: one printable line of at most {MAX_TEXT} characters, please")
    builtin = _builtin_names(sim)
    if name in builtin:
        raise ReporterError(f"{head}: the name is already a metric of every run; choose another name")
    try:
        tree = parser().parse(_PREFIX + text, start="item")
        decl = Lower(f"reporter {name}").transform(tree)
    except UnexpectedInput as e:
        col = max(1, getattr(e, "column", 1) - len(_PREFIX))
        got = getattr(getattr(e, "token", None), "value", None)
        raise ReporterError(f"{head} = \"{text}\": syntax error at column {col}" +
                            (f" (at '{got}')" if got else "") + "; a reporter is an aggregate such as "
                            "mean(H), count(state == S) or fraction(H > 5)") from None
    except (LowerError, RecursionError) as e:
        why = e.diag.message if isinstance(e, LowerError) else "nested too deeply"
        raise ReporterError(f"{head} = \"{text}\": {why}") from None
    except Exception as e:      # a Lark VisitError wrapping a LowerError
        inner = getattr(e, "orig_exc", None)
        if isinstance(inner, LowerError):
            raise ReporterError(f"{head} = \"{text}\": {inner.diag.message}") from None
        raise
    expr = getattr(decl, "expr", None)
    if expr is None:
        raise ReporterError(f"{head} = \"{text}\": not an expression")
    ck = _Checker(_Ctx(sim), name, text, where)
    try:
        swarm = ck.swarm(expr)
    except RecursionError:
        raise ReporterError(f"{head} = \"{text}\": nested too deeply") from None
    return Reporter(name, text, where, swarm, ck.needs)


def _builtin_names(sim) -> set:
    from endocrine.sim import engine as E
    from endocrine.sim.runner import JAM_FIGURES
    names = set(E.METRICS) | set(JAM_FIGURES) | {"stop_tick", "replicate", "seed", "condition", "robots", "tick",
                                                 "time", "seconds", "metric", "value"}
    return names


def _interpreter(model):
    """The reference interpreter for the model's names, evaluating a reporter's expressions: its
    parameters are read by name (the run's values), so the model's hoisted-constant lookup,
    which keys every node by its JSON, is skipped."""
    from endocrine.backend.reference import Reference

    class Interp(Reference):
        def ev(self, e, t, d, late=False):
            return getattr(self, "ev_" + e.kind)(e, t, d, late)
    return Interp(model)


class ReporterSet:
    """The reporters of a run, checked against its simulation; what the engine must copy at each
    sample (:attr:`sources`, the ``snap_src`` rows) and how the values are computed from it."""

    def __init__(self, sim, reporters: dict, where: dict | str = "reporters"):
        self.names: list[str] = []
        self.reporters: list[Reporter] = []
        for name, text in dict(reporters).items():
            w = where.get(name, "reporters") if isinstance(where, dict) else where
            self.reporters.append(parse_reporter(sim, name, text, w))
            self.names.append(name)
        ctl = sim.ctl
        L = ctl.layout
        st = ctl.init(1, seed=0, families=sim.families)
        self.off = np.asarray(st.off, dtype=np.int64)
        self.fam = np.asarray([st.families[f] for f in L.families], dtype=np.int64)
        self.nF, self.nI = st.F.shape[0], st.I.shape[0]
        needs = set().union(*(r.needs for r in self.reporters)) if self.reporters else set()
        slots = {(s.kind, s.name): s for s in L.F + L.I}
        from endocrine.sim.host import HOST_INPUTS
        src, self.fill = [], []      # fill: (target array "F"/"I"/"X", row) per source row
        self.inputs = {}
        for need in sorted(needs, key=str):
            if need[0] == "slot":
                s = slots[(need[1], need[2])]
                start = int(self.off[s.index])
                k = int(self.fam[L.families.index(s.family)]) if s.family else 1
                for j in range(k):
                    src.append((0 if s.array == "F" else 1, start + j))
                    self.fill.append((s.array, start + j))
            elif need[0] == "state":
                row = int(self.off[L.I[0].index])
                src.append((1, row))
                self.fill.append(("I", row))
            elif need[0] == "input":
                self.inputs[need[1]] = len(self.inputs)
                src.append((2, HOST_INPUTS.index(need[1])))
                self.fill.append(("X", self.inputs[need[1]]))
            else:
                o = next(s for s in L.O if s.name == need[1])
                self.inputs["output:" + need[1]] = len(self.inputs)
                src.append((3, o.index))
                self.fill.append(("X", self.inputs["output:" + need[1]]))
        src.append((4, 0))           # which robots are active
        self.sources = np.asarray(src, dtype=np.int64).reshape(-1, 2) if self.reporters else \
            np.zeros((0, 2), dtype=np.int64)
        self.ref = _interpreter(ctl.model)
        self.ref.inputs = dict(self.inputs)

    def __bool__(self) -> bool:
        return bool(self.reporters)

    def values(self, snap: np.ndarray, P: np.ndarray, ticks: np.ndarray) -> np.ndarray:
        """(samples, reporters): each reporter at each sample of ``snap`` (samples x rows x robots)."""
        from endocrine.backend.reference import Domain, Tick
        S, _, n = snap.shape
        out = np.full((S, len(self.reporters)), np.nan)
        F = np.zeros((self.nF, n))
        I = np.zeros((self.nI, n), dtype=np.int64)
        X = np.zeros((max(1, len(self.inputs)), n))
        for si in range(S):
            for q, (arr, row) in enumerate(self.fill):
                v = snap[si, q]
                if arr == "F":
                    F[row] = v
                elif arr == "I":
                    I[row] = v.astype(np.int64)
                else:
                    X[row] = v
            active = np.nonzero(snap[si, -1] != 0)[0]
            t = Tick(self.ref, n, int(ticks[si]) - 1 if si < len(ticks) else 0, P, F, I, X, None, self.off,
                     self.fam, None, None, None, None)
            d = Domain(active)
            for j, r in enumerate(self.reporters):
                with np.errstate(all="ignore"):
                    try:
                        out[si, j] = self._swarm(r.tree, t, d)
                    except ZeroDivisionError:
                        raise ReporterError(f"{r.where}: reporter '{r.name}' = \"{r.text}\": division by zero at "
                                            f"tick {int(ticks[si]) if si < len(ticks) else '?'}") from None
        return out

    def _swarm(self, node, t, d) -> float:
        kind = node[0]
        if kind == "num":
            return node[1]
        if kind == "neg":
            return -self._swarm(node[1], t, d)
        if kind == "bin":
            a, b = self._swarm(node[2], t, d), self._swarm(node[3], t, d)
            op = node[1]
            if op == "+":
                return a + b
            if op == "-":
                return a - b
            if op == "*":
                return a * b
            return a / b if b != 0 else (math.nan if a == 0 or math.isnan(a) else math.copysign(math.inf, a) *
                                         math.copysign(1.0, b))
        fn, e = node[1], node[2]
        if d.size == 0:
            return 0.0 if fn in ("count", "sum") else math.nan
        v = np.asarray(self.ref.ev(e, t, d), dtype=np.float64)
        if fn == "count":
            return float(np.count_nonzero(v))
        if fn == "fraction":
            return float(np.count_nonzero(v)) / d.size
        return float({"mean": np.mean, "sum": np.sum, "min": np.min, "max": np.max, "median": np.median,
                      "std": np.std}[fn](v))


def reporter_set(sim, reporters, where="reporters") -> ReporterSet | None:
    """A checked ReporterSet for ``reporters`` ({name: expression}), or None when there are none."""
    if not reporters:
        return None
    if not isinstance(reporters, dict):
        raise ReporterError(f"{where if isinstance(where, str) else 'reporters'}: a table of name = \"expression\", "
                            f"got {type(reporters).__name__}")
    return ReporterSet(sim, reporters, where)
