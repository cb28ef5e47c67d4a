"""Code generation for C99: one dependency-free header per model.

The header declares, all prefixed by the model's name so that several models link into one
program:

* ``<m>_params`` (parameters and their parameter-only constants), ``<m>_default_params``,
  ``<m>_update_params`` (recompute the constants after changing a parameter);
* ``<m>_state`` (one robot: hormones, memories, the state machine's state, its random seed),
  ``<m>_init``;
* ``<m>_inputs``, ``<m>_outputs``;
* ``<m>_message`` (the fields a robot emits each tick) and ``<m>_received`` (one received
  message: its fields, distance in cm, bearing in radians, positive to the left);
* ``int <m>_step(state, params, inputs, received, n_received, tick, outputs, emit)``: one tick;
  returns 0, or an error code whose .endo location ``<m>_error_where(code)`` gives
  (``"models/x.endo:3:17"``, a division by zero).

No dynamic allocation; families whose size the host decides have a compile-time size,
``<M>_<FAMILY>_SIZE`` (default 3, override with -D). Every block cites its .endo line.
The meaning is the reference interpreter's; ``endocrine verify --target c`` checks it.
"""
from __future__ import annotations

import re

from . import __version__, ir
from .codegen import CODEGEN_VERSION, Env, _where
from .graph import build_graph, evaluation_order
from .runtime import Layout, hoisted_constants, layout_of, _strip_key

_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
C_KEYWORDS = {"auto", "break", "case", "char", "const", "continue", "default", "do", "double", "else", "enum",
              "extern", "float", "for", "goto", "if", "inline", "int", "long", "register", "restrict", "return",
              "short", "signed", "sizeof", "static", "struct", "switch", "typedef", "union", "unsigned", "void",
              "volatile", "while", "_Bool", "_Complex", "_Imaginary"}
DEFAULT_FAMILY_SIZE = 3


def cname(name: str) -> str:
    """A model name as a C identifier part (validated; C keywords and reserved forms escaped)."""
    if not _IDENT.match(name):
        raise ValueError(f"not an identifier: {name!r}")
    if name in C_KEYWORDS or name.startswith("_"):
        return "u" + name
    return name


def _lit(v: float) -> str:
    r = repr(float(v))
    return r if ("." in r or "e" in r or "inf" in r or "nan" in r) else r + ".0"


