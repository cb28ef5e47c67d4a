"""Static analysis every hormone-system designer does by hand: settling points, relevance
windows, reachable ranges (does a hormone saturate? can it ever cross the threshold it is
compared with?), via constant folding and interval arithmetic over the declared input ranges.

>>> from endocrine.lang.frontend import check_text
>>> res = check_text('''model m host foraging
... input delivered: bool
... hormone hunger in 0..250 { base 0.005 decay 0.999 stimulus 5 * delivered }''')
>>> row = analyse(res.model, res.profile).hormones["hunger"]
>>> round(row.settling, 3), round(row.window), row.reach_hi
(5.0, 5519, 250.0)
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from endocrine.lang import ir
from endocrine.lang.builtins import BUILTINS, PURE, fold_binary
from endocrine.lang.profiles import Profile

INF = math.inf
Interval = tuple[float, float]
TOP: Interval = (-INF, INF)
BOOL: Interval = (0.0, 1.0)


def hull(*ivs: Interval) -> Interval:
    return (min(i[0] for i in ivs), max(i[1] for i in ivs))


def _mul(a: Interval, b: Interval) -> Interval:
    ps = []
    for x in a:
        for y in b:
            if (x == 0 and math.isinf(y)) or (y == 0 and math.isinf(x)):
                ps.append(0.0)
            else:
                ps.append(x * y)
    return (min(ps), max(ps))


def param_values(m: ir.Model, overrides: dict[str, float] | None = None) -> dict[str, float]:
    """Parameter values: defaults (which may use earlier parameters), then overrides."""
    vals: dict[str, float] = {}
    overrides = overrides or {}
    by_name = {p.name: p for p in m.params}
    deps = {p.name: [] if p.name in overrides else
            [x.name for x in ir.walk(p.default) if isinstance(x, ir.Ref) and x.target == "param"]
            for p in m.params}
    # each parameter after those its default reads (an iterative depth-first order, linear in
    # the model; a parameter on a cycle gets no value, E510 reports it)
    state: dict[str, int] = {}          # 1: being visited, 2: done
    for start in by_name:
        if start in state:
            continue
        stack = [(start, iter(deps[start]))]
        state[start] = 1
        while stack:
            name, it = stack[-1]
            nxt = next(it, None)
            if nxt is None:
                stack.pop()
                state[name] = 2
                if name in overrides:
                    vals[name] = float(overrides[name])
                else:
                    v = const_value(by_name[name].default, vals)
                    if v is not None:
                        vals[name] = v
                continue
            if nxt in by_name and nxt not in state:
                state[nxt] = 1
                stack.append((nxt, iter(deps[nxt])))
    return vals


def const_value(e, params: dict[str, float]) -> float | None:
    """Fold an expression of literals and parameters; None if it is not constant."""
    if isinstance(e, ir.Num):
        return e.value
    if isinstance(e, ir.BoolConst):
        return float(e.value)
    if isinstance(e, ir.Ref):
        if e.target == "param":
            return params.get(e.name)
        if e.target == "member":
            return float(e.value)
        return None
    if isinstance(e, ir.Unary):
        v = const_value(e.operand, params)
        if v is None:
            return None
        return -v if e.op == "neg" else float(not v)
    if isinstance(e, ir.Binary):
        a, b = const_value(e.left, params), const_value(e.right, params)
        if a is None or b is None:
            return None
        return fold_binary(e.op, a, b)
    if isinstance(e, ir.IfElse):
        c = const_value(e.cond, params)
        if c is None:
            return None
        return const_value(e.then if c else e.other, params)
    if isinstance(e, ir.Call) and e.func in PURE:
        args = [const_value(a, params) for a in e.args]
        if any(a is None for a in args):
            return None
        return BUILTINS[e.func].fold(*args)
    return None


def relevance(n: float, sat: float, fin: float = 1.0) -> float:
    """Decay from a relevance window (Eq. 3.4): ``(fin / sat) ** (1 / n)``."""
    return BUILTINS["relevance"].fold(n, sat, fin)


def weight_for(sat: float, decay: float, max_stimulus: float) -> float:
    """Weight that saturates only under constant maximal stimulus (Eq. 4.5)."""
    return BUILTINS["weight_for"].fold(sat, decay, max_stimulus)


def base_for(settle: float, decay: float) -> float:
    """Base increment giving a settling point: ``settle * (1 - decay)``."""
    return BUILTINS["base_for"].fold(settle, decay)


@dataclass
class HormoneRow:
    name: str
    lo: float | None
    hi: float | None
    decay: float | None
    base: float | None
    settling: float | None          # base / (1 - decay): where it rests with no stimulus
    window: float | None            # ticks to decay from saturation (hi) to 1
    reach_lo: float
    reach_hi: float                 # the largest value it can reach given the input ranges
    saturates: bool
    stimulus_hi: float              # the largest total stimulus in one tick
    thresholds: list[str] = field(default_factory=list)


@dataclass
class Analysis:
    params: dict[str, float]
    hormones: dict[str, HormoneRow]
    intervals: "IntervalEval"


class IntervalEval:
    """Interval of any expression, given input ranges and the reachable hormone ranges."""

    def __init__(self, m: ir.Model, profile: Profile | None, params: dict[str, float]):
        self.m, self.profile, self.params = m, profile, params
        self.h: dict[str, Interval] = {}
        for h in m.hormones:
            lo, hi = const_value(h.lo, params), const_value(h.hi, params)
            self.h[h.name] = (lo if lo is not None else -INF, hi if hi is not None else INF)
        self.lets = {l.name: l for l in m.lets}
        self.mems = {x.name: x for x in m.memories}
        self.emits = {x.name: x for x in m.emits}
        self.inputs = {x.name: x for x in m.inputs}
        self.busy: set[str] = set()
        # intervals of derived values, valid while the hormone ranges stay as they are
        self.memo: dict[str, Interval] = {}
        self.let_deps = {l.name: [x.name for x in ir.walk(l.expr) if isinstance(x, ir.Ref) and x.target == "let"]
                         for l in m.lets}
        msgs = profile.messages if profile else None
        self.max_msgs = float(msgs.max_neighbours) if msgs else 100.0
        self.distance = tuple(msgs.distance) if msgs else (0.0, INF)

    def family_size(self, fam: str) -> float:
        f = next((x for x in self.m.families if x.name == fam), None)
        if f is not None and f.members is not None:
            return float(len(f.members))
        if self.profile and fam in self.profile.families:
            return float(self.profile.families[fam].max_size)
        return INF

    def input_range(self, name: str) -> Interval:
        i = self.inputs.get(name)
        if i is None:
            return TOP
        if i.type == "bool":
            return BOOL
        if i.type.startswith("index:"):
            return (0.0, self.family_size(i.type[6:]) - 1)
        lo, hi = i.lo, i.hi
        if (lo is None or hi is None) and self.profile and name in self.profile.inputs:
            r = self.profile.inputs[name].range
            if r:
                lo = r[0] if lo is None else lo
                hi = r[1] if hi is None else hi
        return (lo if lo is not None else -INF, hi if hi is not None else INF)

    def set_hormone(self, name: str, iv: Interval) -> None:
        self.h[name] = iv
        self.memo.clear()

    def _let_iv(self, name: str) -> Interval:
        """A derived value's interval, memoised; the derived values it reads are evaluated
        first, in an iterative post-order, so a long chain of lets needs no deep recursion."""
        if name in self.memo:
            return self.memo[name]
        order, stack, seen = [], [(name, False)], set()
        while stack:
            n, done = stack.pop()
            if done:
                order.append(n)
                continue
            if n in seen or n in self.memo or n not in self.lets or "let:" + n in self.busy:
                continue
            seen.add(n)
            stack.append((n, True))
            stack.extend((d, False) for d in self.let_deps[n] if d not in seen and d not in self.memo)
        for n in order:
            if n in self.memo:
                continue
            key = "let:" + n
            self.busy.add(key)
            try:
                self.memo[n] = self._iv(self.lets[n].expr)
            finally:
                self.busy.discard(key)
        return self.memo.get(name, TOP)

    def __call__(self, e) -> Interval:
        try:
            r = self._iv(e)
        except (RecursionError, ArithmeticError, ValueError):
            return TOP
        return TOP if math.isnan(r[0]) or math.isnan(r[1]) else r

    def _iv(self, e) -> Interval:
        if isinstance(e, ir.Num):
            return (e.value, e.value)
        if isinstance(e, ir.BoolConst):
            return (float(e.value),) * 2
        if e.type == "bool":
            v = const_value(e, self.params)
            return (v, v) if v is not None else BOOL
        if e.type.startswith("index:"):
            v = const_value(e, self.params)
            return (v, v) if v is not None else (0.0, self.family_size(e.type[6:]) - 1)
        v = const_value(e, self.params)
        if v is not None:
            return (v, v)
        if isinstance(e, ir.Ref):
            if e.target == "input":
                return self.input_range(e.name)
            if e.target == "hormone":
                return self.h.get(e.name, TOP)
            if e.target == "let":
                if "let:" + e.name in self.busy or e.name not in self.lets:
                    return TOP
                return self._let_iv(e.name)
            if e.target == "memory":
                key = "mem:" + e.name
                mem = self.mems.get(e.name)
                if mem is None or key in self.busy:
                    return TOP
                self.busy.add(key)
                try:
                    return hull(self._iv(mem.init), *[self._iv(c.expr) for c in mem.clauses])
                finally:
                    self.busy.discard(key)
            return TOP
        if isinstance(e, ir.Field_):
            if e.name == "distance":
                return self.distance
            if e.name == "bearing":
                return (-math.pi, math.pi)
            em = self.emits.get(e.name)
            key = "emit:" + e.name
            if em is None or key in self.busy:
                return TOP
            self.busy.add(key)
            try:
                return self._iv(em.expr)
            finally:
                self.busy.discard(key)
        if isinstance(e, ir.Unary):
            a = self._iv(e.operand)
            return (-a[1], -a[0])
        if isinstance(e, ir.Binary):
            a, b = self._iv(e.left), self._iv(e.right)
            if e.op == "+":
                return (a[0] + b[0], a[1] + b[1])
            if e.op == "-":
                return (a[0] - b[1], a[1] - b[0])
            if e.op == "*":
                return _mul(a, b)
            if e.op == "/":
                if not (b[0] > 0 or b[1] < 0):      # contains 0, or is not a number (inf - inf)
                    return TOP
                return _mul(a, (1 / b[1], 1 / b[0]))
            return TOP
        if isinstance(e, ir.IfElse):
            return hull(self._iv(e.then), self._iv(e.other))
        if isinstance(e, ir.Call):
            rule = BUILTINS[e.func].interval
            if rule is None:
                return TOP
            return rule(*[self._iv(a) for a in e.args])
        if isinstance(e, ir.Reduce):
            n = self.max_msgs if e.source == "received" else self.family_size(e.source)
            if e.op == "count":
                return (0.0, n)
            body = self._iv(e.body) if e.body is not None else BOOL
            if e.op == "sum":
                # k terms, k in [0, n] for messages or a filtered family, [1, n] for a whole family
                k_lo = 0.0 if (e.source == "received" or e.where is not None) else 1.0
                ends = [k * b for k in (k_lo, n) for b in body if not (k == 0 or math.isinf(k) and b == 0)]
                ends += [0.0] if k_lo == 0 else []
                return (min(ends), max(ends))
            if e.op in ("min", "max"):
                if e.default is not None:
                    return hull(body, self._iv(e.default))
                return body
            return TOP
        return TOP


def analyse(m: ir.Model, profile: Profile | None, overrides: dict[str, float] | None = None) -> Analysis:
    params = param_values(m, overrides)
    iv = IntervalEval(m, profile, params)
    rows: dict[str, HormoneRow] = {}
    for _ in range(30):   # shrink the hormone ranges to what they can reach; monotone
        changed = False
        for h in m.hormones:
            lo_d, hi_d = (const_value(h.lo, params), const_value(h.hi, params))
            lo_d = -INF if lo_d is None else lo_d
            hi_d = INF if hi_d is None else hi_d
            lam = const_value(h.decay, params)
            lam_iv = (lam, lam) if lam is not None else iv(h.decay)
            base_iv = iv(h.base) if h.base is not None else (0.0, 0.0)
            s_lo, s_hi = base_iv
            for t in h.terms:
                x = iv(t.expr)
                x = (-x[1], -x[0]) if t.sign < 0 else x
                if t.cond is not None:
                    x = hull(x, (0.0, 0.0))
                s_lo, s_hi = s_lo + x[0], s_hi + x[1]
            init = const_value(h.init, params) if h.init is not None else lo_d
            init = lo_d if init is None else init
            if lam_iv[0] is not None and 0 < lam_iv[0] and lam_iv[1] < 1:
                l_hi = lam_iv[1]
                r_hi = s_hi / (1 - l_hi) if s_hi > 0 else s_hi / (1 - lam_iv[0]) if s_hi > -INF else -INF
                r_lo = s_lo / (1 - lam_iv[0]) if s_lo < 0 else s_lo / (1 - l_hi) if s_lo < INF else INF
                r_hi, r_lo = max(r_hi, init), min(r_lo, init)
            else:
                r_hi = INF if s_hi > 0 else init
                r_lo = -INF if s_lo < 0 else init
            r_hi = min(max(r_hi, lo_d), hi_d)
            r_lo = max(min(r_lo, hi_d), lo_d)
            new = (r_lo, r_hi)
            if iv.h.get(h.name) != new:
                if h.name in iv.h and (new[0] < iv.h[h.name][0] - 1e-12 or new[1] > iv.h[h.name][1] + 1e-12):
                    new = hull(new, iv.h[h.name])   # keep the iteration monotone
                if iv.h.get(h.name) != new:
                    iv.set_hormone(h.name, new)
                    changed = True
            base_c = const_value(h.base, params) if h.base is not None else 0.0
            settle = None
            if lam is not None and base_c is not None and lam < 1:
                settle = base_c / (1 - lam)
            window = None
            if lam is not None and 0 < lam < 1 and hi_d not in (INF,) and hi_d > 1:
                window = math.log(1.0 / hi_d) / math.log(lam)
            rows[h.name] = HormoneRow(name=h.name, lo=lo_d, hi=hi_d, decay=lam, base=base_c, settling=settle,
                                      window=window, reach_lo=iv.h[h.name][0], reach_hi=iv.h[h.name][1],
                                      saturates=iv.h[h.name][1] >= hi_d - 1e-9 and hi_d < INF,
                                      stimulus_hi=s_hi)
        if not changed:
            break
    return Analysis(params=params, hormones=rows, intervals=iv)


def comparisons(m: ir.Model):
    """(owner, comparison node) for every <, <=, >, >= in guards, conditions and values."""
    for owner, role, e in ir.model_exprs(m):
        for n in ir.walk(e):
            if isinstance(n, ir.Binary) and n.op in ("<", "<=", ">", ">="):
                yield owner, role, n
