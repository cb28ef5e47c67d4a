"""One meaning per builtin: every compiled target (its rendering of the table's body or library
function, compiled and run), the reference interpreter and constant folding agree with the
table's NumPy meaning (endocrine/lang/builtins.py) on the edge cases (NaN, infinities, -0.0,
ties, lo > hi, huge whole numbers); a builtin added to the table works everywhere."""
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

SPECIAL = [-np.inf, -2.0**63, -1000.0, -2.5, -1.0, -0.0, 0.0, 5e-324, 0.5, 0.49999999999999994, 1.0, 2.0, 1000.0,
           2.0**53, 2.0**53 + 2, 1e300, np.inf, np.nan]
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


def available_targets(compiled: bool = False):
    """Every target (with ``compiled``: those that print the table, not the reference interpreter,
    which calls the table's NumPy meaning itself); a missing one (no jax, no C compiler) skipped."""
    out = []
    for name in registry.runnable():
        if compiled and name == "reference":
            continue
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
    """Equal (a zero's sign too), both NaN, or (exp, log, pow: the C library's last bit) within
    1e-14 relative."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    with np.errstate(invalid="ignore"):
        close = np.isfinite(a) & np.isfinite(b) & (a != 0) & (np.abs(a - b) <= 1e-14 * np.maximum(np.abs(a), np.abs(b)))
    return (np.isnan(a) & np.isnan(b)) | ((a == b) & (np.signbit(a) == np.signbit(b))) | close


@pytest.mark.parametrize("target", available_targets(compiled=True))
def test_every_builtin_at_its_edges_on_every_target(target):
    """The target's rendering, compiled (Numba, gcc, JAX) and run, against the NumPy meaning."""
    m = endocrine.check_text(MODEL, "edges.endo").model
    ctl = make_controller(m, target)
    grid = np.array(list(itertools.product(SPECIAL, repeat=3))).T.copy()     # (3, 5832), NaN and infinities
    n = grid.shape[1]
    st = ctl.init(n)
    O = np.zeros((len(ctl.layout.O), n))
    ctl.raw_step(st, grid, O, Messages.none(n))        # raw: past the input checks, to reach NaN and inf
    want = expected(grid)
    # XLA on CPU may flush subnormals to zero, in and out (some operations do, fabs does not:
    # documented in backend/jax.py): there, a result as if they were zero is right too
    ftz = lambda v: np.where(np.abs(v) < np.finfo(np.float64).tiny, np.copysign(0.0, v), v)
    flushed = {o: ftz(v) for o, v in expected(ftz(grid)).items()} if target == "jax" else want
    for s in ctl.layout.O:
        ok = same(O[s.index], want[s.name]) | same(O[s.index], flushed[s.name])
        bad = np.nonzero(~ok)[0]
        assert ok.all(), f"{target}: {s.name}{tuple(grid[:, bad[0]])} = {O[s.index][bad[0]]}, table says {want[s.name][bad[0]]}"


def test_folding_agrees_with_the_kernels():
    """clamp(p, 10, 1) with a parameter is what clamp(x, 10, 1) with an input is (issue 13):
    the folded constants (the table's NumPy meaning, in Python) against the Numba kernel's
    rendering of the same calls on inputs."""
    kernel = make_controller(endocrine.check_text(MODEL, "edges.endo").model, "numba")
    folded = make_controller(endocrine.check_text(CONST_MODEL, "edges_const.endo").model, "numba")
    finite = [-2.5, -1.0, -0.0, 0.0, 0.5, 2.0, 1000.0, 2.0**53]
    combos = list(itertools.product(finite, repeat=3))
    X = np.array(combos).T.copy()
    O = np.zeros((len(kernel.layout.O), len(combos)))
    kernel.raw_step(kernel.init(len(combos)), X, O, Messages.none(len(combos)))
    assert folded.layout.consts, "the calls on parameters are folded into constants"
    for j, vals in enumerate(combos):
        folded.set_params(dict(zip(("pa", "pb", "pc"), vals)))
        out = folded.step(folded.init(1), {})
        for s in kernel.layout.O:
            f, args = CALLS[s.name]
            by_fold = BUILTINS[f].fold(*[vals["abc".index(x)] for x in args.split(", ")])
            assert _same_bits(float(out[s.name][0]), O[s.index, j]), (s.name, vals, out[s.name], O[s.index, j])
            assert _same_bits(by_fold, O[s.index, j]), (s.name, vals, by_fold, O[s.index, j])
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
    from pydantic import ValidationError
    from endocrine.lang import ir
    from endocrine.lang.resolve import FUNCTIONS
    assert set(BUILTINS) <= set(FUNCTIONS)
    span = endocrine.check_text("model k\noutput y = 1\n", "k.endo").model.outputs[0].expr.span
    for name in BUILTINS:
        assert ir.Call(span=span, func=name, type="float").func == name
    with pytest.raises(ValidationError, match="not a builtin"):
        ir.Call(span=span, func="hypot", type="float")
    assert ir.json_schema()["$defs"]["Call"]["properties"]["func"]["enum"] == list(BUILTINS)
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
    if a == b:
        return math.copysign(1.0, a) == math.copysign(1.0, b)      # -0.0 is not 0.0
    return abs(a - b) <= 1e-14 * abs(b)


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


