"""Code generation: IR -> readable Python source for ``numba.njit`` (one kernel per model).

The generator dispatches on the IR node kind (one method per kind). Every name from a model
reaches the source only as part of an identifier with a fixed prefix (``h_hunger``,
``p_lambda``), and is validated as an identifier first; strings (file names in error messages)
only as ``repr`` literals. Comments point at the ``.endo`` lines each block comes from.

The kernel has the signature of :mod:`endocrine.runtime` and is compiled eagerly with an
explicit Numba signature, so other njit code (the simulator's loop) can call it.
"""
from __future__ import annotations

import keyword
import re

from . import __version__, ir
from .graph import build_graph, evaluation_order
from .runtime import Layout, hoisted_constants, layout_of, _strip_key

CODEGEN_VERSION = "1"

SIGNATURE = ("void(int64, int64, float64[::1], float64[:, ::1], int64[:, ::1], float64[:, ::1], "
             "float64[:, ::1], float64[:, ::1], float64[:, ::1], int64[::1], int64[::1], int64[::1], "
             "int64[::1], float64[::1], float64[::1], int64[::1])")

_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")


def ident(prefix: str, name: str) -> str:
    """A safe Python identifier for a model name (validated, prefixed)."""
    if not _IDENT.match(name):
        raise ValueError(f"not an identifier: {name!r}")
    out = f"{prefix}_{name}"
    assert not keyword.iskeyword(out)
    return out


class Env:
    """Where values live while generating one expression."""

    def __init__(self, late=False, loops=None, msg=None):
        self.late = late
        self.loops = dict(loops or {})   # IR loop variable -> python name
        self.msg = msg                   # (IR message var, python edge index name, python sender name)

    def bind(self, var, py):
        e = Env(self.late, self.loops, self.msg)
        e.loops[var] = py
        return e

    def with_msg(self, var, j, s):
        e = Env(self.late, self.loops, (var, j, s))
        return e


