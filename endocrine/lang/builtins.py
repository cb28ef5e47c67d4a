"""The one table of built-in functions: every stage reads it.

For each function (a :class:`Builtin`, as Brian2's ``DEFAULT_FUNCTIONS``): its arguments
(names, defaults, how many), its doc and signature (the editor shows them), where it may
appear (in constants or not), its meaning (:attr:`Builtin.ref`, a NumPy function over float64
arrays that the reference interpreter calls and constant folding evaluates), its interval rule
(for the analysis), how it moves with its arguments (for the graph's signs) and how the targets
compute it: a C99 math function (:attr:`Builtin.libm`) or a target-neutral body
(:attr:`Builtin.body`) that every target prints as a helper function (:mod:`.printer`). No
target names a builtin; :func:`register` adds one, and that is all a new builtin needs.

Edge cases are defined here, once, in IEEE arithmetic; the kernels, the reference and the
analysis' folding agree on them (``tests/test_builtins.py`` checks every target):

* ``clamp(x, lo, hi)`` is ``min(max(x, lo), hi)``: with ``lo > hi`` the result is ``hi``
  (as ``numpy.clip``); a NaN ``x`` passes through.
* ``min(a, b)`` is ``b if b < a else a`` (the first wins ties; a NaN first argument passes
  through, a NaN later one is ignored), left to right for more arguments; ``max`` likewise.
* ``sign(x)`` is 1, -1 or 0 (also for -0.0); ``sign(NaN)`` is NaN.
* ``exp`` overflows to infinity; ``log(0)`` is -infinity, ``log`` and ``sqrt`` of a negative
  number are NaN; ``floor`` of an infinity is that infinity.
* the parameter helpers divide in IEEE arithmetic (``relevance(n, 0, 1)`` is infinite), unlike
  the language's ``/``, which stops the tick with a division-by-zero error.
* ``random()`` is uniform on [0, 1), a function of the robot's seed, the tick and the call
  site only (:func:`uniform`); ``random_index(F)`` is ``min(floor(random() * K), K - 1)``.

>>> BUILTINS["clamp"].fold(5.0, 10.0, 1.0), BUILTINS["sign"].fold(-0.0), BUILTINS["log"].fold(0.0)
(1.0, 0.0, -inf)
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

INF = math.inf
Interval = tuple[float, float]
TOP: Interval = (-INF, INF)


# ---- the meanings (NumPy, elementwise on float64) -------------------------------------------
def _min2(a, b):
    return np.where(b < a, b, a)


def _max2(a, b):
    return np.where(b > a, b, a)


def _clamp(x, lo, hi):
    return _min2(_max2(x, lo), hi)


def _sign(x):
    return np.where(x > 0, 1.0, np.where(x < 0, -1.0, np.where(x == 0, 0.0, x)))


def _relevance(n, sat, fin):
    return np.power(fin / sat, 1.0 / n)


def _weight_for(sat, decay, max_stimulus):
    return sat * (1.0 - decay) / max_stimulus


def _base_for(settle, decay):
    return settle * (1.0 - decay)


def _fold_left(f2):
    def f(*args):
        out = args[0]
        for b in args[1:]:
            out = f2(out, b)
        return out
    return f


# ---- interval rules ----------------------------------------------------------------------------
def _iv_min(*a: Interval) -> Interval:
    return (min(x[0] for x in a), min(x[1] for x in a))


def _iv_max(*a: Interval) -> Interval:
    return (max(x[0] for x in a), max(x[1] for x in a))


def _iv_clamp(x, lo, hi):
    return _iv_min(_iv_max(x, lo), hi)


def _iv_abs(x):
    if x[0] >= 0:
        return x
    if x[1] <= 0:
        return (-x[1], -x[0])
    return (0.0, max(-x[0], x[1]))


def _iv_mono(f, lowest=-INF):
    """An increasing function defined from ``lowest`` (an argument range starting below it gives TOP)."""
    def rule(x):
        if x[0] < lowest:
            return TOP
        with np.errstate(all="ignore"):
            return (float(f(np.float64(x[0]))), float(f(np.float64(x[1]))))
    return rule


# ---- the bodies, in the lowering's target-neutral expressions (endocrine.lang.exprs) ---------------------------------
# A builtin that needs more than a library call is defined once as an expression over its
# arguments; every target prints it as a helper function in its own syntax (:mod:`.printer`).
def _lw():
    from endocrine.lang import exprs            # the lowering's expression nodes (endocrine.lang.exprs)
    return exprs


def arg(name: str):
    """A builtin's argument, inside its body."""
    return _lw().Sym("arg", name)