# ---- a builtin added to the table is enough ------------------------------------------------------
HINGE_GRID = [-np.inf, -3.0, -0.0, 0.0, 0.25, 2.0, 2.0**53, np.inf, np.nan]


@pytest.fixture
def hinge():
    """A throwaway builtin, registered for one test: hinge(x, k) = x - k above k, else 0 (a NaN
    x gives 0: the comparison is false). Nothing else in endocrine is told about it."""
    from endocrine.lang import builtins as B
    b = B.register(B.Builtin(
        "hinge", ("x", "k"), lambda x, k: np.where(x > k, x - k, 0.0), "x - k above k, else 0",
        body=lambda x, k: B.when(B.gt(x, k), B.sub(x, k), 0), mono="none"))
    try:
        yield b
    finally:
        B.unregister("hinge")
    assert "hinge" not in BUILTINS


@pytest.mark.parametrize("target", available_targets())
def test_a_builtin_added_to_the_table_works_on_every_target(hinge, target, tmp_path):
    text = "model hinged\ninput x: float\ninput k: float\nparam q = 2.5\noutput y = hinge(x, k)\n" \
           "output z = hinge(q, 1)\n"
    res = endocrine.check_text(text, "hinged.endo")
    assert [d.code for d in res.diagnostics if d.severity == "error"] in ([], ["E408"]), res.diagnostics   # E408: no host
    ctl = make_controller(res.model, target)
    grid = np.array(list(itertools.product(HINGE_GRID, repeat=2))).T.copy()
    n = grid.shape[1]
    O = np.zeros((len(ctl.layout.O), n))
    X = np.zeros((len(ctl.layout.X), n))
    for s in ctl.layout.X:
        X[s.index] = grid["xk".index(s.name)]
    ctl.raw_step(ctl.init(n), X, O, Messages.none(n))
    y = O[next(s.index for s in ctl.layout.O if s.name == "y")]
    z = O[next(s.index for s in ctl.layout.O if s.name == "z")]
    with np.errstate(all="ignore"):
        want = np.where(grid[0] > grid[1], grid[0] - grid[1], 0.0)
    assert same(y, want).all(), (target, grid[:, ~same(y, want)], y[~same(y, want)])
    assert (z == 1.5).all()                                      # folded from the parameter
    assert y[(grid[0] == 2.0) & (grid[1] == -3.0)][0] == 5.0    # written by hand, not from the table
    if target == "c":                                            # the header compiles on its own too
        src = registry.get("c").source(res.model)
        assert "hinged_hinge(double x, double k)" in src


def test_a_builtin_added_to_the_table_has_editor_docs(hinge, tmp_path):
    pytest.importorskip("pygls")
    from endocrine.lang.lsp import Workspace
    text = "model hinged\ninput x: float\noutput y = hinge(x, 1)\n"
    p = tmp_path / "hinged.endo"
    p.write_text(text)
    ws = Workspace([str(tmp_path)])
    ws.open(str(p), text)
    md, _ = ws.hover(str(p), 3, text.split("\n")[2].index("hinge") + 2)
    assert md == "```endo\nhinge(x, k)\n```\nx - k above k, else 0"


