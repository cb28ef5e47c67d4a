"""Stage 3b: families, names and types: the merged modules -> ir.Model.

Loading and merging imported modules (the composition rules) is :mod:`endocrine.lang.loader`.

Reference timing (the synchronous rule of the spec): inside a hormone's update a hormone name
reads the previous tick's value; everywhere else it reads this tick's updated value. A
derived value (``let``) is always this tick's. A memory reads its value at the start of the
tick, except in outputs and emits, which run last and see the memory's new value.
``prev(x)`` reads the previous tick's value explicitly.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from endocrine.lang import ir
from endocrine.lang import syntax as S
from endocrine.lang.builtins import BUILTINS, HELPERS, PURE
from endocrine.lang.diagnostics import Diagnostic, Span, did_you_mean
from endocrine.lang.loader import Def, Merged

REDUCERS = {"sum", "count", "min", "max", "any", "all", "argmax", "argmin"}
FUNCTIONS = sorted(REDUCERS | set(BUILTINS) | {"prev"})
MESSAGE_META = {"distance", "bearing"}
BASIC_TYPES = {"bool": "bool", "int": "float", "float": "float"}


# ---- name resolution and typing ----------------------------------------------------------
ERROR = "error"


def _num_like(t: str) -> bool:
    return t in ("float", "bool", ERROR)


@dataclass
class Ctx:
    owner: str                     # param range init hormone let memory guard emit output
    loops: dict[str, str] = field(default_factory=dict)    # var -> family name, or "@msg"
    in_received: bool = False


class Resolver:
    def __init__(self, merged: Merged, diags: list[Diagnostic]):
        self.m = merged
        self.diags = diags
        self.let_ir: dict[str, ir.Let] = {}
        self.let_busy: set[str] = set()
        self.emit_done: dict[str, ir.Emit] = {}
        self.emit_busy: set[str] = set()
        self.random_site = 0

    def err(self, code, msg, span, **kw):
        self.diags.append(Diagnostic.make(code, msg, span, **kw))

    # -- lookups --
    def family_of(self, name: str) -> str | None:
        d = self.m.names.get(name)
        if d and d.kind in ("hormone", "let") and d.decl.index:
            return d.decl.index.family
        return None

    def type_name(self, name: str, span: Span) -> str:
        if name in BASIC_TYPES:
            return BASIC_TYPES[name]
        d = self.m.names.get(name)
        if d and d.kind == "family":
            return f"index:{name}"
        fams = [n for n, d in self.m.names.items() if d.kind == "family"]
        self.err("E104", f"unknown type '{name}'", span,
                 hint=did_you_mean(name, list(BASIC_TYPES) + fams) or
                 "types are bool, int, float, or the name of a family")
        return ERROR

    def check_family(self, fi: S.FamilyIndex | None) -> str | None:
        if fi is None:
            return None
        d = self.m.names.get(fi.family)
        if not d or d.kind != "family":
            fams = [n for n, dd in self.m.names.items() if dd.kind == "family"]
            self.err("E107", f"undefined family '{fi.family}'", fi.family_span,
                     hint=did_you_mean(fi.family, fams) or "declare it: family NAME from host")
            return None
        return fi.family

    # -- the model --
    def model(self) -> ir.Model:
        m = self.m
        mod = m.module
        fams, params, inputs, hormones, lets, memories, emits, outputs = [], [], [], [], [], [], [], []
        for name, d in m.names.items():
            if d.kind == "family":
                fams.append(ir.Family(span=d.decl.span, name=name,
                                      members=list(d.decl.members) if d.decl.members is not None else None,
                                      doc=d.decl.doc))
                if d.decl.members is not None and len(set(d.decl.members)) != len(d.decl.members):
                    self.err("E101", f"family '{name}' lists a member twice", d.decl.span)
        for name, d in m.names.items():
            if d.kind == "param":
                params.append(self.param(d.decl))
            elif d.kind == "input":
                inputs.append(self.input(d.decl))
        self.param_cycles(params)
        self.resolve_lets_in_order()
        for name, d in m.names.items():
            if d.kind == "hormone":
                hormones.append(self.hormone(d.decl))
            elif d.kind == "let":
                lets.append(self.let(name))
            elif d.kind == "memory":
                memories.append(self.memory(d.decl))
        for name in m.emits:
            emits.append(self.emit_ir(name))
        for name, d in m.outputs.items():
            o = d.decl
            e = self.expr(o.expr, Ctx("output"))
            self.scalar(e, o.expr.span)
            outputs.append(ir.Output(span=o.name_span, name=o.name, expr=e, type=e.type, doc=o.doc))
        states = [ir.State(span=d.decl.name_span, name=n, behaviour=d.decl.behaviour, doc=d.decl.doc)
                  for n, d in m.states.items()]
        initial = None
        if m.initial is not None:
            initial = m.initial.decl.state
            if initial not in m.states:
                self.undefined_state(initial, m.initial.decl.name_span)
        elif m.states:
            first = next(iter(m.states.values()))
            self.err("E506", "the model has states but no initial state", first.decl.span,
                     hint=f"add: initial {first.name}")
        transitions = []
        for (src, dst), d in m.transitions.items():
            t = d.decl
            for s, sp in ((src, t.src_span), (dst, t.dst_span)):
                if s not in m.states:
                    self.undefined_state(s, sp)
            g = self.expr(t.guard, Ctx("guard"))
            self.boolean(g, t.guard.span, "a transition guard")
            transitions.append(ir.Transition(span=t.span, src=src, dst=dst, guard=g))
        # entry actions become memory clauses, ahead of the memory's own clauses
        entry_clauses: dict[str, list[ir.Clause]] = {}
        for (state, name), d in m.entries.items():
            block, a = d.owner, d.decl
            if state not in m.states:
                self.undefined_state(state, block.state_span)
            target = m.names.get(name)
            if target is None:
                self.undefined(name, a.name_span, Ctx("memory"))
                continue
            if target.kind != "memory":
                self.err("E109", f"'{name}' is a {_kind_word(target.kind)}; only memories can be assigned "
                         "on entering a state", a.name_span,
                         hint=f"declare it as: memory {name}: float = 0")
                continue
            e = self.expr(a.expr, Ctx("memory"))
            self.assignable(e, self.memory_type(target.decl), a.expr.span)
            entry_clauses.setdefault(name, []).append(
                ir.Clause(span=a.span, trigger="enter", state=state, expr=e))
        memories = [mem.model_copy(update={"clauses": entry_clauses.get(mem.name, []) + list(mem.clauses)})
                    for mem in memories]
        return ir.Model(span=mod.name_span, name=mod.name, doc=mod.doc, host=m.host, host_span=m.host_span,
                        tick_s=m.tick.seconds if m.tick is not None else None,
                        files=list(m.files),
                        families=fams, params=params, inputs=inputs, hormones=hormones, lets=lets,
                        memories=memories, emits=emits, outputs=outputs, states=states, initial=initial,
                        transitions=transitions)

    def undefined_state(self, name: str, span: Span):
        self.err("E106", f"undefined state '{name}'", span,
                 hint=did_you_mean(name, self.m.states) or
                 ("declare it in the states { ... } block" if self.m.states else "declare states { NAME: BEHAVIOUR }"))

    # -- declarations --
    def param(self, p: S.ParamDecl) -> ir.Param:
        c = Ctx("param")
        d = self.expr(p.default, c)
        self.scalar(d, p.default.span)
        lo = hi = None
        if p.range:
            lo, hi = self.expr(p.range.lo, c), self.expr(p.range.hi, c)
        t = "bool" if d.type == "bool" else "float"
        if t == "bool" and p.range:
            self.err("E109", "a range makes no sense on a true/false parameter", p.range.span, hint="remove it")
        return ir.Param(span=p.name_span, name=p.name, default=d, lo=lo, hi=hi, doc=p.doc, type=t)

    def param_cycles(self, params: list[ir.Param]) -> None:
        """E510 for a parameter whose default needs its own value (``param p = p``, or
        ``param a = b`` with ``param b = a``): it has no value to start from."""
        uses = {p.name: [n for n in ir.walk(p.default) if isinstance(n, ir.Ref) and n.target == "param"]
                for p in params}
        by_name = {p.name: p for p in params}
        done: set[str] = set()
        for start in by_name:
            if start in done:
                continue
            # iterative depth-first search; 'path' is the chain of parameters being followed
            path, on_path, stack = [], set(), [(start, iter(uses[start]))]
            path.append(start)
            on_path.add(start)
            while stack:
                name, it = stack[-1]
                ref = next(it, None)
                if ref is None:
                    stack.pop()
                    path.pop()
                    on_path.discard(name)
                    done.add(name)
                    continue
                nxt = ref.name
                if nxt in on_path:
                    cyc = path[path.index(nxt):] + [nxt]
                    msg = (f"parameter '{nxt}' is defined in terms of itself" if len(cyc) == 2 else
                           "parameters defined in terms of each other: " + " -> ".join(cyc))
                    self.err("E510", msg, ref.span, hint="give one of them a number as its default")
                    done.update(on_path)
                    continue
                if nxt in done or nxt not in by_name:
                    continue
                stack.append((nxt, iter(uses[nxt])))
                path.append(nxt)
                on_path.add(nxt)

    def input(self, i: S.InputDecl) -> ir.Input:
        t = self.type_name(i.type, i.type_span)
        lo = hi = None
        if i.range:
            lo, hi = self.const(i.range.lo), self.const(i.range.hi)
            if t == "bool" or t.startswith("index:"):
                self.err("E109", f"a range makes no sense on a {i.type} input", i.range.span,
                         hint="remove the range")
            elif lo is not None and hi is not None and lo > hi:
                self.err("E505", f"range {lo:g}..{hi:g} is empty", i.range.span, hint="write LOW..HIGH")
        return ir.Input(span=i.name_span, name=i.name, type=t, lo=lo, hi=hi, doc=i.doc, whole=i.type == "int")

    def const(self, e: S.Expr) -> float | None:
        """A range bound of an input: a literal number only."""
        if isinstance(e, S.Num):
            return e.value
        self.err("E507", "an input range needs literal numbers", e.span, hint="write e.g. 0..500")
        return None

    def hormone(self, h: S.HormoneDecl) -> ir.Hormone:
        fam = self.check_family(h.index)
        loops = {h.index.var: fam or ERROR} if h.index else {}
        if h.index and h.index.var in self.m.names:
            self.err("E101", f"index variable '{h.index.var}' hides the definition of the same name",
                     h.index.span, hint="choose another letter")
        rc = Ctx("range", dict(loops))
        lo, hi = self.expr(h.range.lo, rc), self.expr(h.range.hi, rc)
        seen: dict[str, S.HormoneClause] = {}
        base = decay = init = None
        terms = []
        for cl in h.clauses:
            if cl.kind in ("base", "decay", "init"):
                if cl.kind in seen:
                    self.err("E101", f"hormone '{h.name}' has two '{cl.kind}' clauses", cl.span,
                             notes=[f"first at {seen[cl.kind].span}"])
                    continue
                seen[cl.kind] = cl
                if cl.unit is not None:
                    decay = self.decay_over(h, cl, loops)
                    continue
                e = self.expr(cl.expr, Ctx("init" if cl.kind == "init" else "hormone", dict(loops)))
                self.scalar(e, cl.expr.span)
                if cl.kind == "base":
                    base = e
                elif cl.kind == "decay":
                    decay = e
                else:
                    init = e
            else:
                e = self.expr(cl.expr, Ctx("hormone", dict(loops)))
                self.scalar(e, cl.expr.span)
                cond = None
                if cl.cond:
                    word, c = cl.cond
                    cond = self.expr(c, Ctx("hormone", dict(loops)))
                    self.boolean(cond, c.span, f"a '{word}' condition")
                    if word == "unless":
                        cond = ir.Unary(span=c.span, op="not", operand=cond, type="bool")
                terms.append(ir.Term(span=cl.span, sign=1 if cl.kind == "stimulus" else -1, expr=e, cond=cond))
        if decay is None:
            self.err("E504", f"hormone '{h.name}' has no 'decay' clause", h.name_span,
                     hint="add e.g. 'decay 0.999' or 'decay relevance(100, sat=250)'")
            decay = ir.Num(span=h.name_span, value=1.0)
        return ir.Hormone(span=h.name_span, name=h.name, family=fam, var=h.index.var if h.index else None,
                          lo=lo, hi=hi, base=base, decay=decay, init=init, terms=terms, doc=h.doc)

    def decay_over(self, h: S.HormoneDecl, cl: S.HormoneClause, loops: dict) -> ir.Node:
        """``decay over D s`` / ``decay over N ticks``: the decay whose relevance window is that
        long, from the hormone's upper bound to 1 (Eq. 3.4): exactly ``relevance(N, sat=HI)``, with
        N = D / tick for seconds (a literal D is divided exactly: 60 s / 0.1 s is 600)."""
        n_expr = cl.expr
        if cl.unit == "s":
            tick = self.m.tick
            if tick is None:
                self.err("E513", f"the decay of '{h.name}' is written in seconds, but the model does not say "
                         "how long a tick is", cl.unit_span or cl.span,
                         hint="declare it once in the model, e.g. 'tick 0.1 s' (the simulator's tick), "
                              "or write the duration in ticks: 'decay over 600 ticks'")
                return ir.Num(span=cl.span, value=1.0)
            if isinstance(n_expr, S.Num):
                from decimal import Decimal, InvalidOperation
                try:
                    q = Decimal(n_expr.text) / Decimal(tick.text)
                    text = format(q.normalize(), "f")
                    n_expr = S.Num(float(q), text, n_expr.span)
                except (InvalidOperation, ValueError, ArithmeticError):
                    n_expr = S.Num(n_expr.value / tick.seconds, repr(n_expr.value / tick.seconds), n_expr.span)
            else:
                n_expr = S.Binary("/", n_expr, S.Num(tick.seconds, tick.text, cl.span), n_expr.span)
        call = S.Call("relevance", cl.span, (n_expr, S.Keyword("sat", h.range.hi, cl.span)), cl.span)
        e = self.expr(call, Ctx("hormone", dict(loops)))
        self.scalar(e, cl.expr.span)
        return e

    def resolve_lets_in_order(self) -> None:
        """Resolve every derived value after the derived values it names (an iterative
        post-order), so that resolving one never recurses down a long chain of lets."""
        lets = {n: d.decl for n, d in self.m.names.items() if d.kind == "let"}
        deps = {n: [x for x in _names_in(decl.expr) if x in lets] for n, decl in lets.items()}
        seen: set[str] = set()
        for start in lets:
            stack = [(start, False)]
            while stack:
                n, done = stack.pop()
                if done:
                    self.let(n)
                    continue
                if n in seen:
                    continue
                seen.add(n)
                stack.append((n, True))
                stack.extend((x, False) for x in deps[n] if x not in seen)

    def let(self, name: str) -> ir.Let:
        if name in self.let_ir:
            return self.let_ir[name]
        l: S.LetDecl = self.m.names[name].decl
        if name in self.let_busy:   # a cycle through lets; the graph check reports it
            return ir.Let(span=l.name_span, name=name, expr=ir.Num(span=l.span, value=0), type=ERROR)
        self.let_busy.add(name)
        fam = self.check_family(l.index)
        loops = {l.index.var: fam or ERROR} if l.index else {}
        e = self.expr(l.expr, Ctx("let", loops))
        self.scalar(e, l.expr.span)
        self.let_busy.discard(name)
        out = ir.Let(span=l.name_span, name=name, family=fam, var=l.index.var if l.index else None,
                     expr=e, type=e.type, doc=l.doc)
        self.let_ir[name] = out
        return out

    def memory_type(self, mdecl: S.MemoryDecl) -> str:
        return self.type_name(mdecl.type, mdecl.type_span) if mdecl.type in BASIC_TYPES or \
            (mdecl.type in self.m.names and self.m.names[mdecl.type].kind == "family") else ERROR

    def memory(self, md: S.MemoryDecl) -> ir.Memory:
        t = self.type_name(md.type, md.type_span)
        init = self.expr(md.init, Ctx("init"))
        if t.startswith("index:") and isinstance(init, ir.Num):
            # a literal k starts an index memory at the family's k-th member (0 = the first)
            if init.value != int(init.value) or init.value < 0:
                self.err("E203", f"an initial member of '{t[6:]}' is a whole number 0, 1, ...", md.init.span)
            init = ir.Num(span=init.span, value=init.value, type=t)
        self.assignable(init, t, md.init.span)
        clauses = []
        for c in md.clauses:
            e = self.expr(c.expr, Ctx("memory"))
            self.assignable(e, t, c.expr.span)
            cond = None
            if c.kind == "enter":
                if c.state not in self.m.states:
                    self.undefined_state(c.state, c.state_span)
            elif c.kind == "when":
                cond = self.expr(c.cond, Ctx("memory"))
                self.boolean(cond, c.cond.span, "an 'on' condition")
            clauses.append(ir.Clause(span=c.span, trigger=c.kind, state=c.state, cond=cond, expr=e))
        return ir.Memory(span=md.name_span, name=md.name, type=t, init=init, clauses=clauses, doc=md.doc)

    def emit_ir(self, name: str) -> ir.Emit:
        """Resolve an emit on first use (readers of m.NAME need its family and type)."""
        if name in self.emit_done:
            return self.emit_done[name]
        em: S.EmitDecl = self.m.emits[name].decl
        if name in self.emit_busy:
            return ir.Emit(span=em.name_span, name=name, expr=ir.Num(span=em.span, value=0), type=ERROR)
        self.emit_busy.add(name)
        try:
            out = self.emit(em)
        finally:
            self.emit_busy.discard(name)
        self.emit_done[name] = out
        return out

    def emit(self, em: S.EmitDecl) -> ir.Emit:
        if em.name in MESSAGE_META:
            self.err("E102", f"'{em.name}' is reserved: every message carries the sender's {em.name}",
                     em.name_span, hint="choose another field name")
        fam = self.check_family(em.index)
        if em.expr is None:
            d = self.m.names.get(em.name)
            if d is None:
                self.undefined(em.name, em.name_span, Ctx("emit"),
                               extra="'emit NAME' without '= EXPR' sends the value called NAME")
                return ir.Emit(span=em.name_span, name=em.name, expr=ir.Num(span=em.span, value=0), type=ERROR)
            fam = self.family_of(em.name)
            var = "_k" if fam else None
            idx = ir.Ref(span=em.name_span, target="loopvar", name=var, type=f"index:{fam}") if fam else None
            node = S.Name(em.name, em.name_span)
            loops = {var: fam} if fam else {}
            e = self.name_ref(node, Ctx("emit", loops), index=idx)
            return ir.Emit(span=em.name_span, name=em.name, family=fam, var=var, expr=e, type=e.type)
        loops = {em.index.var: fam or ERROR} if em.index else {}
        e = self.expr(em.expr, Ctx("emit", loops))
        return ir.Emit(span=em.name_span, name=em.name, family=fam, var=em.index.var if em.index else None,
                       expr=e, type=e.type)

    # -- type helpers --
    def boolean(self, e: ir.Node, span: Span, what: str):
        if e.type not in ("bool", ERROR):
            self.err("E201", f"{what} must be true or false, but this is a {_type_word(e.type)}", span,
                     hint="compare it, e.g. 'x > 0'")

    def numeric(self, e: ir.Node, span: Span, what: str = "this operand"):
        if not _num_like(e.type):
            self.err("E202", f"{what} must be a number, but this is {_type_word(e.type)}", span,
                     hint="family members can only be compared with '==' and '!='")

    def scalar(self, e: ir.Node, span: Span):
        pass  # family-valued names without an index are refused where they are named

    def assignable(self, e: ir.Node, t: str, span: Span):
        if ERROR in (e.type, t):
            return
        if t.startswith("index:") or e.type.startswith("index:"):
            if e.type != t:
                self.err("E203", f"expected {_type_word(t)}, got {_type_word(e.type)}", span)
        elif t == "bool" and e.type != "bool":
            self.err("E201", f"expected true or false, got {_type_word(e.type)}", span)

    # -- expressions --
    def expr(self, e: S.Expr, c: Ctx) -> ir.Node:
        meth = getattr(self, "x_" + type(e).__name__, None)
        if meth is None:
            self.err("E109", "this cannot be used as a value here", e.span)
            return ir.Num(span=e.span, value=0, type=ERROR)
        return meth(e, c)

    def x_Num(self, e: S.Num, c):
        return ir.Num(span=e.span, value=e.value)

    def x_BoolLit(self, e: S.BoolLit, c):
        return ir.BoolConst(span=e.span, value=e.value)

    def x_Name(self, e: S.Name, c):
        return self.name_ref(e, c)

    def undefined(self, name: str, span: Span, c: Ctx, extra: str | None = None):
        cands = list(self.m.names) + list(c.loops)
        hint = did_you_mean(name, cands)
        if hint is None and name in self.m.states:
            hint = f"'{name}' is a state; test it with in_state({name})"
        if hint is None and name in ("received",):
            hint = "use 'received' inside a reduction, e.g. count(m in received)"
        self.err("E104", f"undefined name '{name}'", span, hint=hint or extra)

    def name_ref(self, e: S.Name, c: Ctx, index: ir.Node | None = None, prev: bool = False,
                 allow_family: bool = False) -> ir.Node:
        name = e.id
        if name in c.loops:
            fam = c.loops[name]
            if fam == "@msg":
                self.err("E109", f"'{name}' is a message; read one of its fields, e.g. {name}.distance",
                         e.span)
                return ir.Num(span=e.span, value=0, type=ERROR)
            return ir.Ref(span=e.span, target="loopvar", name=name, type=f"index:{fam}" if fam != ERROR else ERROR)
        d = self.m.names.get(name)
        if d is None:
            # a member of a declared family?
            for fname, fd in self.m.names.items():
                if fd.kind == "family" and fd.decl.members and name in fd.decl.members:
                    return ir.Ref(span=e.span, target="member", name=name, value=fd.decl.members.index(name),
                                  type=f"index:{fname}")
            self.undefined(name, e.span, c)
            return ir.Num(span=e.span, value=0, type=ERROR)
        if d.kind == "family":
            self.err("E109", f"'{name}' is a family, not a value", e.span,
                     hint=f"reduce over it, e.g. max(x[a] for a in {name}), or use random_index({name})")
            return ir.Num(span=e.span, value=0, type=ERROR)
        if c.owner in ("param", "range", "init") and d.kind != "param":
            what = {"param": "a parameter's default", "range": "a range", "init": "an initial value"}[c.owner]
            self.err("E507", f"{what} must be a constant, but '{name}' is a {_kind_word(d.kind)}", e.span,
                     hint="use numbers and parameters only")
            return ir.Num(span=e.span, value=0, type=ERROR)
        if d.kind == "param":
            t = "bool" if isinstance(d.decl.default, S.BoolLit) else "float"
            return ir.Ref(span=e.span, target="param", name=name, type=t)
        if d.kind == "input":
            t = BASIC_TYPES.get(d.decl.type) or (f"index:{d.decl.type}" if d.decl.type in self.m.names else ERROR)
            return ir.Ref(span=e.span, target="input", name=name, type=t)
        fam = self.family_of(name)
        if fam and index is None and not allow_family:
            self.err("E204", f"'{name}' has one value per member of family '{fam}'; say which", e.span,
                     hint=f"index it, e.g. {name}[a], or reduce it, e.g. max({name})")
            return self.failed_ref(d, e.span)
        if d.kind == "hormone":
            timing = prev or c.owner == "hormone"
            return ir.Ref(span=e.span, target="hormone", name=name, prev=timing, index=index, type="float")
        if d.kind == "let":
            t = self.let(name).type
            return ir.Ref(span=e.span, target="let", name=name, prev=prev, index=index, type=t)
        if d.kind == "memory":
            t = self.memory_type(d.decl)
            timing = prev or c.owner not in ("output", "emit")
            return ir.Ref(span=e.span, target="memory", name=name, prev=timing, type=t)
        self.err("E109", f"'{name}' cannot be read here", e.span)
        return ir.Num(span=e.span, value=0, type=ERROR)

    def failed_ref(self, d: Def, span: Span) -> ir.Node:
        """A reference that was reported as an error: typed 'error' (so nothing cascades),
        but still naming what it reads, so that no 'nothing reads it' warning follows."""
        if d.kind in ("param", "input", "hormone", "let", "memory"):
            return ir.Ref(span=span, target=d.kind, name=d.name, type=ERROR)
        return ir.Num(span=span, value=0, type=ERROR)

    def x_Unary(self, e: S.Unary, c):
        x = self.expr(e.operand, c)
        if e.op == "not":
            self.boolean(x, e.operand.span, "the operand of 'not'")
            return ir.Unary(span=e.span, op="not", operand=x, type="bool")
        self.numeric(x, e.operand.span)
        if isinstance(x, ir.Num):
            return ir.Num(span=e.span, value=-x.value)
        return ir.Unary(span=e.span, op="neg", operand=x, type="float" if x.type != ERROR else ERROR)

    def x_Binary(self, e: S.Binary, c):
        l, r = self.expr(e.left, c), self.expr(e.right, c)
        op = e.op
        err = ERROR in (l.type, r.type)
        if op in ("and", "or"):
            self.boolean(l, e.left.span, f"the left side of '{op}'")
            self.boolean(r, e.right.span, f"the right side of '{op}'")
            t = "bool"
        elif op in ("==", "!="):
            li, ri = l.type.startswith("index:"), r.type.startswith("index:")
            if not err and (li or ri) and l.type != r.type:
                self.err("E206", f"cannot compare {_type_word(l.type)} with {_type_word(r.type)}", e.span,
                         hint="compare members of the same family")
            t = "bool"
        elif op in ("<", "<=", ">", ">="):
            self.numeric(l, e.left.span)
            self.numeric(r, e.right.span)
            t = "bool"
        else:
            self.numeric(l, e.left.span)
            self.numeric(r, e.right.span)
            t = "float"
        if err:
            t = ERROR if op not in ("and", "or", "<", "<=", ">", ">=", "==", "!=") else t
        return ir.Binary(span=e.span, op=op, left=l, right=r, type=t)

    def x_IfElse(self, e: S.IfElse, c):
        cond = self.expr(e.cond, c)
        self.boolean(cond, e.cond.span, "the condition of 'if'")
        a, b = self.expr(e.then, c), self.expr(e.other, c)
        if ERROR in (a.type, b.type):
            t = ERROR
        elif a.type == b.type:
            t = a.type
        elif _num_like(a.type) and _num_like(b.type):
            t = "float"
        else:
            self.err("E206", f"the branches of 'if' differ: {_type_word(a.type)} and {_type_word(b.type)}",
                     e.span)
            t = ERROR
        return ir.IfElse(span=e.span, cond=cond, then=a, other=b, type=t)

    def x_Index(self, e: S.Index, c):
        idx = self.expr(e.index, c)
        base = e.base
        if isinstance(base, S.Name):
            fam = self.family_of(base.id)
            if fam is None and base.id not in c.loops and base.id in self.m.names:
                self.err("E205", f"'{base.id}' is not a family; it has no members to index", e.span,
                         hint="remove the [ ]")
                return self.failed_ref(self.m.names[base.id], e.span)
            if fam:
                self.check_index(idx, fam, e.index.span)
            return self.name_ref(base, c, index=idx)
        if isinstance(base, S.Attr):
            return self.field(base, c, index=idx, index_span=e.index.span)
        self.err("E205", "only a family's hormones, derived values and message fields can be indexed", e.span)
        return ir.Num(span=e.span, value=0, type=ERROR)

    def check_index(self, idx: ir.Node, fam: str, span: Span):
        if idx.type == ERROR:
            return
        if idx.type != f"index:{fam}":
            self.err("E203", f"index must be a member of family '{fam}', but this is {_type_word(idx.type)}",
                     span, hint=f"use a variable over {fam} (for a in {fam}) or a memory of type {fam}")

    def x_Attr(self, e: S.Attr, c):
        return self.field(e, c)

    def field(self, e: S.Attr, c: Ctx, index: ir.Node | None = None, index_span: Span | None = None):
        if not isinstance(e.base, S.Name) or c.loops.get(e.base.id) != "@msg":
            self.err("E109", "'.' reads a field of a received message, inside a reduction over 'received'",
                     e.span, hint="e.g. count(m in received where m.distance < 50)")
            return ir.Num(span=e.span, value=0, type=ERROR)
        var, name = e.base.id, e.name
        if name in MESSAGE_META:
            if index is not None:
                self.err("E205", f"'{name}' has no members to index", e.span)
            return ir.Field_(span=e.span, var=var, name=name, type="float")
        if name not in self.m.emits:
            self.err("E108", f"messages have no field '{name}'", e.name_span,
                     hint=did_you_mean(name, list(self.m.emits) + sorted(MESSAGE_META)) or
                     f"fields are what the model emits ({', '.join(sorted(self.m.emits)) or 'none'}) "
                     "and distance, bearing")
            return ir.Num(span=e.span, value=0, type=ERROR)
        em = self.emit_ir(name)
        fam, t = em.family, em.type
        if fam and index is None:
            self.err("E204", f"message field '{name}' has one value per member of family '{fam}'; say which",
                     e.span, hint=f"index it, e.g. {e.base.id}.{name}[a]")
            return ir.Num(span=e.span, value=0, type=ERROR)
        if not fam and index is not None:
            self.err("E205", f"message field '{name}' is not a family; it has no members to index", e.span)
            return ir.Num(span=e.span, value=0, type=ERROR)
        if fam and index is not None:
            self.check_index(index, fam, index_span or e.span)
        return ir.Field_(span=e.span, var=var, name=name, index=index, type=t)

    # -- calls and reductions --
    def x_Call(self, e: S.Call, c: Ctx):
        f = e.func
        if c.owner in ("param", "range", "init") and f not in PURE:
            self.err("E507", f"'{f}(...)' is not a constant", e.span, hint="use numbers and parameters only")
            return ir.Num(span=e.span, value=0, type=ERROR)
        special = [a for a in e.args if isinstance(a, (S.Comprehension, S.Selection))]
        if f in REDUCERS and (special or (len(e.args) == 1 and f != "count")):
            return self.reduction(e, c)
        if special:
            self.err("E105", f"'{f}' does not take a 'for ... in ...' argument", special[0].span,
                     hint="reductions are " + ", ".join(sorted(REDUCERS)))
            return ir.Num(span=e.span, value=0, type=ERROR)
        if f == "prev":
            return self.prev_call(e, c)
        if f == "in_state":
            if len(e.args) != 1 or not isinstance(e.args[0], S.Name):
                self.err("E105", "in_state takes one state name", e.span, hint="e.g. in_state(search)")
                return ir.Num(span=e.span, value=0, type=ERROR)
            st = e.args[0].id
            if st not in self.m.states:
                self.undefined_state(st, e.args[0].span)
            return ir.Call(span=e.span, func="in_state", state=st, type="bool")
        if f == "random_index":
            if len(e.args) != 1 or not isinstance(e.args[0], S.Name) or \
                    self.m.names.get(e.args[0].id, Def("", "", None, "")).kind != "family":
                self.err("E105", "random_index takes one family name", e.span, hint="e.g. random_index(area)")
                return ir.Num(span=e.span, value=0, type=ERROR)
            self.random_site += 1
            fam = e.args[0].id
            return ir.Call(span=e.span, func="random_index", family=fam, site=self.random_site,
                           type=f"index:{fam}")
        if f == "random":
            if e.args:
                self.err("E105", "random() takes no arguments; it is uniform on [0, 1)", e.span)
            self.random_site += 1
            return ir.Call(span=e.span, func="random", site=self.random_site, type="float")
        kws = [a for a in e.args if isinstance(a, S.Keyword)]
        pos = [a for a in e.args if not isinstance(a, S.Keyword)]
        if f in HELPERS:
            names, defaults = HELPERS[f]
            slots: dict[str, ir.Node] = {}
            if len(pos) > len(names):
                self.err("E105", f"{f} takes at most {len(names)} arguments ({', '.join(names)})", e.span)
                return ir.Num(span=e.span, value=0, type=ERROR)
            for n, a in zip(names, pos):
                slots[n] = self.expr(a, c)
            for k in kws:
                if k.name not in names:
                    self.err("E105", f"{f} has no argument '{k.name}'", k.span,
                             hint=did_you_mean(k.name, names) or f"its arguments are {', '.join(names)}")
                    continue
                if k.name in slots:
                    self.err("E105", f"argument '{k.name}' given twice", k.span)
                    continue
                slots[k.name] = self.expr(k.value, c)
            args = []
            for n in names:
                if n not in slots:
                    if n in defaults:
                        slots[n] = ir.Num(span=e.span, value=defaults[n])
                    else:
                        self.err("E105", f"{f} needs its argument '{n}'", e.span,
                                 hint=f"{f}({', '.join(names)})")
                        return ir.Num(span=e.span, value=0, type=ERROR)
                self.numeric(slots[n], e.span, f"argument '{n}'")
                args.append(slots[n])
            return ir.Call(span=e.span, func=f, args=args, type="float")
        if kws:
            self.err("E105", f"{f} takes no named arguments", kws[0].span)
        if f in PURE:
            lo, hi = BUILTINS[f].arity
            if not lo <= len(pos) <= hi:
                self.err("E105", f"wrong number of arguments to {f}", e.span, hint=BUILTINS[f].shape)
                return ir.Num(span=e.span, value=0, type=ERROR)
            args = [self.expr(a, c) for a in pos]
            for a, src in zip(args, pos):
                self.numeric(a, src.span)
            t = ERROR if any(a.type == ERROR for a in args) else "float"
            return ir.Call(span=e.span, func=f, args=args, type=t)
        self.err("E103", f"unknown function '{f}'", e.func_span,
                 hint=did_you_mean(f, FUNCTIONS) or "functions are " + ", ".join(FUNCTIONS))
        return ir.Num(span=e.span, value=0, type=ERROR)

    def prev_call(self, e: S.Call, c: Ctx):
        if len(e.args) != 1 or not isinstance(e.args[0], (S.Name, S.Index)):
            self.err("E105", "prev takes one hormone, derived value or memory", e.span, hint="e.g. prev(hunger)")
            return ir.Num(span=e.span, value=0, type=ERROR)
        a = e.args[0]
        name = a.id if isinstance(a, S.Name) else (a.base.id if isinstance(a.base, S.Name) else None)
        d = self.m.names.get(name) if name else None
        if d is None or d.kind not in ("hormone", "let", "memory"):
            if d is None and name:
                self.undefined(name, a.span, c)
            else:
                self.err("E105", "prev takes a hormone, derived value or memory", a.span)
            return ir.Num(span=e.span, value=0, type=ERROR)
        if isinstance(a, S.Index):
            idx = self.expr(a.index, c)
            fam = self.family_of(name)
            if fam:
                self.check_index(idx, fam, a.index.span)
            else:
                self.err("E205", f"'{name}' is not a family; it has no members to index", a.span)
            return self.name_ref(a.base, c, index=idx, prev=True)
        return self.name_ref(a, c, prev=True)

    def reduction(self, e: S.Call, c: Ctx):
        op = e.func
        kws = {k.name: k for k in e.args if isinstance(k, S.Keyword)}
        rest = [a for a in e.args if not isinstance(a, S.Keyword)]
        if len(rest) != 1:
            self.err("E105", f"{op} over a set takes one 'for ... in ...' argument", e.span,
                     hint=f"e.g. {op}(m.distance for m in received)")
            return ir.Num(span=e.span, value=0, type=ERROR)
        a = rest[0]
        for k in kws:
            if k != "default":
                self.err("E105", f"{op} has no argument '{k}'", kws[k].span, hint="only 'default' is allowed")
        if isinstance(a, S.Name) or isinstance(a, S.Attr):
            # shorthand: max(preference) over a family-valued definition
            fam = self.family_of(a.id) if isinstance(a, S.Name) else None
            if not fam:
                if op in ("min", "max"):
                    self.err("E105", f"{op} of one value; give two or more, or a family", e.span,
                             hint=f"{op}(a, b) or {op}(x[a] for a in FAMILY)")
                else:
                    self.err("E105", f"{op} needs a set: a family-valued name or 'for ... in ...'", e.span)
                return ir.Num(span=e.span, value=0, type=ERROR)
            var = "_k"
            loops = dict(c.loops)
            loops[var] = fam
            body = self.name_ref(a, Ctx(c.owner, loops, c.in_received),
                                 index=ir.Ref(span=a.span, target="loopvar", name=var, type=f"index:{fam}"))
            return self.finish_reduce(e, op, var, fam, None, body, kws, c)
        if not isinstance(a, (S.Comprehension, S.Selection)):
            self.err("E105", f"{op} needs a set: a family-valued name or 'for ... in ...'", e.span)
            return ir.Num(span=e.span, value=0, type=ERROR)
        source = a.source
        if source == "received":
            if c.in_received:
                self.err("E109", "a reduction over received messages cannot be nested in another", e.span)
                return ir.Num(span=e.span, value=0, type=ERROR)
            if c.owner in ("param", "range", "init"):
                self.err("E507", "messages are not constants", e.span)
                return ir.Num(span=e.span, value=0, type=ERROR)
            marker = "@msg"
        else:
            d = self.m.names.get(source)
            if not d or d.kind != "family":
                fams = [n for n, dd in self.m.names.items() if dd.kind == "family"]
                self.err("E107", f"'{source}' is neither 'received' nor a family", a.source_span,
                         hint=did_you_mean(source, fams + ["received"]) or "reduce over received or a family")
                return ir.Num(span=e.span, value=0, type=ERROR)
            marker = source
        if a.var in self.m.names:
            self.err("E101", f"variable '{a.var}' hides the definition of the same name", a.span,
                     hint="choose another letter")
        loops = dict(c.loops)
        loops[a.var] = marker
        inner = Ctx(c.owner, loops, c.in_received or source == "received")
        where = None
        if a.where is not None:
            where = self.expr(a.where, inner)
            self.boolean(where, a.where.span, "a 'where' filter")
        body = None
        if isinstance(a, S.Comprehension):
            if op == "count":
                self.err("E105", "count takes 'VAR in SET where CONDITION', not 'EXPR for ...'", a.span,
                         hint="e.g. count(m in received where m.distance < 50)")
                return ir.Num(span=e.span, value=0, type=ERROR)
            body = self.expr(a.body, inner)
        elif op not in ("count", "any"):
            self.err("E105", f"{op} needs a value: '{op}(EXPR for {a.var} in {a.source})'", a.span)
            return ir.Num(span=e.span, value=0, type=ERROR)
        return self.finish_reduce(e, op, a.var, source, where, body, kws, c)

    def finish_reduce(self, e, op, var, source, where, body, kws, c):
        default = None
        if body is not None:
            if op in ("any", "all"):
                self.boolean(body, e.span, f"the value under '{op}'")
            else:
                self.numeric(body, e.span, f"the value under '{op}'")
        if source == "received":
            if op in ("argmax", "argmin"):
                self.err("E105", f"{op} works over a family, not over messages", e.span)
                return ir.Num(span=e.span, value=0, type=ERROR)
            if op in ("min", "max"):
                if "default" not in kws:
                    self.err("E105", f"{op} over received messages needs a default for when none arrive",
                             e.span, hint=f"add ', default=VALUE' inside {op}(...)")
                    return ir.Num(span=e.span, value=0, type=ERROR)
            if "default" in kws:
                if op not in ("min", "max"):
                    self.err("E105", f"{op} needs no default", kws["default"].span)
                default = self.expr(kws["default"].value, c)
                self.numeric(default, kws["default"].span)
        elif where is not None and op in ("min", "max"):
            if "default" not in kws:
                self.err("E105", f"{op} over a filtered family needs a default for when no member passes",
                         e.span, hint=f"add ', default=VALUE' inside {op}(...)")
                return ir.Num(span=e.span, value=0, type=ERROR)
            default = self.expr(kws["default"].value, c)
            self.numeric(default, kws["default"].span)
        elif "default" in kws:
            self.err("E105", "a whole family is never empty; no default is needed", kws["default"].span)
        t = {"any": "bool", "all": "bool", "argmax": f"index:{source}", "argmin": f"index:{source}"}.get(op, "float")
        if body is not None and body.type == ERROR and op not in ("count", "any", "all"):
            t = ERROR
        if op == "count" or (op == "any" and body is None):
            body = None
        return ir.Reduce(span=e.span, op=op, var=var, source=source, where=where, body=body, default=default, type=t)


def _names_in(e) -> list[str]:
    """Every name an expression's syntax mentions (an iterative walk)."""
    out, stack = [], [e]
    while stack:
        x = stack.pop()
        if isinstance(x, S.Name):
            out.append(x.id)
        elif isinstance(x, tuple):
            stack.extend(x)
        elif dataclasses.is_dataclass(x) and not isinstance(x, Span):
            stack.extend(getattr(x, f.name) for f in dataclasses.fields(x) if "span" not in f.name)
    return out


def _type_word(t: str) -> str:
    if t.startswith("index:"):
        return f"a member of family '{t[6:]}'"
    return {"bool": "true/false value", "float": "number", ERROR: "an invalid value"}.get(t, t)


def _kind_word(k: str) -> str:
    return {"let": "derived value", "param": "parameter"}.get(k, k)


def resolve(merged: Merged) -> tuple[ir.Model, list[Diagnostic]]:
    diags: list[Diagnostic] = []
    model = Resolver(merged, diags).model()
    return model, diags