def num(v: float):
    return _lw().Lit(float(v), "float")


def _bin(op: str, type: str = "float"):
    def f(a, b):
        L = _lw()
        return L.Bin(op, a if not isinstance(a, (int, float)) else num(a), b if not isinstance(b, (int, float)) else num(b),
                     type)
    return f


lt, gt, eq = _bin("<", "bool"), _bin(">", "bool"), _bin("==", "bool")
add, sub, mul, div, power = _bin("+"), _bin("-"), _bin("*"), _bin("/"), _bin("**")


def when(c, a, b):
    """``a`` where ``c`` holds, else ``b``."""
    lit = lambda v: num(v) if isinstance(v, (int, float)) else v
    return _lw().Cond(c, lit(a), lit(b), "float")


def call(name: str, *args):
    """Another builtin, inside a body (it must come earlier in the table)."""
    return _lw().Call(name, tuple(args))


@dataclass(frozen=True)
class Builtin:
    """One built-in function: what every stage knows of it (Brian2's ``Function`` is the model).

    Exactly one of ``body`` and ``libm`` says how the targets compute it (``ref`` says what it
    means): ``libm`` names the C99 ``<math.h>`` function (IEEE) that every target has under
    that name (C ``exp``, NumPy/Numba ``np.exp``, JAX ``jnp.exp``); ``body`` builds, from
    the arguments (:func:`arg`), a target-neutral expression that each target prints as a
    helper function. Special builtins (``random``, ``in_state``) have neither: the lowering
    turns them into other nodes."""
    name: str
    params: tuple[str, ...]                 # argument names (for variadic: the first two)
    ref: Callable | None                    # the meaning, elementwise on float64 arrays (NumPy)
    doc: str
    body: Callable | None = None            # (argument expressions) -> expression, printed per target
    libm: str | None = None                 # or: the C99 math function of this name
    defaults: dict[str, float] = field(default_factory=dict)
    variadic: bool = False                  # min, max: two or more arguments
    const: bool = True                      # pure: may appear in constants (parameter defaults, ranges), folded
    interval: Callable | None = None        # intervals of the arguments -> interval of the result
    mono: str = "args"                      # "args": moves with every argument; "first": with the
                                            # first only (clamp); "none": unknown (helpers)
    helper: bool = False                    # named arguments allowed (relevance(n=..., sat=...))
    kind: str = "math"                      # math | helper | special
    forms: tuple[str, ...] = ()             # other ways to write it (min's reduction), for the editor

    @property
    def arity(self) -> tuple[int, int]:
        if self.variadic:
            return (2, 99)
        return (len(self.params) - len(self.defaults), len(self.params))

    @property
    def shape(self) -> str:
        if self.variadic:
            return f"{self.name}(a, b, ...)"
        return f"{self.name}({', '.join(self.params)})"

    @property
    def signature(self) -> str:
        """How it is written, defaults included: ``relevance(n, sat, fin=1)``; its other forms after ``|``."""
        if self.variadic:
            main = self.shape
        else:
            main = f"{self.name}({', '.join(p + (f'={self.defaults[p]:g}' if p in self.defaults else '') for p in self.params)})"
        if self.kind == "special" and self.params:
            main = f"{self.name}({', '.join(p.upper() for p in self.params)})"
        return "  |  ".join((main,) + self.forms)

    def expression(self):
        """The body over its own arguments (``None`` for a library function or a special one)."""
        return None if self.body is None else self.body(*(arg(p) for p in self.params))

    def fold(self, *args: float) -> float:
        """The value for constant arguments, exactly as the kernels compute it."""
        with np.errstate(all="ignore"):     # on arrays: NumPy's scalar power differs from C's pow
            return float(np.asarray(self.ref(*(np.array([a], dtype=np.float64) for a in args))).reshape(-1)[0])


