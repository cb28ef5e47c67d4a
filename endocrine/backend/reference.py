"""The reference interpreter: the meaning of a model, in plain NumPy, clear before fast.

It implements the kernel signature of :mod:`endocrine.backend.runtime` by walking the IR. Values are
evaluated over a *domain*: a set of robots (or, inside a reduction over ``received``, a set of
messages, each belonging to a receiving robot). ``if``, ``and``/``or``, ``when``/``unless`` and
``where`` evaluate their operands only where they are needed, exactly as compiled code does, so
the two agree even where an untaken branch would divide by zero.

One tick, for each robot (docs/language.md, "Semantics"):

1. hormones and derived values, in the dependency graph's order (a hormone's clauses read
   hormones at the previous tick; everything else reads this tick's values);
2. transitions: the first transition out of the current state whose guard holds;
3. memories: the first clause whose trigger fires (entry actions first);
4. outputs and emitted fields, from the new state and memories;
5. write back hormones, memories, state and the previous values of derived values.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from endocrine.lang import ir
from endocrine.lang.graph import build_graph, evaluation_order
from endocrine.lang.builtins import BUILTINS, uniform
from endocrine.backend.layout import Layout, hoisted_constants, layout_of, strip_key

__all__ = ["Reference", "reference_kernel", "uniform"]

@dataclass
class Domain:
    rows: np.ndarray                       # the robot each element belongs to
    edges: np.ndarray | None = None        # inside a reduction over received: the message index
    loops: dict = field(default_factory=dict)   # loop variable -> member index (int)
    msg_var: str | None = None

    def sub(self, mask: np.ndarray) -> "Domain":
        return Domain(self.rows[mask], None if self.edges is None else self.edges[mask], self.loops, self.msg_var)

    def with_loop(self, var: str, k: int) -> "Domain":
        return Domain(self.rows, self.edges, {**self.loops, var: k}, self.msg_var)

    @property
    def size(self) -> int:
        return len(self.rows)


def _num(x):
    x = np.asarray(x)
    return x.astype(np.float64) if x.dtype == bool else x


def _full(d: Domain, v, dtype=np.float64):
    return np.full(d.size, v, dtype=dtype)


class Tick:
    """All values of one robot batch during one tick."""

    def __init__(self, interp: "Reference", n, tick, P, F, I, X, EP, off, fam, mo, ms, md, mb):
        self.i, self.n, self.tick = interp, n, tick
        self.P, self.F, self.I, self.X, self.EP, self.off, self.fam = P, F, I, X, EP, off, fam
        self.mo, self.ms, self.md, self.mb = mo, ms, md, mb
        self.new: dict[str, np.ndarray] = {}       # hormones and lets computed this tick (n,) or (K, n)
        self.mem_new: dict[str, np.ndarray] = {}
        self.state0 = I[off[interp.state_slot]].copy()
        self.state1 = self.state0.copy()
        self.params = {name: float(P[k]) for k, name in enumerate(interp.layout.params)}

    # -- stored values --
    def rows_of(self, name: str, kind: str) -> np.ndarray:
        s = self.i.slots[(kind, name)]
        arr = {"F": self.F, "I": self.I, "E": self.EP}[s.array]
        start = int(self.off[s.index])
        k = int(self.fam[self.i.fam_index[s.family]]) if s.family else 1
        v = arr[start:start + k]
        return v if s.family else v[0]

    def family_size(self, fam: str) -> int:
        return int(self.fam[self.i.fam_index[fam]])


class Reference:
    """A kernel that interprets the IR (same signature as the compiled kernels)."""

    def __init__(self, model: ir.Model):
        self.m = model
        self.layout: Layout = layout_of(model)
        self.slots = {(s.kind, s.name): s for s in self.layout.slot_order()}
        self.fam_index = {f: k for k, f in enumerate(self.layout.families)}
        self.state_slot = self.layout.I[0].index
        self.seed_slot = self.layout.I[-1].index
        self.order = [n.split(":", 1) for n in evaluation_order(build_graph(model))]
        self.hormones = {h.name: h for h in model.hormones}
        self.lets = {l.name: l for l in model.lets}
        self.mems = {m.name: m for m in model.memories}
        self.state_ids = {s.name: k for k, s in enumerate(model.states)}
        self.const_ids = {strip_key(e): len(self.layout.params) + k for k, e in enumerate(hoisted_constants(model))}
        self._keys: dict[int, tuple] = {}
        self.inputs = {s.name: s.index for s in self.layout.X}
        self.emit_rows = {s.name: s for s in self.layout.E}

    # ---- the kernel ----
    def __call__(self, n, tick, P, F, I, X, O, EP, EN, off, fam, mo, ms, md, mb, err):
        with np.errstate(all="ignore"):
            t = Tick(self, n, tick, P, F, I, X, EP, off, fam, mo, ms, md, mb)
            everyone = Domain(np.arange(n))
            # 1. hormones and derived values in dependency order
            for kind, name in self.order:
                if kind == "hormone":
                    t.new[name] = self.hormone(self.hormones[name], t, everyone)
                else:
                    l = self.lets[name]
                    t.new[name] = self.per_member(l.family, l.var, t, everyone, lambda d: self.ev(l.expr, t, d))
            # 2. transitions
            fired = np.zeros(n, dtype=bool)
            for tr in self.m.transitions:
                here = (t.state0 == self.state_ids[tr.src]) & ~fired
                if not here.any():
                    continue
                d = everyone.sub(here)
                g = self.ev(tr.guard, t, d).astype(bool)
                go = d.rows[g]
                t.state1[go] = self.state_ids[tr.dst]
                fired[go] = True
            # 3. memories, from the start-of-tick values
            for mem in self.m.memories:
                old = self.read_memory(mem.name, t, everyone)
                new = old.astype(np.float64).copy()
                done = np.zeros(n, dtype=bool)
                for c in mem.clauses:
                    if c.trigger == "every":
                        trig = ~done
                    elif c.trigger == "enter":
                        trig = ~done & fired & (t.state1 == self.state_ids[c.state])
                    else:
                        trig = ~done
                        idx = np.nonzero(trig)[0]
                        cond = self.ev(c.cond, t, everyone.sub(trig)).astype(bool)
                        trig = np.zeros(n, dtype=bool)
                        trig[idx[cond]] = True
                    if trig.any():
                        new[trig] = _num(self.ev(c.expr, t, everyone.sub(trig)))
                        done |= trig
                t.mem_new[mem.name] = new
            # 4. outputs and emits see the new state and memories
            for k, o in enumerate(self.m.outputs):
                O[k] = _num(self.ev(o.expr, t, everyone, late=True))
            for em in self.m.emits:
                s = self.emit_rows[em.name]
                start = int(off[s.index])
                v = self.per_member(em.family, em.var, t, everyone, lambda d: self.ev(em.expr, t, d, late=True))
                if em.family:
                    EN[start:start + len(v)] = v
                else:
                    EN[start] = v
            # 5. write back
            for h in self.m.hormones:
                self.store(t, "hormone", h.name, t.new[h.name])
            for mem in self.m.memories:
                self.store(t, "memory", mem.name, t.mem_new[mem.name])
            for (kind, name), s in self.slots.items():
                if kind == "prevlet":
                    self.store(t, "prevlet", name, t.new[name])
            I[off[self.state_slot]] = t.state1
        return None

    def store(self, t: Tick, kind, name, value):
        s = self.slots[(kind, name)]
        arr = t.F if s.array == "F" else t.I
        start = int(t.off[s.index])
        if s.family:
            arr[start:start + len(value)] = value
        else:
            arr[start] = np.asarray(value).astype(arr.dtype) if arr.dtype.kind == "i" else value

    def per_member(self, family, var, t: Tick, d: Domain, fn):
        if not family:
            return _num(fn(d))
        return np.stack([_num(fn(d.with_loop(var, k))) for k in range(t.family_size(family))])

    def hormone(self, h: ir.Hormone, t: Tick, d: Domain):
        prev = t.rows_of(h.name, "hormone")

        def one(dk: Domain):
            k = dk.loops.get(h.var) if h.family else None
            p = prev[k] if k is not None else prev
            v = _num(self.ev(h.base, t, dk)) if h.base is not None else _full(dk, 0.0)
            v = v + _num(self.ev(h.decay, t, dk)) * p
            for term in h.terms:
                if term.cond is None:
                    x = _num(self.ev(term.expr, t, dk))
                else:
                    c = self.ev(term.cond, t, dk).astype(bool)
                    x = np.zeros(dk.size)
                    x[c] = _num(self.ev(term.expr, t, dk.sub(c)))
                v = v + x if term.sign > 0 else v - x
            lo, hi = _num(self.ev(h.lo, t, dk)), _num(self.ev(h.hi, t, dk))
            return BUILTINS["clamp"].ref(v, lo, hi)
        return self.per_member(h.family, h.var, t, d, one)

    def read_memory(self, name, t: Tick, d: Domain, late=False):
        if late:
            v = t.mem_new[name]
        else:
            v = t.rows_of(name, "memory")
        return v[d.rows]

    # ---- expressions ----
    def ev(self, e, t: Tick, d: Domain, late: bool = False):
        if isinstance(e, (ir.Num, ir.BoolConst)):
            key = None
        else:
            # the node's key, computed once per node (a model_dump and a json.dumps each time
            # was most of the interpreter's time); the node is kept so that its id stays its own
            seen = self._keys.get(id(e))
            if seen is None:
                seen = self._keys[id(e)] = (e, strip_key(e))
            key = seen[1]
        if key is not None and key in self.const_ids:
            return _full(d, float(t.P[self.const_ids[key]]))
        return getattr(self, "ev_" + e.kind)(e, t, d, late)

    def ev_num(self, e: ir.Num, t, d, late):
        return _full(d, e.value) if not e.type.startswith("index:") else _full(d, int(e.value), np.int64)

    def ev_bool(self, e: ir.BoolConst, t, d, late):
        return _full(d, e.value, bool)

    def index_of(self, e, t, d, late):
        return np.asarray(self.ev(e, t, d, late)).astype(np.int64)

    def ev_ref(self, e: ir.Ref, t: Tick, d: Domain, late):
        if e.target == "param":
            v = t.params[e.name]
            return _full(d, v, bool) if e.type == "bool" else _full(d, v)
        if e.target == "member":
            return _full(d, e.value, np.int64)
        if e.target == "loopvar":
            return _full(d, d.loops[e.name], np.int64)
        if e.target == "input":
            v = t.X[self.inputs[e.name]][d.rows]
            if e.type == "bool":
                return v != 0
            if e.type.startswith("index:"):
                return v.astype(np.int64)
            return v
        if e.target == "memory":
            v = self.read_memory(e.name, t, d, late=late and not e.prev)
            if e.type == "bool":
                return v != 0
            return v
        # hormones and derived values
        if e.target == "hormone" and e.prev:
            arr = t.rows_of(e.name, "hormone")
        elif e.target == "let" and e.prev:
            arr = t.rows_of(e.name, "prevlet")
        else:
            arr = t.new[e.name]
        if e.index is not None:
            idx = self.index_of(e.index, t, d, late)
            v = arr[idx, d.rows]
        else:
            v = arr[d.rows]
        if e.type == "bool":
            return v != 0
        if e.type.startswith("index:"):
            return v.astype(np.int64)
        return v

    def ev_field(self, e: ir.Field_, t: Tick, d: Domain, late):
        edges = d.edges
        if e.name == "distance":
            return t.md[edges]
        if e.name == "bearing":
            return t.mb[edges]
        s = self.emit_rows[e.name]
        start = int(t.off[s.index])
        src = t.ms[edges]
        row = start + (self.index_of(e.index, t, d, late) if e.index is not None else 0)
        v = t.EP[row, src]
        if e.type == "bool":
            return v != 0
        if e.type.startswith("index:"):
            return v.astype(np.int64)
        return v

    def ev_unary(self, e: ir.Unary, t, d, late):
        x = self.ev(e.operand, t, d, late)
        return ~x.astype(bool) if e.op == "not" else -_num(x)

    def ev_binary(self, e: ir.Binary, t, d, late):
        if e.op in ("and", "or"):
            a = self.ev(e.left, t, d, late).astype(bool)
            need = a if e.op == "and" else ~a
            out = a.copy()
            if need.any():
                out[need] = self.ev(e.right, t, d.sub(need), late).astype(bool)
            return out
        a, b = self.ev(e.left, t, d, late), self.ev(e.right, t, d, late)
        op = e.op
        if op in ("==", "!="):
            if a.dtype.kind in "iu" and b.dtype.kind in "iu":
                return (a == b) if op == "==" else (a != b)
        a, b = _num(a), _num(b)
        if op == "+":
            return a + b
        if op == "-":
            return a - b
        if op == "*":
            return a * b
        if op == "/":
            if np.any(b == 0):
                raise ZeroDivisionError(f"{_loc(e.right)}: division by zero")
            return a / b
        if op == "**":
            return np.power(a, b)
        return {"<": np.less, "<=": np.less_equal, ">": np.greater, ">=": np.greater_equal,
                "==": np.equal, "!=": np.not_equal}[op](a, b)

    def ev_if(self, e: ir.IfElse, t, d, late):
        c = self.ev(e.cond, t, d, late).astype(bool)
        a = self.ev(e.then, t, d.sub(c), late) if c.any() else None
        b = self.ev(e.other, t, d.sub(~c), late) if (~c).any() else None
        dtype = np.int64 if e.type.startswith("index:") else (bool if e.type == "bool" else np.float64)
        out = np.zeros(d.size, dtype=dtype)
        if a is not None:
            out[c] = a
        if b is not None:
            out[~c] = b
        return out

    def ev_call(self, e: ir.Call, t: Tick, d: Domain, late):
        f = e.func
        if f == "in_state":
            st = t.state1 if late else t.state0
            return st[d.rows] == self.state_ids[e.state]
        if f == "random":
            seeds = t.I[int(t.off[self.seed_slot])][d.rows]
            return uniform(seeds, t.tick, e.site)
        if f == "random_index":
            seeds = t.I[int(t.off[self.seed_slot])][d.rows]
            k = t.family_size(e.family)
            u = uniform(seeds, t.tick, e.site)
            return np.minimum(np.floor(u * k), k - 1).astype(np.int64)
        args = [_num(self.ev(a, t, d, late)) for a in e.args]
        return BUILTINS[f].ref(*args)       # the meaning, from the one table of builtins

    def ev_reduce(self, e: ir.Reduce, t: Tick, d: Domain, late):
        if e.source == "received":
            return self.reduce_messages(e, t, d, late)
        return self.reduce_family(e, t, d, late)

    def reduce_family(self, e: ir.Reduce, t: Tick, d: Domain, late):
        K = t.family_size(e.source)
        op = e.op
        acc = {"sum": np.zeros(d.size), "count": np.zeros(d.size), "any": np.zeros(d.size, bool),
               "all": np.ones(d.size, bool)}.get(op)
        best = np.zeros(d.size)
        arg = np.zeros(d.size, dtype=np.int64)
        seen = np.zeros(d.size, dtype=bool)
        for k in range(K):
            dk = d.with_loop(e.var, k)
            mask = self.ev(e.where, t, dk, late).astype(bool) if e.where is not None else np.ones(d.size, bool)
            if op == "count":
                acc = acc + mask
                continue
            v = np.zeros(d.size, dtype=bool if op in ("any", "all") else np.float64)
            if mask.any():
                v[mask] = self.ev(e.body, t, dk.sub(mask), late)
            if op == "sum":
                acc = acc + np.where(mask, _num(v), 0.0)
            elif op == "any":
                acc = acc | (mask & v.astype(bool))
            elif op == "all":
                acc = acc & (~mask | v.astype(bool))
            else:   # min max argmin argmax: the first best member wins ties
                v = _num(v)
                better = (v < best) if op in ("min", "argmin") else (v > best)
                take = mask & (~seen | better)
                best = np.where(take, v, best)
                arg = np.where(take, k, arg)
                seen |= mask
        if op in ("min", "max"):
            if e.default is not None:
                return np.where(seen, best, _num(self.ev(e.default, t, d, late)))
            return best
        if op in ("argmin", "argmax"):
            return arg
        return acc

    def reduce_messages(self, e: ir.Reduce, t: Tick, d: Domain, late):
        counts = t.mo[d.rows + 1] - t.mo[d.rows]
        owner = np.repeat(np.arange(d.size), counts)             # element of d receiving each message
        starts = np.repeat(t.mo[d.rows], counts)
        within = np.arange(len(owner)) - np.repeat(np.cumsum(counts) - counts, counts)
        edges = (starts + within).astype(np.int64)
        md = Domain(d.rows[owner], edges, d.loops, e.var)
        mask = self.ev(e.where, t, md, late).astype(bool) if e.where is not None else np.ones(len(edges), bool)
        op = e.op
        if op == "count":
            return np.bincount(owner[mask], minlength=d.size).astype(np.float64)
        if op == "any" and e.body is None:
            return np.bincount(owner[mask], minlength=d.size) > 0
        vals = self.ev(e.body, t, md.sub(mask), late)
        own = owner[mask]
        if op == "sum":
            return np.bincount(own, weights=_num(vals), minlength=d.size)
        if op == "any":
            return np.bincount(own[vals.astype(bool)], minlength=d.size) > 0
        if op == "all":
            return np.bincount(own[~vals.astype(bool)], minlength=d.size) == 0
        default = _num(self.ev(e.default, t, d, late))
        out = np.zeros(d.size)
        seen = np.zeros(d.size, dtype=bool)
        vals = _num(vals)
        for j in range(len(own)):          # sequential: the first best message wins, as compiled code
            r, v = own[j], vals[j]
            if not seen[r] or (v < out[r] if op == "min" else v > out[r]):
                out[r] = v
                seen[r] = True
        return np.where(seen, out, default)


def _loc(e) -> str:
    s = e.span
    return f"{s.file}:{s.line}:{s.col}"


def reference_kernel(model: ir.Model) -> Reference:
    return Reference(model)
