"""One meaning per builtin: every target, the reference and constant folding agree with the
table (endocrine/lang/builtins.py) on the edge cases (NaN, infinities, -0.0, lo > hi)."""
import itertools
import math

import numpy as np
import pytest

import endocrine
from endocrine.lang.analysis import IntervalEval, const_value
from endocrine.backend import registry
from endocrine.lang.builtins import BUILTINS, fold_binary
from endocrine.backend.runtime import Messages
from endocrine.backend.targets import make_controller

SPECIAL = [-np.inf, -1000.0, -2.5, -1.0, -0.0, 0.0, 0.5, 1.0, 2.0, 1000.0, np.inf, np.nan]
CALLS = {   # output name -> (builtin, arguments)
    "o_min": ("min", "a, b"), "o_min3": ("min", "a, b, c"), "o_max": ("max", "a, b"), "o_max3": ("max", "a, b, c"),
    "o_clamp": ("clamp", "a, b, c"), "o_abs": ("abs", "a"), "o_sign": ("sign", "a"), "o_exp": ("exp", "a"),
    "o_log": ("log", "a"), "o_sqrt": ("sqrt", "a"), "o_floor": ("floor", "a"),
    "o_relevance": ("relevance", "a, b, c"), "o_weight_for": ("weight_for", "a, b, c"), "o_base_for": ("base_for", "a, b"),
}
MODEL = "model edges\n" + "".join(f"input {x}: float\n" for x in "abc") + \
    "".join(f"output {o} = {f}({args})\n" for o, (f, args) in CALLS.items())
CONST_MODEL = "model edges_const\n" + "".join(f"param p{x} = 0\n" for x in "abc") + \
    "".join(f"output {o} = {f}({args.replace('a', 'pa').replace('b', 'pb').replace('c', 'pc')})\n"
            for o, (f, args) in CALLS.items())


def available_targets():
    out = []
    for name in registry.runnable():
        t = registry.get(name)
        why = t.missing() if t.missing else None
        out.append(pytest.param(name, marks=pytest.mark.skip(reason=why)) if why else name)
    return out