def _b(name, params, ref, doc, **kw) -> Builtin:
    return Builtin(name, tuple(params), ref, doc, **kw)


_TABLE = [
    _b("min", ("a", "b"), _fold_left(_min2), "the smallest argument; the first wins ties; a NaN first argument passes through",
       body=lambda a, b: when(lt(b, a), b, a), variadic=True, interval=_iv_min,
       forms=("min(EXPR for v in SET, default=V)",)),
    _b("max", ("a", "b"), _fold_left(_max2), "the largest argument; the first wins ties; a NaN first argument passes through",
       body=lambda a, b: when(gt(b, a), b, a), variadic=True, interval=_iv_max,
       forms=("max(EXPR for v in SET, default=V)",)),
    _b("clamp", ("x", "low", "high"), _clamp, "min(max(x, low), high): high when low > high; NaN x passes through",
       body=lambda x, lo, hi: call("min", call("max", x, lo), hi), interval=_iv_clamp, mono="first"),
    _b("abs", ("x",), np.abs, "|x|", libm="fabs", interval=_iv_abs, mono="none"),
    _b("sign", ("x",), _sign, "1, -1 or 0 (also for -0.0); NaN for NaN",
       body=lambda x: when(gt(x, 0), 1, when(lt(x, 0), -1, when(eq(x, 0), 0, x))), interval=lambda x: (-1.0, 1.0)),
    _b("exp", ("x",), np.exp, "e ** x; infinity on overflow", libm="exp", interval=_iv_mono(np.exp)),
    _b("log", ("x",), np.log, "natural logarithm; log(0) = -infinity, NaN below 0", libm="log",
       interval=_iv_mono(np.log, 0.0)),
    _b("sqrt", ("x",), np.sqrt, "square root; NaN below 0", libm="sqrt", interval=_iv_mono(np.sqrt, 0.0)),
    _b("floor", ("x",), np.floor, "the largest whole number <= x (infinities and NaN pass through)", libm="floor",
       interval=_iv_mono(np.floor)),
    _b("relevance", ("n", "sat", "fin"), _relevance,
       "the decay whose relevance window is n ticks (thesis Eq. 3.4): it brings a hormone from sat down to fin "
       "in n ticks, (fin / sat) ** (1 / n), IEEE division",
       body=lambda n, sat, fin: power(div(fin, sat), div(1, n)),
       defaults={"fin": 1.0}, helper=True, kind="helper", mono="none"),
    _b("weight_for", ("sat", "decay", "max_stimulus"), _weight_for,
       "the weight at which a constant maximal stimulus just saturates (Eq. 4.5): sat * (1 - decay) / max_stimulus",
       body=lambda sat, decay, m: div(mul(sat, sub(1, decay)), m), helper=True, kind="helper", mono="none"),
    _b("base_for", ("settle", "decay"), _base_for, "the base that makes a hormone settle at settle: settle * (1 - decay)",
       body=lambda settle, decay: mul(settle, sub(1, decay)), helper=True, kind="helper", mono="none"),
    _b("random", (), None, "uniform on [0, 1): a deterministic stream per robot, tick and call site",
       const=False, interval=lambda: (0.0, 1.0), kind="special", mono="none"),
    _b("random_index", ("family",), None, "a uniform member of a family: min(floor(random() * K), K - 1)",
       const=False, kind="special", mono="none"),
    _b("in_state", ("state",), None, "whether the state machine is in a state (at the start of the tick)",
       const=False, kind="special", mono="none"),
]
BUILTINS: dict[str, Builtin] = {}
PURE: set[str] = set()                      # foldable, allowed in constants
HELPERS: dict[str, tuple] = {}              # named-argument builtins: name -> (params, defaults)