def test_a_builtin_needs_a_meaning_and_one_rendering():
    from endocrine.lang import builtins as B
    with pytest.raises(ValueError, match="exactly one of body and libm"):
        B.register(B.Builtin("twice", ("x",), lambda x: 2 * x, "2x"))
    with pytest.raises(ValueError, match="not defined before it"):
        B.register(B.Builtin("later", ("x",), lambda x: x, "x", body=lambda x: B.call("nothere", x)))
    with pytest.raises(ValueError, match="already defined"):
        B.register(BUILTINS["min"])
    assert "twice" not in BUILTINS and "later" not in BUILTINS


# ---- the editor's docs are the table's ---------------------------------------------------------
def test_every_builtin_hovers_with_its_doc_from_the_table(tmp_path):
    pytest.importorskip("pygls")
    from endocrine.lang.lsp import Workspace
    lines = ["model docs", "family area = {north, south}", "input x: float", "states { go: idle }"]
    calls = {}
    for k, (name, b) in enumerate(BUILTINS.items()):
        if name == "in_state":
            call = "in_state(go)"
        elif name == "random_index":
            call = "random_index(area)"
        else:
            call = f"{name}({', '.join(['x'] * b.arity[0])})"
        lines.append(f"let v{k} = {call}")
        calls[name] = len(lines)
    text = "\n".join(lines) + "\n"
    p = tmp_path / "docs.endo"
    p.write_text(text)
    ws = Workspace([str(tmp_path)])
    ws.open(str(p), text)
    for name, b in BUILTINS.items():
        line = calls[name]
        col = lines[line - 1].index(name + "(") + 2
        hit = ws.hover(str(p), line, col)
        assert hit is not None, name
        assert hit[0] == f"```endo\n{b.signature}\n```\n{b.doc}", name


# ---- one robot-seed derivation ---------------------------------------------------------------
def test_one_robot_seed_derivation():
    from endocrine.lang.builtins import mix64, replicate_seed as rs
    from endocrine.backend.runtime import replicate_seed, robot_seeds
    from endocrine.sim.runner import robot_seeds_for
    assert replicate_seed is rs
    for seed in (0, 7, 2**32 + 5, 2**63 + 12345):
        every = robot_seeds(seed, 6, 4)
        for k in range(4):
            block = every[k * 6:(k + 1) * 6]
            assert (robot_seeds(seed, 6, 1, first=k) == block).all()
            assert (robot_seeds_for(seed, 6, k) == block).all()
            base = int(np.random.SeedSequence(seed, spawn_key=(k,)).generate_state(1, dtype=np.uint64)[0])
            assert replicate_seed(seed, k) == base
            assert [int(v) & (2**64 - 1) for v in block] == [mix64(base ^ mix64(i + 0x9E3779B97F4A7C15)) for i in range(6)]
    assert (robot_seeds(3, 5, 2, first=1) == robot_seeds(3, 5, 3)[5:]).all()


# ---- the random numbers: every target's splitmix64 against the NumPy one ----------------------
@pytest.mark.parametrize("target", available_targets(compiled=True))
def test_random_numbers_on_every_target_at_extreme_seeds_and_ticks(target):
    """random() printed from the steps and constants (builtins.MIX64_STEPS), compiled and run,
    against builtins.uniform (NumPy, the same steps): seeds at the int64 extremes, huge ticks."""
    from endocrine.lang.builtins import uniform
    m = endocrine.check_text("model rnd\noutput u = random()\noutput v = random()\n", "rnd.endo").model
    ctl = make_controller(m, target)
    seeds = np.array([0, 1, -1, 2**63 - 1, -2**63, 0x9E3779B97F4A7C15 - 2**64, 12345678901234567], dtype=np.int64)
    for tick in (0, 1, 2**31 + 7, 2**53 + 1, 2**62 + 3):
        st = ctl.init(len(seeds))
        st.I[int(st.off[ctl.layout.I[-1].index])] = seeds
        st.tick = tick
        O = np.zeros((len(ctl.layout.O), len(seeds)))
        ctl.raw_step(st, np.zeros((0, len(seeds))), O, Messages.none(len(seeds)))
        for s in ctl.layout.O:
            site = next(o.expr.site for o in m.outputs if o.name == s.name)
            assert (O[s.index] == uniform(seeds, tick, site)).all(), (target, tick, s.name)
        assert (O[0] != O[1]).all() and ((O >= 0) & (O < 1)).all()
