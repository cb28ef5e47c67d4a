"""The one table of built-in functions: every stage reads it.

For each function: its arguments (names, defaults, how many), where it may appear (in
constants or not), its meaning (:attr:`Builtin.ref`, a NumPy function over float64 arrays
that the reference interpreter calls and constant folding evaluates), its interval rule (for
the analysis), how it moves with its arguments (for the graph's signs) and how each target
spells it (:attr:`Builtin.spell`, a format string over the printed arguments; ``{p}`` is the
target's helper prefix).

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


@dataclass(frozen=True)
class Builtin:
    name: str
    params: tuple[str, ...]                 # argument names (for variadic: the first two)
    ref: Callable                           # the meaning, elementwise on float64 arrays
    doc: str
    spell: dict[str, str]                   # target -> format string over {0}, {1}, ... and {p}
    defaults: dict[str, float] = field(default_factory=dict)
    variadic: bool = False                  # min, max: two or more arguments
    const: bool = True                      # may appear in constants (parameter defaults, ranges)
    interval: Callable | None = None        # intervals of the arguments -> interval of the result
    mono: str = "args"                      # "args": moves with every argument; "first": with the
                                            # first only (clamp); "none": unknown (helpers)
    helper: bool = False                    # named arguments allowed (relevance(n=..., sat=...))
    kind: str = "math"                      # math | helper | special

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

    def fold(self, *args: float) -> float:
        """The value for constant arguments, exactly as the kernels compute it."""
        with np.errstate(all="ignore"):     # on arrays: NumPy's scalar power differs from C's pow
            return float(np.asarray(self.ref(*(np.array([a], dtype=np.float64) for a in args))).reshape(-1)[0])


def _b(name, params, ref, doc, spell, **kw) -> Builtin:
    return Builtin(name, tuple(params), ref, doc, spell, **kw)


_TABLE = [
    _b("min", ("a", "b"), _fold_left(_min2), "the smallest argument; the first wins ties; a NaN first argument passes through",
       {"numba": "_min({0}, {1})", "c": "{p}_min({0}, {1})", "jax": "_min({0}, {1})"},
       variadic=True, interval=_iv_min),
    _b("max", ("a", "b"), _fold_left(_max2), "the largest argument; the first wins ties; a NaN first argument passes through",
       {"numba": "_max({0}, {1})", "c": "{p}_max({0}, {1})", "jax": "_max({0}, {1})"},
       variadic=True, interval=_iv_max),
    _b("clamp", ("x", "low", "high"), _clamp, "min(max(x, low), high): high when low > high; NaN x passes through",
       {"numba": "_clamp({0}, {1}, {2})", "c": "{p}_clamp({0}, {1}, {2})", "jax": "_clamp({0}, {1}, {2})"},
       interval=_iv_clamp, mono="first"),
    _b("abs", ("x",), np.abs, "|x|", {"numba": "abs({0})", "c": "fabs({0})", "jax": "jnp.abs({0})"},
       interval=_iv_abs, mono="none"),
    _b("sign", ("x",), _sign, "1, -1 or 0 (also for -0.0); NaN for NaN",
       {"numba": "_sign({0})", "c": "{p}_sign({0})", "jax": "_sign({0})"}, interval=lambda x: (-1.0, 1.0)),
    _b("exp", ("x",), np.exp, "e ** x; infinity on overflow",
       {"numba": "math.exp({0})", "c": "exp({0})", "jax": "jnp.exp({0})"}, interval=_iv_mono(np.exp)),
    _b("log", ("x",), np.log, "natural logarithm; log(0) = -infinity, NaN below 0",
       {"numba": "math.log({0})", "c": "log({0})", "jax": "jnp.log({0})"}, interval=_iv_mono(np.log, 0.0)),
    _b("sqrt", ("x",), np.sqrt, "square root; NaN below 0",
       {"numba": "math.sqrt({0})", "c": "sqrt({0})", "jax": "jnp.sqrt({0})"}, interval=_iv_mono(np.sqrt, 0.0)),
    _b("floor", ("x",), np.floor, "the largest whole number <= x (infinities and NaN pass through)",
       {"numba": "np.floor({0})", "c": "floor({0})", "jax": "jnp.floor({0})"}, interval=_iv_mono(np.floor)),
    _b("relevance", ("n", "sat", "fin"), _relevance,
       "the decay whose relevance window is n ticks (Eq. 3.4): (fin / sat) ** (1 / n), IEEE division",
       {"numba": "np.power({2} / {1}, 1.0 / {0})", "c": "pow({2} / {1}, 1.0 / {0})",
        "jax": "jnp.power({2} / {1}, 1.0 / {0})"},
       defaults={"fin": 1.0}, helper=True, kind="helper", mono="none"),
    _b("weight_for", ("sat", "decay", "max_stimulus"), _weight_for,
       "the weight that saturates only under constant maximal stimulus (Eq. 4.5): sat * (1 - decay) / max_stimulus",
       {"numba": "({0} * (1.0 - {1}) / {2})", "c": "({0} * (1.0 - {1}) / {2})", "jax": "({0} * (1.0 - {1}) / {2})"},
       helper=True, kind="helper", mono="none"),
    _b("base_for", ("settle", "decay"), _base_for, "the base increment giving a settling point: settle * (1 - decay)",
       {"numba": "({0} * (1.0 - {1}))", "c": "({0} * (1.0 - {1}))", "jax": "({0} * (1.0 - {1}))"},
       helper=True, kind="helper", mono="none"),
    _b("random", (), None, "uniform on [0, 1): a function of the robot's seed, the tick and the call site",
       {}, const=False, interval=lambda: (0.0, 1.0), kind="special", mono="none"),
    _b("random_index", ("family",), None, "a uniform member of a family: min(floor(random() * K), K - 1)",
       {}, const=False, kind="special", mono="none"),
    _b("in_state", ("state",), None, "whether the robot is in a state", {}, const=False, kind="special", mono="none"),
]
BUILTINS: dict[str, Builtin] = {b.name: b for b in _TABLE}
PURE = {n for n, b in BUILTINS.items() if b.const}           # foldable, allowed in constants
HELPERS = {n: (b.params, b.defaults) for n, b in BUILTINS.items() if b.helper}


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
GOLDEN = 0x9E3779B97F4A7C15      # tick multiplier, and the robot-index offset of the seeding
SITE_MUL = 0xD6E8FEB86659FD93    # call-site multiplier
M1, M2 = 0xBF58476D1CE4E5B9, 0x94D049BB133111EB
SHIFTS = (30, 27, 31)
MASK64 = (1 << 64) - 1
INV_2_53 = "(1.0 / 9007199254740992.0)"


def mix64_array(z: np.ndarray) -> np.ndarray:
    """splitmix64's finaliser on uint64 arrays (wrapping arithmetic): the one definition;
    the targets print it from the constants above."""
    with np.errstate(over="ignore"):
        z = z ^ (z >> np.uint64(SHIFTS[0]))
        z = z * np.uint64(M1)
        z = z ^ (z >> np.uint64(SHIFTS[1]))
        z = z * np.uint64(M2)
        return z ^ (z >> np.uint64(SHIFTS[2]))


def mix64(z: int) -> int:
    """The finaliser on a Python int."""
    return int(mix64_array(np.array([z & MASK64], dtype=np.uint64))[0])


def uniform(seed: np.ndarray, tick: int, site: int) -> np.ndarray:
    """The random number of robots (by their int64 seeds) at a tick and call site, in [0, 1):
    ``(mix64(seed ^ mix64(tick * GOLDEN + site * SITE_MUL)) >> 11) / 2**53``."""
    s = np.asarray(seed).astype(np.int64).view(np.uint64)
    key = np.uint64((tick * GOLDEN + site * SITE_MUL) & MASK64)
    z = mix64_array(s ^ mix64_array(np.full_like(s, key)))
    return (z >> np.uint64(11)).astype(np.float64) * (1.0 / 9007199254740992.0)


def robot_seed(base: int, i: int) -> int:
    """Robot i's stream seed from its replicate's base seed, as a signed int64."""
    v = mix64(base ^ mix64(i + GOLDEN))
    return v - (1 << 64) if v >= (1 << 63) else v