def register(b: Builtin) -> Builtin:
    """Add a builtin to the table: the front end, the analysis, the reference interpreter, every
    target and the editor take it from here (``tests/test_builtins.py`` adds one to prove it).
    A pure builtin needs ``ref`` and either ``body`` or ``libm``; a body may call only builtins
    registered before it (the targets define helpers in this order)."""
    if b.name in BUILTINS:
        raise ValueError(f"builtin '{b.name}' is already defined")
    if b.kind != "special":
        if b.ref is None or (b.body is None) == (b.libm is None):
            raise ValueError(f"builtin '{b.name}' needs a NumPy meaning (ref) and exactly one of body and libm")
        if b.body is not None:
            from endocrine.lang.exprs import Call, expr_nodes
            used = {n.func for n in expr_nodes(b.expression()) if isinstance(n, Call)}
            if used - set(BUILTINS):
                raise ValueError(f"builtin '{b.name}' calls {sorted(used - set(BUILTINS))}, not defined before it")
    BUILTINS[b.name] = b
    if b.const:
        PURE.add(b.name)
    if b.helper:
        HELPERS[b.name] = (b.params, b.defaults)
    return b


def unregister(name: str) -> None:
    """Remove a builtin (for tests that add one)."""
    BUILTINS.pop(name)
    PURE.discard(name)
    HELPERS.pop(name, None)


for _x in _TABLE:
    BUILTINS[_x.name] = _x                  # the shipped table (register checks bodies, which needs the lowering)
    if _x.const:
        PURE.add(_x.name)
    if _x.helper:
        HELPERS[_x.name] = (_x.params, _x.defaults)


def with_body() -> list[Builtin]:
    """The builtins each target defines as a helper function, in definition order."""
    return [b for b in BUILTINS.values() if b.body is not None]


# ---- the language's other call forms (syntax, not functions): their editor docs ----------------
FORMS: dict[str, tuple[str, str]] = {       # name -> (signature, doc)
    "sum": ("sum(EXPR for v in SET [where COND])", "the sum over received messages or a family"),
    "count": ("count(v in SET [where COND])", "how many messages or members pass"),
    "any": ("any(v in SET where COND)  |  any(COND for v in SET)", "some message or member passes"),
    "all": ("all(COND for v in SET)", "every message or member passes"),
    "argmax": ("argmax(EXPR for a in FAMILY)  |  argmax(NAME)", "the member with the largest value"),
    "argmin": ("argmin(EXPR for a in FAMILY)  |  argmin(NAME)", "the member with the smallest value"),
    "prev": ("prev(x)  |  prev(x[i])", "the previous tick's value of a hormone, derived value or memory"),
}


def docs() -> dict[str, tuple[str, str]]:
    """Every callable name's (signature, doc): the builtins from the table, then the forms."""
    return {**{n: (b.signature, b.doc) for n, b in BUILTINS.items()}, **FORMS}


def fold(name: str, *args: float) -> float:
    return BUILTINS[name].fold(*args)


# ---- binary operators in constants (the language's own arithmetic) ----------------------------
def fold_binary(op: str, a: float, b: float) -> float | None:
    """``a op b`` as the kernels compute it; None for a division by zero (an error there)."""
    if op == "/":
        return None if b == 0 else a / b
    if op in ("and", "or"):
        return float(bool(a) and bool(b)) if op == "and" else float(bool(a) or bool(b))
    with np.errstate(all="ignore"):
        return float(_BINARY[op](np.array([a], dtype=np.float64), np.array([b], dtype=np.float64))[0])


_BINARY = {"+": np.add, "-": np.subtract, "*": np.multiply, "**": np.power, "<": np.less, "<=": np.less_equal,
           ">": np.greater, ">=": np.greater_equal, "==": np.equal, "!=": np.not_equal}


# ---- the random numbers: splitmix64, once ------------------------------------------------------
# Every target prints these steps and constants (:meth:`.printer.Printer.random_helpers`); the
# simulator's engine (sim/engine/core.py) may import them for its own streams.
GOLDEN = 0x9E3779B97F4A7C15      # tick multiplier, and the robot-index offset of the seeding
SITE_MUL = 0xD6E8FEB86659FD93    # call-site multiplier
M1, M2 = 0xBF58476D1CE4E5B9, 0x94D049BB133111EB
SHIFTS = (30, 27, 31)
#: the finaliser, step by step on a uint64 ``z`` (wrapping): ``z ^= z >> s`` or ``z *= c``
MIX64_STEPS = (("xorshift", SHIFTS[0]), ("mul", M1), ("xorshift", SHIFTS[1]), ("mul", M2), ("xorshift", SHIFTS[2]))
UNIFORM_SHIFT = 11               # the 53 high bits of the mixed word make the double
MASK64 = (1 << 64) - 1
INV_2_53 = "(1.0 / 9007199254740992.0)"