class CGenerator:
    def __init__(self, m: ir.Model):
        self.m = m
        self.p = cname(m.name)
        self.P = self.p.upper()
        self.L: Layout = layout_of(m)
        self.consts = {_strip_key(e): k for k, e in enumerate(hoisted_constants(m))}
        self.state_ids = {s.name: k for k, s in enumerate(m.states)}
        self.hormones = {h.name: h for h in m.hormones}
        self.lets = {l.name: l for l in m.lets}
        self.order = [n.split(":", 1) for n in evaluation_order(build_graph(m))]
        self.n_tmp = 0
        self.ops = {"per_tick": 0, "per_message": 0}
        self.sites: list = []          # division sites: code k + 1 is self.sites[k]

    def tmp(self, stem="t"):
        self.n_tmp += 1
        return f"{stem}{self.n_tmp}"

    def K(self, fam: str) -> str:
        return f"{self.P}_{cname(fam).upper()}_SIZE"

    # ---- expressions: (statements, C expression) ----
    def ex(self, e, env: Env):
        if not isinstance(e, (ir.Num, ir.BoolConst)):
            k = self.consts.get(_strip_key(e))
            if k is not None:
                return [], f"p->c{k}"
        return getattr(self, "ex_" + e.kind)(e, env)

    def ex_num(self, e, env):
        return [], str(int(e.value)) if e.type.startswith("index:") else _lit(e.value)

    def ex_bool(self, e, env):
        return [], "1" if e.value else "0"

    def ex_ref(self, e: ir.Ref, env: Env):
        t = e.target
        if t == "param":
            return [], f"(p->{cname(e.name)} != 0.0)" if e.type == "bool" else f"p->{cname(e.name)}"
        if t == "member":
            return [], str(int(e.value))
        if t == "loopvar":
            return [], env.loops[e.name]
        if t == "input":
            return [], f"in->{cname(e.name)}"
        if t == "memory":
            late = env.late and not e.prev
            return [], f"{'m1' if late else 'm0'}_{cname(e.name)}"
        stmts, idx = ([], None)
        if e.index is not None:
            stmts, idx = self.ex(e.index, env)
        n = cname(e.name)
        if t == "hormone":
            if e.prev:
                v = f"s->{n}" if idx is None else f"s->{n}[{idx}]"
            else:
                v = f"h_{n}" if idx is None else f"th_{n}[{idx}]"
        else:
            if e.prev:
                v = f"s->prev_{n}" if idx is None else f"s->prev_{n}[{idx}]"
            else:
                v = f"l_{n}" if idx is None else f"tl_{n}[{idx}]"
            if self.lets[e.name].type.startswith("index:") and e.prev:
                v = f"((int)({v}))"
        return stmts, v

    def ex_field(self, e: ir.Field_, env: Env):
        var, j, _ = env.msg
        if e.name in ("distance", "bearing"):
            return [], f"msgs[{j}].{e.name}"
        stmts, idx = ([], None)
        if e.index is not None:
            stmts, idx = self.ex(e.index, env)
        v = f"msgs[{j}].fields.{cname(e.name)}" + (f"[{idx}]" if idx is not None else "")
        if e.type.startswith("index:"):
            v = f"((int)({v}))"
        return stmts, v

    def count(self, env, n=1):
        self.ops["per_message" if env.msg else "per_tick"] += n

    def ex_unary(self, e, env):
        s, x = self.ex(e.operand, env)
        self.count(env)
        return s, f"(!{x})" if e.op == "not" else f"(-{x})"

    def ex_binary(self, e, env):
        ls, a = self.ex(e.left, env)
        rs, b = self.ex(e.right, env)
        op = e.op
        self.count(env)
        if op in ("and", "or"):
            c = "&&" if op == "and" else "||"
            if not rs:
                return ls, f"({a} {c} {b})"
            t = self.tmp("b")
            body = [f"int {t} = {a};", f"if ({'' if op == 'and' else '!'}{t}) {{"] + _ind(rs + [f"{t} = {b};"]) + ["}"]
            return ls + body, t
        if op == "**":
            return ls + rs, f"pow({a}, {b})"
        if op == "/":
            d = self.tmp("d")
            self.sites.append(e.right.span)
            code = len(self.sites)
            sp = e.right.span
            return ls + rs + [f"double {d} = {b};",
                              f"if ({d} == 0.0) return {code};  /* division by zero at {_where(sp)}:{sp.col} */"], \
                f"({a} / {d})"
        return ls + rs, f"({a} {op} {b})"

    def ex_if(self, e, env):
        cs, c = self.ex(e.cond, env)
        ts, a = self.ex(e.then, env)
        os_, b = self.ex(e.other, env)
        if not ts and not os_:
            return cs, f"({c} ? {a} : {b})"
        t = self.tmp("v")
        ctype = "int" if e.type == "bool" or e.type.startswith("index:") else "double"
        return cs + [f"{ctype} {t};", f"if ({c}) {{"] + _ind(ts + [f"{t} = {a};"]) + ["} else {"] + \
            _ind(os_ + [f"{t} = {b};"]) + ["}"], t

    def ex_call(self, e: ir.Call, env: Env):
        f = e.func
        self.count(env)
        if f == "in_state":
            return [], f"({'st1' if env.late else 'st0'} == {self.state_ids[e.state]})"
        if f == "random":
            return [], f"{self.p}_uniform(s->seed, tick, {e.site})"
        if f == "random_index":
            K = self.K(e.family)
            return [], f"{self.p}_rand_index({self.p}_uniform(s->seed, tick, {e.site}), {K})"
        stmts, args = [], []
        for a in e.args:
            s, x = self.ex(a, env)
            stmts += s
            args.append(x)
        if f in ("min", "max"):
            out = args[0]
            for b in args[1:]:
                t, u = self.tmp("m"), self.tmp("m")
                stmts += [f"double {t} = {out};", f"double {u} = {b};",
                          f"if ({u} {'<' if f == 'min' else '>'} {t}) {t} = {u};"]
                out = t
            return stmts, out
        if f == "clamp":
            return stmts, f"{self.p}_clamp({args[0]}, {args[1]}, {args[2]})"
        if f == "abs":
            return stmts, f"fabs({args[0]})"
        if f == "sign":
            return stmts, f"{self.p}_sign({args[0]})"
        if f in ("exp", "log", "sqrt", "floor"):
            return stmts, f"{f}({args[0]})"
        if f == "relevance":
            return stmts, f"pow({args[2]} / {args[1]}, 1.0 / {args[0]})"
        if f == "weight_for":
            return stmts, f"({args[0]} * (1.0 - {args[1]}) / {args[2]})"
        if f == "base_for":
            return stmts, f"({args[0]} * (1.0 - {args[1]}))"
        raise AssertionError(f)

    def ex_reduce(self, e: ir.Reduce, env: Env):
        op = e.op
        acc, seen = self.tmp("acc"), self.tmp("seen")
        arg = self.tmp("arg") if op in ("argmin", "argmax") else None
        if e.source == "received":
            j = self.tmp("j")
            inner = env.with_msg(e.var, j, None)
            head = f"for (size_t {j} = 0; {j} < n_received; ++{j}) {{"
            loopv = None
        else:
            k = self.tmp("k")
            inner = env.bind(e.var, k)
            head = f"for (int {k} = 0; {k} < {self.K(e.source)}; ++{k}) {{"
            loopv = k
        is_bool = op in ("any", "all")
        init = [f"{'int' if is_bool else 'double'} {acc} = {'1' if op == 'all' else ('0' if is_bool else '0.0')};"]
        if op in ("min", "max", "argmin", "argmax"):
            init.append(f"int {seen} = 0;")
        if arg:
            init.append(f"int {arg} = 0;")
        gs, cond = self.ex(e.where, inner) if e.where is not None else ([], None)
        if op == "count":
            body = [f"{acc} += 1.0;"]
        elif op == "any" and e.body is None:
            body = [f"{acc} = 1;"]
        else:
            bs, b = self.ex(e.body, inner)
            if op == "sum":
                body = bs + [f"{acc} += {b};"]
            elif op == "any":
                body = bs + [f"if ({b}) {acc} = 1;"]
            elif op == "all":
                body = bs + [f"if (!({b})) {acc} = 0;"]
            else:
                v = self.tmp("v")
                cmp = "<" if op in ("min", "argmin") else ">"
                body = bs + [f"double {v} = {b};", f"if (!{seen} || {v} {cmp} {acc}) {{", f"    {acc} = {v};",
                             f"    {seen} = 1;"] + ([f"    {arg} = {loopv};"] if arg else []) + ["}"]
        inside = gs + ([f"if ({cond}) {{"] + _ind(body) + ["}"] if cond is not None else body)
        out = init + [head] + _ind(inside) + ["}"]
        if op in ("argmin", "argmax"):
            return out, arg
        if op in ("min", "max") and e.default is not None:
            ds, dv = self.ex(e.default, env)
            out += ds + [f"if (!{seen}) {acc} = {dv};"]
        return out, acc

    # ---- the header ----
    def c_type(self, t: str) -> str:
        return "int32_t" if t.startswith("index:") else "double"

    def generate(self) -> str:
        m, L, p, P = self.m, self.L, self.p, self.P
        out = [f"/* Generated by endocrine {__version__} (C codegen {CODEGEN_VERSION}) from {', '.join(m.files)}.",
               f" * Model {m.name}: {(m.doc or '').replace('*/', '* /')}",
               " * Do not edit; regenerate with `endocrine compile --target c`. C99, no allocation,",
               " * the C standard library only. See docs/embedding.md. */",
               f"#ifndef ENDOCRINE_{P}_H", f"#define ENDOCRINE_{P}_H", "",
               "#include <math.h>", "#include <stddef.h>", "#include <stdint.h>", ""]
        for f in m.families:
            size = len(f.members) if f.members is not None else DEFAULT_FAMILY_SIZE
            macro = self.K(f.name)
            note = "declared in the model" if f.members is not None else "given by the host (override with -D)"
            out += [f"#ifndef {macro}", f"#define {macro} {size}  /* family {f.name}: {note} */", "#endif"]
        out += [f"#define {P}_N_STATES {len(m.states)}"]
        for k, s in enumerate(m.states):
            out.append(f"#define {P}_STATE_{cname(s.name).upper()} {k}  /* behaviour {s.behaviour} */")
        out.append("")

        def field(t, name, family, comment=""):
            arr = f"[{self.K(family)}]" if family else ""
            return f"    {t} {name}{arr};" + (f"  /* {comment} */" if comment else "")
        # params
        out.append("/* parameters (defaults in _default_params), then constants derived from them */")
        out.append("typedef struct {")
        for q in m.params:
            out.append(field("double", cname(q.name), None, f"{_where(q.span)}" + (f" {q.doc}" if q.doc else "")))
        for k, e in enumerate(L.consts):
            out.append(field("double", f"c{k}", None, f"derived, {_where(e.span)}"))
        if not m.params and not L.consts:
            out.append("    char unused;")
        out += [f"}} {p}_params;", ""]
        # state
        out.append("/* one robot's state between ticks */")
        out.append("typedef struct {")
        for h in m.hormones:
            out.append(field("double", cname(h.name), h.family, f"hormone, {_where(h.span)}"))
        for mem in m.memories:
            out.append(field(self.c_type(mem.type), cname(mem.name), None, f"memory, {_where(mem.span)}"))
        for s in L.F:
            if s.kind == "prevlet":
                out.append(field(self.c_type(s.dtype), f"prev_{cname(s.name)}", s.family, "previous tick's value"))
        out += ["    int32_t state;", "    uint64_t seed;", f"}} {p}_state;", ""]
        out.append("/* this tick's inputs (booleans as 0/1, family members as 0..K-1) */")
        out.append("typedef struct {")
        for s in L.X:
            rng = f" in {s.lo:g}..{s.hi:g}" if s.lo is not None and s.hi is not None else ""
            out.append(field(self.c_type(s.dtype), cname(s.name), None, f"{s.dtype}{rng}" + (f": {s.doc}" if s.doc else "")))
        if not L.X:
            out.append("    char unused;")
        out += [f"}} {p}_inputs;", ""]
        out.append("/* outputs to the host; `state` indexes the behaviours above */")
        out.append("typedef struct {")
        for s in L.O:
            out.append(field(self.c_type(s.dtype), cname(s.name), None, s.dtype))
        out += ["    int32_t state;", f"}} {p}_outputs;", ""]
        out.append("/* the message a robot broadcasts each tick (what it emits) */")
        out.append("typedef struct {")
        for em in m.emits:
            out.append(field("double", cname(em.name), em.family, _where(em.span)))
        if not m.emits:
            out.append("    char unused;")
        out += [f"}} {p}_message;", "",
                "/* one message received this tick: the sender's last emitted message, its distance (cm)",
                " * and bearing (radians, positive to the left) */",
                f"typedef struct {{ {p}_message fields; double distance; double bearing; }} {p}_received;", ""]
        # helpers
        out += [
            f"static inline double {p}_clamp(double x, double lo, double hi) {{ return x < lo ? lo : (x > hi ? hi : x); }}",
            f"static inline double {p}_sign(double x) {{ return x > 0 ? 1.0 : (x < 0 ? -1.0 : 0.0); }}",
            f"static inline uint64_t {p}_mix64(uint64_t z) {{",
            "    z = (z ^ (z >> 30)) * UINT64_C(0xBF58476D1CE4E5B9);",
            "    z = (z ^ (z >> 27)) * UINT64_C(0x94D049BB133111EB);",
            "    return z ^ (z >> 31);", "}",
            f"static inline double {p}_uniform(uint64_t seed, int64_t tick, int site) {{",
            "    uint64_t key = (uint64_t)tick * UINT64_C(0x9E3779B97F4A7C15) + (uint64_t)site * UINT64_C(0xD6E8FEB86659FD93);",
            f"    return (double)({p}_mix64(seed ^ {p}_mix64(key)) >> 11) * (1.0 / 9007199254740992.0);", "}",
            f"static inline int {p}_rand_index(double u, int k) {{ int i = (int)(u * k); return i < k - 1 ? i : k - 1; }}",
            f"static inline void {p}_default_params({p}_params *p);",
            f"static inline void {p}_update_params({p}_params *p);", ""]
        # default params
        body = []
        from .analysis import param_values
        defaults = param_values(m)
        for q in m.params:
            body.append(f"p->{cname(q.name)} = {_lit(defaults[q.name])};  /* {_where(q.span)} */")
        body.append(f"{p}_update_params(p);")
        out += ["/* the model's parameter defaults */", f"static inline void {p}_default_params({p}_params *p) {{"] + _ind(body) + ["}", ""]
        body = []
        for k, e in enumerate(L.consts):
            saved = dict(self.consts)
            self.consts = {}
            s, x = self.ex(e, Env())
            self.consts = saved
            body += s + [f"p->c{k} = {x};  /* {_where(e.span)} */"]
        out += ["/* recompute the derived constants after changing a parameter */",
                f"static inline void {p}_update_params({p}_params *p) {{"] + _ind(body or ["(void)p;"]) + ["}", ""]
        # init
        body = []
        for h in m.hormones:
            init = h.init if h.init is not None else h.lo
            saved = dict(self.consts)
            self.consts = {}
            _, x = self.ex(init, Env())
            self.consts = saved
            if h.family:
                body.append(f"for (int k = 0; k < {self.K(h.family)}; ++k) s->{cname(h.name)}[k] = {x};")
            else:
                body.append(f"s->{cname(h.name)} = {x};")
        for mem in m.memories:
            saved = dict(self.consts)
            self.consts = {}
            _, x = self.ex(mem.init, Env())
            self.consts = saved
            body.append(f"s->{cname(mem.name)} = {'(int32_t)' if mem.type.startswith('index:') else ''}{x};")
        for s_ in L.F:
            if s_.kind == "prevlet":
                if s_.family:
                    body.append(f"for (int k = 0; k < {self.K(s_.family)}; ++k) s->prev_{cname(s_.name)}[k] = 0;")
                else:
                    body.append(f"s->prev_{cname(s_.name)} = 0;")
        body += [f"s->state = {L.initial};", "s->seed = seed;"]
        out += ["/* a robot's initial state; seed: its own random stream */",
                f"static inline void {p}_init({p}_state *s, const {p}_params *p, uint64_t seed) {{", "    (void)p;"] + \
            _ind(body) + ["}", ""]
        out += self.step()
        cases = [f"    case {k + 1}: return {_c_string(f'{sp.file}:{sp.line}:{sp.col}')};" for k, sp in enumerate(self.sites)]
        out += ["", "/* where the error code a step returned happened (a division by zero): \"file:line:col\" */",
                f"static inline const char *{p}_error_where(int code) {{", "    switch (code) {"] + cases + \
            ["    default: return \"\";", "    }", "}"]
        out += ["", f"#endif  /* ENDOCRINE_{P}_H */", ""]
        return "\n".join(out)

    def step(self) -> list[str]:
        m, L, p = self.m, self.L, self.p
        body = ["int32_t st0 = s->state;", "(void)tick; (void)msgs; (void)n_received; (void)in; (void)p; (void)out;"]
        for mem in m.memories:
            body.append(f"{self.c_type(mem.type)} m0_{cname(mem.name)} = s->{cname(mem.name)};")
        for h in m.hormones:
            if h.family:
                body.append(f"double th_{cname(h.name)}[{self.K(h.family)}];")
        for l in m.lets:
            if l.family:
                body.append(f"{self.c_type(l.type) if l.type != 'bool' else 'int'} tl_{cname(l.name)}[{self.K(l.family)}];")
        for kind, name in self.order:
            if kind == "hormone":
                body += self.hormone(self.hormones[name])
            else:
                body += self.let(self.lets[name])
        body += ["/* state machine: the first transition out of the current state whose guard holds */",
                 "int32_t st1 = st0;", "int fired = 0;", "(void)fired;"]
        by_src: dict[str, list] = {}
        for t in m.transitions:
            by_src.setdefault(t.src, []).append(t)
        for src, ts in by_src.items():
            blk = []
            for t in ts:
                gs, g = self.ex(t.guard, Env())
                blk += [f"/* {_where(t.span)} {t.src} -> {t.dst} */", "if (!fired) {"] + _ind(
                    gs + [f"if ({g}) {{ st1 = {self.state_ids[t.dst]}; fired = 1; }}"]) + ["}"]
            body += [f"if (st0 == {self.state_ids[src]}) {{  /* {src} */"] + _ind(blk) + ["}"]
        for mem in m.memories:
            n = cname(mem.name)
            body += [f"/* {_where(mem.span)} memory {mem.name} */", f"{self.c_type(mem.type)} m1_{n} = m0_{n};", "{",
                     "    int done = 0;"]
            for c in mem.clauses:
                es, x = self.ex(c.expr, Env())
                assign = es + [f"m1_{n} = {x};", "done = 1;"]
                if c.trigger == "every":
                    body += ["    if (!done) {"] + _ind(assign, 2) + ["    }"]
                elif c.trigger == "enter":
                    body += [f"    if (!done && fired && st1 == {self.state_ids[c.state]}) {{  /* enter {c.state} */"] + \
                        _ind(assign, 2) + ["    }"]
                else:
                    cs, cond = self.ex(c.cond, Env())
                    body += ["    if (!done) {"] + _ind(cs + [f"if ({cond}) {{"] + _ind(assign) + ["}"], 2) + ["    }"]
            body += ["    (void)done;", "}"]
        late = Env(late=True)
        for o in m.outputs:
            s, x = self.ex(o.expr, late)
            body += [f"/* {_where(o.span)} output {o.name} */"] + s + [f"out->{cname(o.name)} = {x};"]
        for em in m.emits:
            n = cname(em.name)
            if em.family:
                k = self.tmp("k")
                s, x = self.ex(em.expr, late.bind(em.var, k))
                body += [f"/* {_where(em.span)} emit {em.name} */", f"for (int {k} = 0; {k} < {self.K(em.family)}; ++{k}) {{"] + \
                    _ind(s + [f"emit->{n}[{k}] = {x};"]) + ["}"]
            else:
                s, x = self.ex(em.expr, late)
                body += [f"/* {_where(em.span)} emit {em.name} */"] + s + [f"emit->{n} = {x};"]
        body.append("/* write back */")
        for h in m.hormones:
            n = cname(h.name)
            if h.family:
                body.append(f"for (int k = 0; k < {self.K(h.family)}; ++k) s->{n}[k] = th_{n}[k];")
            else:
                body.append(f"s->{n} = h_{n};")
        for mem in m.memories:
            body.append(f"s->{cname(mem.name)} = m1_{cname(mem.name)};")
        for s_ in L.F:
            if s_.kind == "prevlet":
                n = cname(s_.name)
                if s_.family:
                    body.append(f"for (int k = 0; k < {self.K(s_.family)}; ++k) s->prev_{n}[k] = tl_{n}[k];")
                else:
                    body.append(f"s->prev_{n} = l_{n};")
        body += ["s->state = st1;", "out->state = st1;", "(void)emit;", "return 0;"]
        sig = (f"static inline int {p}_step({p}_state *s, const {p}_params *p, const {p}_inputs *in, "
               f"const {p}_received *msgs, size_t n_received, int64_t tick, {p}_outputs *out, {p}_message *emit)")
        return ["/* one tick for one robot; returns 0, or an error code: <model>_error_where(code) says where */",
                sig + " {"] + \
            _ind(body) + ["}"]

    def hormone(self, h: ir.Hormone) -> list[str]:
        n = cname(h.name)
        out = [f"/* {_where(h.span)} hormone {h.name} */"]
        if h.family:
            k = f"k_{cname(h.var)}"
            env = Env().bind(h.var, k)
            prev, target = f"s->{n}[{k}]", f"th_{n}[{k}]"
        else:
            env, prev, target = Env(), f"s->{n}", None
        v = self.tmp("h")
        bs, b = self.ex(h.base, env) if h.base is not None else ([], "0.0")
        ds, d = self.ex(h.decay, env)
        body = bs + ds + [f"double {v} = {b} + {d} * {prev};"]
        self.count(env, 2)
        for term in h.terms:
            ts, x = self.ex(term.expr, env)
            line = f"{v} {'+' if term.sign > 0 else '-'}= {x};"
            self.count(env)
            if term.cond is None:
                body += ts + [line]
            else:
                cs, c = self.ex(term.cond, env)
                body += cs + [f"if ({c}) {{"] + _ind(ts + [line]) + ["}"]
        ls, lo = self.ex(h.lo, env)
        hs, hi = self.ex(h.hi, env)
        body += ls + hs + [f"{v} = {self.p}_clamp({v}, {lo}, {hi});"]
        if h.family:
            body.append(f"{target} = {v};")
            return out + [f"for (int {k} = 0; {k} < {self.K(h.family)}; ++{k}) {{"] + _ind(body) + ["}"]
        return out + [f"double h_{n};", "{"] + _ind(body + [f"h_{n} = {v};"]) + ["}"]

    def let(self, l: ir.Let) -> list[str]:
        n = cname(l.name)
        ctype = "int" if l.type == "bool" else self.c_type(l.type)
        out = [f"/* {_where(l.span)} let {l.name} */"]
        if l.family:
            k = f"k_{cname(l.var)}"
            s, x = self.ex(l.expr, Env().bind(l.var, k))
            return out + [f"for (int {k} = 0; {k} < {self.K(l.family)}; ++{k}) {{"] + _ind(s + [f"tl_{n}[{k}] = {x};"]) + ["}"]
        s, x = self.ex(l.expr, Env())
        return out + [f"{ctype} l_{n};", "{"] + _ind(s + [f"l_{n} = {x};"]) + ["}"]


def _c_string(text: str) -> str:
    """A C string literal: ASCII only, quotes and backslashes escaped."""
    safe = "".join(c if 32 <= ord(c) < 127 else "?" for c in text)
    return '"' + safe.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _ind(lines, n=1):
    return ["    " * n + l for l in lines]


def generate_c(m: ir.Model) -> tuple[str, dict]:
    g = CGenerator(m)
    text = g.generate()
    return text, g.ops