@pytest.fixture(autouse=True)
def private_cache(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("ENDOCRINE_CACHE_DIR", str(tmp_path_factory.getbasetemp() / "kernel-cache"))


def expected(grid):
    out = {}
    with np.errstate(all="ignore"):
        for o, (f, args) in CALLS.items():
            cols = [grid["abc".index(x)] for x in args.split(", ")]
            out[o] = BUILTINS[f].ref(*cols)
    return out


def same(a, b):
    """Equal, both NaN, or (exp, log, pow: the C library's last bit) within 1e-14 relative."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    with np.errstate(invalid="ignore"):
        close = np.isfinite(a) & np.isfinite(b) & (np.abs(a - b) <= 1e-14 * np.maximum(np.abs(a), np.abs(b)))
    return (np.isnan(a) & np.isnan(b)) | (a == b) | close


@pytest.mark.parametrize("target", available_targets())
def test_every_builtin_at_its_edges_on_every_target(target):
    m = endocrine.check_text(MODEL, "edges.endo").model
    ctl = make_controller(m, target)
    grid = np.array(list(itertools.product(SPECIAL, repeat=3))).T.copy()     # (3, 1728), NaN and infinities
    n = grid.shape[1]
    st = ctl.init(n)
    O = np.zeros((len(ctl.layout.O), n))
    ctl.raw_step(st, grid, O, Messages.none(n))        # raw: past the input checks, to reach NaN and inf
    want = expected(grid)
    for s in ctl.layout.O:
        ok = same(O[s.index], want[s.name])
        bad = np.nonzero(~ok)[0]
        assert ok.all(), f"{target}: {s.name}{tuple(grid[:, bad[0]])} = {O[s.index][bad[0]]}, table says {want[s.name][bad[0]]}"


def test_folding_agrees_with_the_kernels():
    """clamp(p, 10, 1) with a parameter is what clamp(x, 10, 1) with an input is (issue 13)."""
    m = endocrine.check_text(CONST_MODEL, "edges_const.endo").model
    ctl = make_controller(m, "numba")
    finite = [-2.5, -1.0, 0.0, 0.5, 2.0, 1000.0]
    for vals in itertools.product(finite, repeat=3):
        ctl.set_params(dict(zip(("pa", "pb", "pc"), vals)))
        st = ctl.init(1)
        out = ctl.step(st, {})
        want = expected(np.array(vals).reshape(3, 1))
        for o in CALLS:
            assert same(out[o], want[o]).all(), (o, vals, out[o], want[o])
            f, args = CALLS[o]
            folded = BUILTINS[f].fold(*[vals["abc".index(x)] for x in args.split(", ")])
            assert same(folded, want[o]).all(), (o, vals, folded)
    res = endocrine.check_text("model k\nparam p = 5\noutput y = clamp(p, 10, 1)\n", "k.endo")
    assert const_value(res.model.outputs[0].expr, {"p": 5.0}) == 1.0


def test_interval_rules_contain_every_value():
    rng = np.random.default_rng(3)
    for name, b in BUILTINS.items():
        if b.interval is None or b.kind == "special":
            continue
        k = 3 if b.variadic else len(b.params)
        for _ in range(50):
            ivs = [tuple(sorted(rng.uniform(-5, 5, 2))) for _ in range(k)]
            lo, hi = b.interval(*ivs)
            xs = [rng.uniform(a, c, 200) for a, c in ivs]
            with np.errstate(all="ignore"):
                v = b.ref(*xs)
            v = v[~np.isnan(v)]
            assert np.all((v >= lo - 1e-9) & (v <= hi + 1e-9)), (name, ivs, (lo, hi), v.min(), v.max())


def test_power_in_constants_is_ieee():
    assert np.isnan(fold_binary("**", -8.0, 1 / 3)) and fold_binary("**", 0.0, -1.0) == np.inf
    assert fold_binary("/", 1.0, 0.0) is None          # the language's division stops with an error


def test_the_table_is_what_the_front_end_knows():
    from typing import get_args
    from endocrine.lang import ir
    from endocrine.lang.resolve import FUNCTIONS
    assert set(BUILTINS) == set(get_args(ir.CallFn))
    assert set(BUILTINS) <= set(FUNCTIONS)
    m = endocrine.check_text("model k\ninput x: float in 2..3\nlet y = clamp(x, 10, 1)\n", "k.endo").model
    assert IntervalEval(m, None, {})(m.lets[0].expr) == (1.0, 1.0)


NAN, INF_ = float("nan"), float("inf")
# Written by hand from the table's documented edge cases (the module docstring), not computed
# from it: this is what keeps the reference target's rows and the folding honest, since the
# test above compares them with the table itself.
DOCUMENTED = [
    ("min", (1.0, 2.0), 1.0), ("min", (NAN, 1.0), NAN), ("min", (1.0, NAN), 1.0), ("min", (-0.0, 0.0), -0.0),
    ("min", (0.0, -0.0), 0.0), ("min", (3.0, -INF_, 2.0), -INF_), ("max", (NAN, 1.0), NAN), ("max", (1.0, NAN), 1.0),
    ("max", (-0.0, 0.0), -0.0), ("max", (1.0, 5.0, 3.0), 5.0), ("clamp", (5.0, 10.0, 1.0), 1.0),
    ("clamp", (NAN, 0.0, 1.0), NAN), ("clamp", (-3.0, 0.0, 1.0), 0.0), ("clamp", (INF_, 0.0, 1.0), 1.0),
    ("sign", (-0.0,), 0.0), ("sign", (-2.5,), -1.0), ("sign", (INF_,), 1.0), ("sign", (NAN,), NAN),
    ("exp", (1000.0,), INF_), ("exp", (-INF_,), 0.0), ("log", (0.0,), -INF_), ("log", (-1.0,), NAN),
    ("sqrt", (-1.0,), NAN), ("sqrt", (4.0,), 2.0), ("floor", (-INF_,), -INF_), ("floor", (-2.5,), -3.0),
    ("abs", (-0.0,), 0.0), ("relevance", (2.0, 0.0, 1.0), INF_), ("relevance", (2.0, 100.0, 1.0), 0.1),
    ("weight_for", (10.0, 0.9, 2.0), 0.5), ("base_for", (10.0, 0.9), 1.0),
]


def _same_bits(a: float, b: float) -> bool:
    if math.isnan(b):
        return math.isnan(a)
    return a == b and math.copysign(1.0, a) == math.copysign(1.0, b) or abs(a - b) <= 1e-14 * abs(b)


@pytest.mark.parametrize("target", available_targets())
def test_documented_edge_cases_on_every_target(target):
    """Each documented edge case, on every target (the reference included) and in folding."""
    lines = "".join(f"output o{k} = {f}({', '.join(f'i{k}_{j}' for j in range(len(a)))})\n"
                    for k, (f, a, _) in enumerate(DOCUMENTED))
    inputs = "".join(f"input i{k}_{j}: float\n" for k, (_, a, _) in enumerate(DOCUMENTED) for j in range(len(a)))
    m = endocrine.check_text("model documented\n" + inputs + lines, "documented.endo").model
    ctl = make_controller(m, target)
    X = np.zeros((len(ctl.layout.X), 1))
    for k, (_, args, _) in enumerate(DOCUMENTED):
        for j, v in enumerate(args):
            X[next(s.index for s in ctl.layout.X if s.name == f"i{k}_{j}"), 0] = v
    O = np.zeros((len(ctl.layout.O), 1))
    ctl.raw_step(ctl.init(1), X, O, Messages.none(1))
    for k, (f, args, want) in enumerate(DOCUMENTED):
        got = float(O[next(s.index for s in ctl.layout.O if s.name == f"o{k}"), 0])
        assert _same_bits(got, want), f"{target}: {f}{args} = {got}, documented {want}"
        assert _same_bits(BUILTINS[f].fold(*args), want), f"fold: {f}{args} = {BUILTINS[f].fold(*args)}, documented {want}"