def mix64_array(z: np.ndarray) -> np.ndarray:
    """splitmix64's finaliser on uint64 arrays (wrapping arithmetic): :data:`MIX64_STEPS`."""
    with np.errstate(over="ignore"):
        for op, v in MIX64_STEPS:
            z = z ^ (z >> np.uint64(v)) if op == "xorshift" else z * np.uint64(v)
        return z


def mix64(z: int) -> int:
    """The finaliser on a Python int."""
    return int(mix64_array(np.array([z & MASK64], dtype=np.uint64))[0])


def rand_index_body(u, k):
    """``random_index``'s member from a uniform ``u`` and the family's size ``k`` (an int), as
    every target prints it: ``min(floor(u * k), k - 1)`` (``u >= 0``: truncation is floor)."""
    L = _lw()
    i = L.Cast("int", L.Bin("*", u, L.Cast("float", k), "float"))
    last = L.Bin("-", k, L.Lit(1, "int"), "int")
    return L.Cond(L.Bin("<", i, last, "bool"), i, last, "int")


def uniform(seed: np.ndarray, tick: int, site: int) -> np.ndarray:
    """The random number of robots (by their int64 seeds) at a tick and call site, in [0, 1):
    ``(mix64(seed ^ mix64(tick * GOLDEN + site * SITE_MUL)) >> 11) / 2**53``."""
    s = np.asarray(seed).astype(np.int64).view(np.uint64)
    key = np.uint64((tick * GOLDEN + site * SITE_MUL) & MASK64)
    z = mix64_array(s ^ mix64_array(np.full_like(s, key)))
    return (z >> np.uint64(UNIFORM_SHIFT)).astype(np.float64) * (1.0 / 9007199254740992.0)


# ---- robot seeds: one derivation -----------------------------------------------------------------
#: numpy's SeedSequence constants (numpy/random/bit_generator.pyx), for targets that compute
#: replicate_seed themselves (the C target); Python calls numpy
SEEDSEQ = {"INIT_A": 0x43B0D7E5, "MULT_A": 0x931E8875, "INIT_B": 0x8B51F9DD, "MULT_B": 0x58F38DED,
           "MIX_MULT_L": 0xCA01F9DD, "MIX_MULT_R": 0x4973F715, "XSHIFT": 16}


def replicate_seed(seed: int, k: int) -> int:
    """Replicate k's base seed: numpy ``SeedSequence(seed, spawn_key=(k,))``'s first uint64."""
    return int(np.random.SeedSequence(seed, spawn_key=(k,)).generate_state(1, dtype=np.uint64)[0])


def robot_seed(base: int, i: int) -> int:
    """Robot i's stream seed from its replicate's base seed, as a signed int64:
    ``mix64(base ^ mix64(i + GOLDEN))``."""
    v = mix64(base ^ mix64(i + GOLDEN))
    return v - (1 << 64) if v >= (1 << 63) else v


def robot_seeds(seed: int, n_robots: int, replicates: int = 1, first: int = 0) -> np.ndarray:
    """The stream seeds (int64) of ``n_robots`` robots in each of replicates ``first`` ..
    ``first + replicates - 1`` of a run with this seed, replicate by replicate: robot i of
    replicate k gets ``robot_seed(replicate_seed(seed, k), i)``, independent of batching and
    order. The C target's ``<m>_replicate_robot_seed(seed, k, i)`` computes the same."""
    out = np.empty(replicates * n_robots, dtype=np.int64)
    for j in range(replicates):
        base = replicate_seed(seed, first + j)
        for i in range(n_robots):
            out[j * n_robots + i] = robot_seed(base, i)
    return out