class Generator:
    def __init__(self, m: ir.Model, checked: bool = False):
        self.m = m
        self.checked = checked
        self.layout: Layout = layout_of(m)
        self.slots = {(s.kind, s.name): s for s in self.layout.slot_order()}
        self.consts = {_strip_key(e): k for k, e in enumerate(hoisted_constants(m))}
        self.inputs = {s.name: s for s in self.layout.X}
        self.state_ids = {s.name: k for k, s in enumerate(m.states)}
        self.families = {f: k for k, f in enumerate(self.layout.families)}
        self.hormones = {h.name: h for h in m.hormones}
        self.lets = {l.name: l for l in m.lets}
        self.params = {p.name: p for p in m.params}
        self.order = [n.split(":", 1) for n in evaluation_order(build_graph(m))]
        self.n_tmp = 0
        self.spans: list[tuple[str, str, object]] = []   # value id -> (what, name, span)

    def tmp(self, stem="t") -> str:
        self.n_tmp += 1
        return f"_{stem}{self.n_tmp}"

    # ---- expressions: return (statements, python expression) ----
    def ex(self, e, env: Env) -> tuple[list[str], str]:
        if not isinstance(e, (ir.Num, ir.BoolConst)):
            k = self.consts.get(_strip_key(e))
            if k is not None:
                c = f"c{k}"
                return [], f"({c} != 0.0)" if e.type == "bool" else c
        return getattr(self, "ex_" + e.kind)(e, env)

    def ex_num(self, e: ir.Num, env):
        if e.type.startswith("index:"):
            return [], str(int(e.value))
        return [], repr(float(e.value))

    def ex_bool(self, e: ir.BoolConst, env):
        return [], "True" if e.value else "False"

    def slot_row(self, kind, name) -> str:
        return ident(f"r{kind[0]}", name)

    def ex_ref(self, e: ir.Ref, env: Env):
        t = e.target
        if t == "param":
            p = ident("p", e.name)
            return [], f"({p} != 0.0)" if e.type == "bool" else p
        if t == "member":
            return [], str(int(e.value))
        if t == "loopvar":
            return [], env.loops[e.name]
        if t == "input":
            return [], ident("x", e.name)
        if t == "memory":
            late = env.late and not e.prev
            v = ident("m1" if late else "m0", e.name)
            return [], f"({v} != 0.0)" if e.type == "bool" else v
        stmts, idx = ([], None)
        if e.index is not None:
            stmts, idx = self.ex(e.index, env)
        if t == "hormone":
            if e.prev:
                v = ident("hp", e.name) if idx is None else f"F[{self.slot_row('h', e.name)} + {idx}, r]"
            else:
                v = ident("h", e.name) if idx is None else f"{ident('th', e.name)}[{idx}]"
        else:   # let
            let = self.lets[e.name]
            if e.prev:
                row = ident("rp", e.name)
                v = f"F[{row}, r]" if idx is None else f"F[{row} + {idx}, r]"
            else:
                v = ident("l", e.name) if idx is None else f"{ident('tl', e.name)}[{idx}]"
            if let.type == "bool" and e.prev:
                v = f"({v} != 0.0)"
            elif let.type.startswith("index:") and e.prev:
                v = f"int({v})"
        return stmts, v

    def ex_field(self, e: ir.Field_, env: Env):
        var, j, s = env.msg
        if e.name == "distance":
            return [], f"md[{j}]"
        if e.name == "bearing":
            return [], f"mb[{j}]"
        stmts, idx = ([], None)
        if e.index is not None:
            stmts, idx = self.ex(e.index, env)
        row = ident("re", e.name)
        v = f"EP[{row}, {s}]" if idx is None else f"EP[{row} + {idx}, {s}]"
        if e.type == "bool":
            v = f"({v} != 0.0)"
        elif e.type.startswith("index:"):
            v = f"int({v})"
        return stmts, v

    def ex_unary(self, e: ir.Unary, env):
        s, x = self.ex(e.operand, env)
        return s, f"(not {x})" if e.op == "not" else f"(-{self.fl(x, e.operand)})"

    def fl(self, x: str, e) -> str:
        """A numeric operand: booleans count as 0/1."""
        return f"(1.0 if {x} else 0.0)" if e.type == "bool" else x

    def to_float(self, x: str, e) -> str:
        return self.fl(x, e) if e.type == "bool" else f"float({x})"

    def ex_binary(self, e: ir.Binary, env):
        ls, a = self.ex(e.left, env)
        rs, b = self.ex(e.right, env)
        op = e.op
        if op in ("and", "or"):
            if not rs:
                return ls, f"({a} {op} {b})"
            t = self.tmp()
            body = [f"{t} = {a}", f"if {'' if op == 'and' else 'not '}{t}:"] + _indent(rs + [f"{t} = {b}"])
            return ls + body, t
        if op in ("+", "-", "*", "**", "<", "<=", ">", ">="):
            return ls + rs, f"({self.fl(a, e.left)} {op} {self.fl(b, e.right)})"
        if op in ("==", "!="):
            if e.left.type.startswith("index:") or e.right.type.startswith("index:"):
                return ls + rs, f"({a} {op} {b})"
            return ls + rs, f"({self.fl(a, e.left)} {op} {self.fl(b, e.right)})"
        if op == "/":
            d = self.tmp("d")
            s = e.right.span
            msg = repr(f"{s.file}:{s.line}:{s.col}: division by zero")
            return ls + rs + [f"{d} = {self.fl(b, e.right)}", f"if {d} == 0.0:",
                              f"    raise ZeroDivisionError({msg})"], f"({self.fl(a, e.left)} / {d})"
        raise AssertionError(op)

    def ex_if(self, e: ir.IfElse, env):
        cs, c = self.ex(e.cond, env)
        ts, a = self.ex(e.then, env)
        os_, b = self.ex(e.other, env)
        num = e.type not in ("bool",) and not e.type.startswith("index:")
        a2 = self.fl(a, e.then) if num else a
        b2 = self.fl(b, e.other) if num else b
        if not ts and not os_:
            return cs, f"({a2} if {c} else {b2})"
        t = self.tmp()
        return cs + [f"if {c}:"] + _indent(ts + [f"{t} = {a2}"]) + ["else:"] + _indent(os_ + [f"{t} = {b2}"]), t

    def ex_call(self, e: ir.Call, env: Env):
        f = e.func
        if f == "in_state":
            st = "st1" if env.late else "st0"
            return [], f"({st} == {self.state_ids[e.state]})"
        if f == "random":
            return [], f"_uniform(I[r_seed, r], tick, {e.site})"
        if f == "random_index":
            K = ident("K", e.family)
            return [], f"min(int(_uniform(I[r_seed, r], tick, {e.site}) * {K}), {K} - 1)"
        stmts, args = [], []
        for a in e.args:
            s, x = self.ex(a, env)
            stmts += s
            args.append(self.fl(x, a))
        if f in ("min", "max"):
            out = args[0]
            for b in args[1:]:
                t = self.tmp()
                u = self.tmp()
                stmts += [f"{t} = {out}", f"{u} = {b}", f"if {u} {'<' if f == 'min' else '>'} {t}:", f"    {t} = {u}"]
                out = t
            return stmts, out
        if f == "clamp":
            x = self.tmp()
            stmts += [f"{x} = _clamp({args[0]}, {args[1]}, {args[2]})"]
            return stmts, x
        if f == "abs":
            return stmts, f"abs({args[0]})"
        if f == "sign":
            return stmts, f"_sign({args[0]})"
        if f in ("exp", "log", "sqrt"):
            return stmts, f"math.{f}({args[0]})"
        if f == "floor":
            return stmts, f"np.floor({args[0]})"
        # parameter helpers with non-constant arguments
        return stmts, f"_{f}({', '.join(args)})"

    def ex_reduce(self, e: ir.Reduce, env: Env):
        if e.source == "received":
            return self.reduce_messages(e, env)
        return self.reduce_family(e, env)

    def _accumulate(self, e, env_in, acc, seen, arg, loopvar_py, guard_stmts, cond):
        """Statements that fold one element into the accumulator (inside the loop)."""
        op = e.op
        body = []
        if op == "count":
            body = [f"{acc} += 1.0"]
        elif op == "any" and e.body is None:
            body = [f"{acc} = True"]
        else:
            bs, b = self.ex(e.body, env_in)
            if op == "sum":
                body = bs + [f"{acc} += {self.fl(b, e.body)}"]
            elif op == "any":
                body = bs + [f"if {b}:", f"    {acc} = True"]
            elif op == "all":
                body = bs + [f"if not {b}:", f"    {acc} = False"]
            else:
                v = self.tmp("v")
                cmp = "<" if op in ("min", "argmin") else ">"
                body = bs + [f"{v} = {self.fl(b, e.body)}", f"if (not {seen}) or {v} {cmp} {acc}:",
                             f"    {acc} = {v}", f"    {seen} = True"]
                if arg:
                    body.append(f"    {arg} = {loopvar_py}")
        if cond is None:
            return body
        return guard_stmts + [f"if {cond}:"] + _indent(body)

    def _init_acc(self, e, acc, seen, arg):
        op = e.op
        init = {"sum": "0.0", "count": "0.0", "any": "False", "all": "True"}.get(op, "0.0")
        lines = [f"{acc} = {init}"]
        if op in ("min", "max", "argmin", "argmax"):
            lines.append(f"{seen} = False")
        if arg:
            lines.append(f"{arg} = 0")
        return lines

    def _finish(self, e, env, acc, seen, arg):
        if e.op in ("argmin", "argmax"):
            return [], arg
        if e.op in ("min", "max") and e.default is not None:
            ds, dv = self.ex(e.default, env)
            return ds + [f"if not {seen}:"] + _indent([f"{acc} = {self.fl(dv, e.default)}"]), acc
        return [], acc

    def reduce_family(self, e: ir.Reduce, env: Env):
        acc, seen = self.tmp("acc"), self.tmp("seen")
        arg = self.tmp("arg") if e.op in ("argmin", "argmax") else None
        k = self.tmp("k")
        inner = env.bind(e.var, k)
        gs, cond = self.ex(e.where, inner) if e.where is not None else ([], None)
        loop = [f"for {k} in range({ident('K', e.source)}):"] + _indent(
            self._accumulate(e, inner, acc, seen, arg, k, gs, cond))
        fs, out = self._finish(e, env, acc, seen, arg)
        return self._init_acc(e, acc, seen, arg) + loop + fs, out

    def reduce_messages(self, e: ir.Reduce, env: Env):
        acc, seen = self.tmp("acc"), self.tmp("seen")
        j, s = self.tmp("j"), self.tmp("s")
        inner = env.with_msg(e.var, j, s)
        gs, cond = self.ex(e.where, inner) if e.where is not None else ([], None)
        loop = [f"for {j} in range(mo[r], mo[r + 1]):", f"    {s} = ms[{j}]"] + _indent(
            self._accumulate(e, inner, acc, seen, None, None, gs, cond))
        fs, out = self._finish(e, env, acc, seen, None)
        return self._init_acc(e, acc, seen, None) + loop + fs, out

    # ---- statements ----
    def value_check(self, var: str, what: str, name: str, span) -> list[str]:
        if not self.checked:
            return []
        vid = len(self.spans)
        self.spans.append((what, name, span))
        return [f"if not np.isfinite({var}):",
                f"    err[0] = r; err[1] = tick; err[2] = {vid}; err[3] = 1 if {var} != {var} else 2",
                "    return"]

    def hormone(self, h: ir.Hormone) -> list[str]:
        out = [f"# {_where(h.span)} hormone {h.name}" + (f"[{h.var} in {h.family}]" if h.family else "")]
        if h.family:
            k = ident("k", h.var) + "_h"
            env = Env().bind(h.var, k)
            target = f"{ident('th', h.name)}[{k}]"
            prev = f"F[{self.slot_row('h', h.name)} + {k}, r]"
        else:
            env = Env()
            target = ident("h", h.name)
            prev = ident("hp", h.name)
        body = []
        v = self.tmp("h")
        bs, b = self.ex(h.base, env) if h.base is not None else ([], "0.0")
        ds, d = self.ex(h.decay, env)
        body += bs + ds + [f"{v} = {self.fl(b, h.base) if h.base is not None else b} + {d} * {prev}"]
        for term in h.terms:
            ts, x = self.ex(term.expr, env)
            line = f"{v} {'+' if term.sign > 0 else '-'}= {self.fl(x, term.expr)}"
            comment = f"# {_where(term.span)} {'stimulus' if term.sign > 0 else 'inhibitor'}"
            if term.cond is None:
                body += [comment] + ts + [line]
            else:
                cs, c = self.ex(term.cond, env)
                body += [comment] + cs + [f"if {c}:"] + _indent(ts + [line])
        ls, lo = self.ex(h.lo, env)
        hs, hi = self.ex(h.hi, env)
        body += ls + hs + [f"{v} = _clamp({v}, {lo}, {hi})"]
        body += self.value_check(v, "hormone", h.name, h.span)
        body += [f"{target} = {v}"]
        if h.family:
            return out + [f"for {k} in range({ident('K', h.family)}):"] + _indent(body)
        return out + body

    def let(self, l: ir.Let) -> list[str]:
        out = [f"# {_where(l.span)} let {l.name}"]
        if l.family:
            k = ident("k", l.var) + "_l"
            env = Env().bind(l.var, k)
            s, x = self.ex(l.expr, env)
            v = self.tmp("l")
            body = s + [f"{v} = {x}"] + (self.value_check(v, "derived value", l.name, l.span)
                                         if l.type == "float" else []) + [f"{ident('tl', l.name)}[{k}] = {v}"]
            return out + [f"for {k} in range({ident('K', l.family)}):"] + _indent(body)
        s, x = self.ex(l.expr, Env())
        v = ident("l", l.name)
        return out + s + [f"{v} = {x}"] + (self.value_check(v, "derived value", l.name, l.span)
                                           if l.type == "float" else [])

    def transitions(self) -> list[str]:
        out = ["# state machine: the first transition out of the current state whose guard holds",
               "st1 = st0", "fired = False"]
        by_src: dict[str, list[ir.Transition]] = {}
        for t in self.m.transitions:
            by_src.setdefault(t.src, []).append(t)
        for src, ts in by_src.items():
            block = []
            for t in ts:
                gs, g = self.ex(t.guard, Env())
                block += [f"# {_where(t.span)} {t.src} -> {t.dst}", "if not fired:"] + _indent(
                    gs + [f"if {g}:", f"    st1 = {self.state_ids[t.dst]}", "    fired = True"])
            out += [f"if st0 == {self.state_ids[src]}:  # {src}"] + _indent(block)
        return out

    def memory(self, mem: ir.Memory) -> list[str]:
        new, old = ident("m1", mem.name), ident("m0", mem.name)
        out = [f"# {_where(mem.span)} memory {mem.name}", f"{new} = {old}", "done = False"]
        is_index = mem.type.startswith("index:")
        for c in mem.clauses:
            es, x = self.ex(c.expr, Env())
            x = x if is_index else self.fl(x, c.expr)
            assign = es + [f"{new} = {x}", "done = True"]
            if c.trigger == "every":
                out += ["if not done:"] + _indent(assign)
            elif c.trigger == "enter":
                out += [f"if not done and fired and st1 == {self.state_ids[c.state]}:  # enter {c.state}"] + _indent(assign)
            else:
                cs, cond = self.ex(c.cond, Env())
                out += ["if not done:"] + _indent(cs + [f"if {cond}:"] + _indent(assign))
        return out

    def generate(self) -> str:
        m, L = self.m, self.layout
        src = ", ".join(m.files) if m.files else m.name
        head = [
            f"# Generated by endocrine {__version__} (codegen {CODEGEN_VERSION}) from {src}",
            f"# model {m.name}: do not edit; regenerate with `endocrine compile --target numba`.",
            "import math",
            "import numpy as np",
            "from numba import njit",
            "",
            f"SIGNATURE = {SIGNATURE!r}",
            "",
            "",
            "@njit(cache=True, nogil=True, error_model='numpy')",
            "def _clamp(x, lo, hi):",
            "    if x < lo:",
            "        return lo",
            "    if x > hi:",
            "        return hi",
            "    return x",
            "",
            "",
            "@njit(cache=True, nogil=True)",
            "def _sign(x):",
            "    return 1.0 if x > 0 else (-1.0 if x < 0 else 0.0)",
            "",
            "",
            "@njit(cache=True, nogil=True)",
            "def _mix64(z):",
            "    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)",
            "    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)",
            "    return z ^ (z >> np.uint64(31))",
            "",
            "",
            "@njit(cache=True, nogil=True)",
            "def _uniform(seed, tick, site):",
            "    # counter-based: the same numbers for a robot, tick and call site on every target",
            "    s = np.uint64(seed)",
            "    key = np.uint64(tick) * np.uint64(0x9E3779B97F4A7C15) + np.uint64(site) * np.uint64(0xD6E8FEB86659FD93)",
            "    z = _mix64(s ^ _mix64(key))",
            "    return float(z >> np.uint64(11)) * (1.0 / 9007199254740992.0)",
            "",
            "",
            "@njit(cache=True, nogil=True)",
            "def _relevance(n, sat, fin):",
            "    return (fin / sat) ** (1.0 / n)",
            "",
            "",
            "@njit(cache=True, nogil=True)",
            "def _weight_for(sat, decay, max_stimulus):",
            "    return sat * (1.0 - decay) / max_stimulus",
            "",
            "",
            "@njit(cache=True, nogil=True)",
            "def _base_for(settle, decay):",
            "    return settle * (1.0 - decay)",
            "",
            "",
            "@njit(SIGNATURE, cache=True, nogil=True, error_model='numpy', boundscheck=False)",
            "def step(n, tick, P, F, I, X, O, EP, EN, off, fam, mo, ms, md, mb, err):",
        ]
        body = ["# parameters"]
        for k, p in enumerate(L.params):
            body.append(f"{ident('p', p)} = P[{k}]")
        for k, e in enumerate(L.consts):
            body.append(f"c{k} = P[{len(L.params) + k}]  # {_where(e.span)}")
        for k, f in enumerate(L.families):
            body.append(f"{ident('K', f)} = fam[{k}]")
        body.append("# rows of the state arrays")
        for s in L.slot_order():
            prefix = {"hormone": "rh", "memory": "rm", "prevlet": "rp", "state": "r", "seed": "r",
                      "emit": "re"}[s.kind]
            name = ident(prefix, s.name) if s.kind not in ("state", "seed") else f"r_{s.kind}"
            body.append(f"{name} = off[{s.index}]")
        for h in m.hormones:
            if h.family:
                body.append(f"{ident('th', h.name)} = np.empty({ident('K', h.family)})")
        for l in m.lets:
            if l.family:
                dt = "np.int64" if l.type.startswith("index:") else ("np.bool_" if l.type == "bool" else "np.float64")
                body.append(f"{ident('tl', l.name)} = np.empty({ident('K', l.family)}, dtype={dt})")
        loop = ["st0 = I[r_state, r]"]
        for s in L.X:
            x = f"X[{s.index}, r]"
            loop.append(f"{ident('x', s.name)} = " + (f"{x} != 0.0" if s.dtype == "bool" else
                                                     f"int({x})" if s.dtype.startswith("index:") else x))
        for h in m.hormones:
            if not h.family:
                loop.append(f"{ident('hp', h.name)} = F[{ident('rh', h.name)}, r]")
        for mem in m.memories:
            arr = "I" if mem.type.startswith("index:") else "F"
            loop.append(f"{ident('m0', mem.name)} = {arr}[{ident('rm', mem.name)}, r]")
        for kind, name in self.order:
            loop += self.hormone(self.hormones[name]) if kind == "hormone" else self.let(self.lets[name])
        loop += self.transitions()
        for mem in m.memories:
            loop += self.memory(mem)
        late = Env(late=True)
        for k, o in enumerate(m.outputs):
            s, x = self.ex(o.expr, late)
            v = self.tmp("o")
            loop += [f"# {_where(o.span)} output {o.name}"] + s + [f"{v} = {self.to_float(x, o.expr)}"]
            loop += self.value_check(v, "output", o.name, o.span) + [f"O[{k}, r] = {v}"]
        for em in m.emits:
            row = ident("re", em.name)
            if em.family:
                k = self.tmp("k")
                s, x = self.ex(em.expr, late.bind(em.var, k))
                loop += [f"# {_where(em.span)} emit {em.name}", f"for {k} in range({ident('K', em.family)}):"] + \
                    _indent(s + [f"EN[{row} + {k}, r] = {self.to_float(x, em.expr)}"])
            else:
                s, x = self.ex(em.expr, late)
                loop += [f"# {_where(em.span)} emit {em.name}"] + s + [f"EN[{row}, r] = {self.to_float(x, em.expr)}"]
        loop.append("# write back")
        for h in m.hormones:
            if h.family:
                k = self.tmp("k")
                loop += [f"for {k} in range({ident('K', h.family)}):",
                         f"    F[{ident('rh', h.name)} + {k}, r] = {ident('th', h.name)}[{k}]"]
            else:
                loop.append(f"F[{ident('rh', h.name)}, r] = {ident('h', h.name)}")
        for mem in m.memories:
            arr = "I" if mem.type.startswith("index:") else "F"
            loop.append(f"{arr}[{ident('rm', mem.name)}, r] = {ident('m1', mem.name)}")
        for s in L.F:
            if s.kind == "prevlet":
                if s.family:
                    k = self.tmp("k")
                    loop += [f"for {k} in range({ident('K', s.family)}):",
                             f"    F[{ident('rp', s.name)} + {k}, r] = {ident('tl', s.name)}[{k}]"]
                else:
                    loop.append(f"F[{ident('rp', s.name)}, r] = {ident('l', s.name)}")
        loop.append("I[r_state, r] = st1")
        body += ["for r in range(n):"] + _indent(loop)
        return "\n".join(head + _indent(body)) + "\n"


def _indent(lines: list[str], n: int = 1) -> list[str]:
    pad = "    " * n
    return [pad + l for l in lines]


def _where(span) -> str:
    return f"{span.file}:{span.line}"


def generate(m: ir.Model, checked: bool = False) -> tuple[str, list]:
    g = Generator(m, checked)
    return g.generate(), g.spans
