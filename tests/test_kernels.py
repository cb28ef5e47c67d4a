"""Kernels: the Numba target agrees with the reference interpreter; the Python API."""
from pathlib import Path

import numpy as np
import pytest

import endocrine
from endocrine import KernelError, Messages, check_text, compile_model, load_model
from endocrine.backend.numba import generate
from endocrine.backend.runtime import Controller
from endocrine.backend.targets import numba_module
from endocrine.backend.verify import verify
from conftest import MODELS, ROOT, check_golden, every_model, run_cli

FIXTURE_MODELS = sorted((ROOT / "tests/fixtures/check/valid").glob("*.endo"))
SLEEP = ROOT / "models/ch4/sleep.endo"
HIBAS = ROOT / "models/ch5/hibas.endo"



def sleep_inputs(n, **over):
    base = {k: np.zeros(n, bool) for k in ("avoiding", "delivered", "item_visible", "holding", "at_nest", "collision")}
    base.update({k: np.asarray(v) for k, v in over.items()})
    return base


@pytest.mark.parametrize("path", every_model(MODELS + FIXTURE_MODELS))
def test_numba_matches_reference(path):
    rep = verify(load_model(path), "numba", robots=12, ticks=250, seed=1)
    assert rep.ok, rep.table()
    assert rep.states_visited or not load_model(path).states


@pytest.mark.slow
def test_verify_cli_on_every_model():
    for path in MODELS:
        code, out, err = run_cli("verify", path, "--robots", "8", "--ticks", "100")
        assert code == 0, out + err
        assert "OK" in out.splitlines()[-1]


def test_verify_catches_a_wrong_kernel():
    """A kernel off by 1e-9 in one hormone must fail verification."""
    m = load_model(SLEEP)
    good = compile_model(m)

    def off_by_a_little(n, tick, P, F, I, *rest):
        good.kernel(n, tick, P, F, I, *rest)
        F[2] += 1e-9                                  # the sleep hormone's row
    bad = Controller(m, off_by_a_little, "broken")
    rep = verify(m, controller=bad, robots=4, ticks=20)
    assert not rep.ok and rep.diffs["hormone sleep"] > 1e-12
    assert rep.diffs["hormone hunger"] == 0.0
    code, out, _ = run_cli("verify", SLEEP, "--ticks", "5")
    assert code == 0


def test_verify_catches_a_wrong_transition():
    m = load_model(SLEEP)
    good = compile_model(m)

    def stuck(n, tick, P, F, I, *rest):
        before = I[0].copy()
        good.kernel(n, tick, P, F, I, *rest)
        I[0] = before                                 # never changes state
    rep = verify(m, controller=Controller(m, stuck, "stuck"), robots=6, ticks=100)
    assert rep.state_mismatches > 0 and not rep.ok and rep.first_mismatch


def test_hand_computed_ticks_both_targets():
    for target in ("numba", "reference"):
        # H_h(0) = 0 and A counted in every state: hormones by hand
        ctl = compile_model(SLEEP, target=target, params={"hunger_init": 0, "A_in_search_only": False})
        st = ctl.init(n_robots=2, seed=1)
        for _ in range(3):
            out = ctl.step(st, sleep_inputs(2, avoiding=[1, 0]))
        # avoidance: 0.2, 0.3998, 0.5994002; sleep reads the previous tick's avoidance
        np.testing.assert_allclose(st.hormone("avoidance"), [0.5994002, 0.0], rtol=1e-15)
        np.testing.assert_allclose(st.hormone("sleep"), [0.05 * 0.2 * 0.999 + 0.05 * 0.3998, 0.0], rtol=1e-15)
        np.testing.assert_allclose(st.hormone("hunger"), [0.005 * (1 + 0.999 + 0.999 ** 2)] * 2, rtol=1e-15)
        assert [ctl.layout.states[s] for s in out["state"]] == ["retreat", "search"]


def test_layout_describes_the_interface():
    ctl = compile_model(HIBAS)
    L = ctl.layout
    assert [s.name for s in L.inputs][:2] == ["collision", "picked_up"]
    assert [s.name for s in L.outputs] == ["target_area"]
    assert {s.name: s.family for s in L.hormones} == {"food": "area", "preference": "area", "collision_h": None}
    assert L.states == ["outbound", "search", "approach", "carry", "retreat"]
    st = ctl.init(5, seed=2, families={"area": 3})
    assert st.hormone("preference").shape == (5, 3)
    assert "food: float in 0..100 (n_robots, area)" in repr(L)
    assert (L.hormones[0].lo, L.inputs[0].lo, L.inputs[0].hi) == (0.0, 0.0, 1.0)   # ranges are filled


def test_api_errors_name_the_field():
    ctl = compile_model(SLEEP)
    st = ctl.init(3, seed=0)
    with pytest.raises(ValueError, match="missing input 'at_nest'"):
        ctl.step(st, {k: v for k, v in sleep_inputs(3).items() if k != "at_nest"})
    with pytest.raises(ValueError, match="no input 'avoidng'.*did you mean 'avoiding'"):
        ctl.step(st, {**sleep_inputs(3), "avoidng": np.zeros(3)})
    with pytest.raises(ValueError, match=r"input 'holding' has shape \(2,\), expected \(3,\)"):
        ctl.step(st, sleep_inputs(3, holding=[0, 1]))
    with pytest.raises(ValueError, match="input 'holding' is bool"):
        ctl.step(st, sleep_inputs(3, holding=[0, 2, 1]))
    with pytest.raises(ValueError, match="input 'holding' has dtype"):
        ctl.step(st, sleep_inputs(3, holding=np.array(["a", "b", "c"])))
    with pytest.raises(ValueError, match="NaN"):
        ctl.step(st, sleep_inputs(3, holding=[0, np.nan, 1]))
    with pytest.raises(ValueError, match="no parameter 'gama_A'.*did you mean 'gamma_A'"):
        compile_model(SLEEP, params={"gama_A": 0.1})
    with pytest.raises(ValueError, match="outside its range"):
        compile_model(SLEEP, params={"lambda_A": 1.5})
    with pytest.raises(ValueError, match="n_robots"):
        ctl.init(0)
    hib = compile_model(HIBAS)
    with pytest.raises(ValueError, match="family 'area' comes from the host"):
        hib.init(4)
    st = hib.init(2, families={"area": 2})
    inputs = {s.name: np.zeros(2) for s in hib.layout.inputs}
    with pytest.raises(ValueError, match="input 'floor' is a member of 'area'"):
        hib.step(st, {**inputs, "floor": np.array([0, 2])})
    with pytest.raises(ValueError, match="messages.offsets"):
        hib.step(st, inputs, Messages(np.array([0, 1]), np.array([1]), np.array([1.0]), np.array([0.0])))
    with pytest.raises(ValueError, match="messages.sender"):
        hib.step(st, inputs, Messages(np.array([0, 1, 1]), np.array([5]), np.array([1.0]), np.array([0.0])))


def test_parameters_change_without_recompiling():
    a = compile_model(SLEEP)
    b = compile_model(SLEEP, params={"gamma_A": 0.5})
    assert a.kernel is b.kernel                      # the same compiled function
    sa, sb = a.init(1), b.init(1)
    a.step(sa, sleep_inputs(1, avoiding=[1]))
    b.step(sb, sleep_inputs(1, avoiding=[1]))
    assert sa.hormone("avoidance")[0] == 0.2 and sb.hormone("avoidance")[0] == 0.5
    a.set_params({"gamma_A": 0.5})
    sa = a.init(1)
    a.step(sa, sleep_inputs(1, avoiding=[1]))
    assert sa.hormone("avoidance")[0] == 0.5


def test_derived_parameters_follow_their_inputs():
    ctl = compile_model(ROOT / "tests/fixtures/check/valid/helpers_and_memory.endo")
    base = ctl.param_vector()
    ctl.set_params({"window": 100})
    assert ctl.params["decay_A"] == pytest.approx((1 / 250) ** (1 / 100))
    assert not np.array_equal(base, ctl.param_vector())


def test_cache_hit_on_second_compile():
    m = load_model(HIBAS)
    mod1, src1, _, hit1 = numba_module(m)
    mod2, src2, _, hit2 = numba_module(m)
    assert hit2 and src1 == src2 and mod1 is mod2
    assert Path(mod1.__file__).read_text() == src1


def test_compile_numba_cli_writes_module(tmp_path):
    code, _, err = run_cli("compile", SLEEP, "--target", "numba", "-o", tmp_path)
    assert code == 0
    text = (tmp_path / "sleep_arbitration_kernel.py").read_text()
    assert "def step(" in text and "models/ch4/sleep.endo:66 hormone sleep" in text.replace(str(ROOT) + "/", "")


BAD_DIV = '''model div host foraging
input demand: float
let ratio = 1 / demand
output speed = clamp(ratio, 0, 50)
'''


def test_division_by_zero_points_at_the_endo_line(tmp_path):
    p = tmp_path / "div.endo"
    p.write_text(BAD_DIV)
    res = endocrine.check_file(p)
    assert [d.code for d in res.diagnostics] == ["E503"]       # the checker sees it ...
    m = res.model                                              # ... but a host can still run it
    for target in ("numba", "reference"):
        ctl = endocrine.backend.targets.make_controller(m, target)
        st = ctl.init(2)
        with pytest.raises(ZeroDivisionError, match=r"div.endo:3:17: division by zero"):
            ctl.step(st, {"demand": np.array([1.0, 0.0])})


def test_checked_mode_reports_robot_tick_value_and_line(tmp_path):
    res = check_text('''model blowup host foraging
input demand: float
let boom = exp(demand * 10)
output speed = clamp(boom, 0, 50)
''', str(tmp_path / "blowup.endo"))
    assert res.ok
    for target in ("numba", "reference"):
        if target == "reference":
            continue
        ctl = endocrine.backend.targets.make_controller(res.model, target, checked=True)
        st = ctl.init(3)
        ctl.step(st, {"demand": np.array([1.0, 2.0, 3.0])})
        with pytest.raises(KernelError, match=r"blowup.endo:3:5: derived value 'boom' became infinite at tick 1 for robot 2"):
            ctl.step(st, {"demand": np.array([1.0, 2.0, 80.0])})


def test_batches_of_replicates_equal_separate_runs():
    """Determinism: a replicate's numbers do not depend on what else is in the batch."""
    m = load_model(ROOT / "tests/fixtures/check/valid/random_choice.endo")
    ctl = compile_model(m)
    n, R, T = 4, 3, 400
    rng = np.random.default_rng(5)
    trace = [{"collision": rng.random(n) < 0.3, "at_nest": rng.random(n) < 0.3, "in_area": rng.random(n) < 0.5,
              "floor": rng.integers(0, 3, n)} for _ in range(T)]
    batch = ctl.init(n, seed=9, families={"area": 3}, replicates=R)
    for t in range(T):
        ctl.step(batch, {k: np.tile(v, R) for k, v in trace[t].items()})
    for k in range(R):
        from endocrine.backend.runtime import robot_seeds
        single = ctl.init(n, seed=9, families={"area": 3})
        single.I[-1] = robot_seeds(9, n, R)[k * n:(k + 1) * n]
        for t in range(T):
            ctl.step(single, trace[t])
        np.testing.assert_array_equal(single.F, batch.F[:, k * n:(k + 1) * n])
        np.testing.assert_array_equal(single.I, batch.I[:, k * n:(k + 1) * n])
    # and the replicates really differ from each other (their own random streams)
    assert not np.array_equal(batch.I[:2, :n], batch.I[:2, n:2 * n])


def test_random_streams_are_uniform_and_shared_by_targets():
    from endocrine.backend.reference import uniform
    seeds = endocrine.backend.runtime.robot_seeds(1, 20000)
    u = uniform(seeds, 7, 3)
    assert 0 <= u.min() and u.max() < 1 and abs(u.mean() - 0.5) < 0.01
    mod, *_ = numba_module(load_model(ROOT / "tests/fixtures/check/valid/random_choice.endo"))
    assert [mod._uniform(int(s), 7, 3) for s in seeds[:50]] == list(u[:50])


GOLDEN = {"sleep": SLEEP, "composed": ROOT / "tests/fixtures/check/valid/modules/speedy.endo"}


@pytest.mark.parametrize("name", sorted(GOLDEN))
def test_golden_generated_source(name, update_golden):
    src, _ = generate(load_model(GOLDEN[name].relative_to(ROOT)))
    path = ROOT / "tests/golden" / f"{name}_kernel.py.txt"
    check_golden(path, src, update_golden)


def test_step_unchecked_equals_step_and_fast_checks_still_name_the_input():
    ctl = compile_model(HIBAS)
    a, b = ctl.init(6, seed=3, families={"area": 2}), ctl.init(6, seed=3, families={"area": 2})
    rng = np.random.default_rng(2)
    msgs = Messages.from_lists([[((r + 1) % 6, 30.0, 0.5)] for r in range(6)])
    for _ in range(30):
        inputs = {s.name: (rng.integers(0, 2, 6) if s.dtype.startswith("index:") else rng.random(6) < 0.3)
                  for s in ctl.layout.inputs}
        oa, ob = ctl.step(a, inputs, msgs), ctl.step_unchecked(b, inputs, msgs)
        for k in oa:
            np.testing.assert_array_equal(oa[k], ob[k])
    np.testing.assert_array_equal(a.F, b.F)
    bad = {**inputs, "floor": np.array([0, 1, 2, 0, 1, 0])}
    with pytest.raises(ValueError, match="input 'floor' is a member of 'area'"):
        ctl.step(a, bad, msgs)
    with pytest.raises(ValueError, match="NaN"):
        ctl.step(a, {**inputs, "collision": np.array([0, 1, np.nan, 0, 0, 0])}, msgs)
    out = ctl.step(a, {k: v.tolist() for k, v in inputs.items()}, msgs)      # lists take the slow path
    assert out["state"].shape == (6,)
    # what the fast path must not let through: NumPy would parse strings and broadcast shapes
    with pytest.raises(ValueError, match="collision"):
        ctl.step(a, {**inputs, "collision": np.array(["1", "0", "0", "0", "0", "0"])}, msgs)
    for shape in [(6, 1), (3,), ()]:
        with pytest.raises(ValueError, match="collision"):
            ctl.step(a, {**inputs, "collision": np.zeros(shape, dtype=bool)}, msgs)
    with pytest.raises(ValueError, match="no input 'other'"):
        ctl.step(a, {**{k: v for k, v in inputs.items() if k != "collision"}, "other": inputs["collision"]}, msgs)


@pytest.mark.filterwarnings("ignore::PendingDeprecationWarning")     # np.matrix
def test_the_compiled_input_path_takes_what_the_slow_path_takes_and_refuses_the_rest():
    """The fast path (one compiled call) must agree with the slow path on every kind of array a
    host may pass: the same X where both accept, the slow path's message where it refuses."""
    ctl = compile_model(HIBAS)
    st = ctl.init(6, seed=3, families={"area": 2})
    rng = np.random.default_rng(5)
    base = {s.name: (rng.integers(0, 2, 6) if s.dtype.startswith("index:") else rng.random(6) < 0.3)
            for s in ctl.layout.inputs}
    col = base["collision"]
    accepted = {
        "read-only": np.frombuffer(col.astype(np.uint8).tobytes(), dtype=np.uint8),
        "strided": np.repeat(col, 2)[::2],
        "big-endian": col.astype(">f8"),
        "float16": col.astype(np.float16),
        "masked": np.ma.masked_array(col.astype(float), mask=np.zeros(6, bool)),
        "list": col.tolist(),
    }
    for what, a in accepted.items():
        inputs = {**base, "collision": a}
        X = ctl.inputs_array(st, inputs)
        np.testing.assert_array_equal(X, ctl._inputs_array_slow(st, inputs), err_msg=what)
        assert X[[s.name for s in ctl.layout.X].index("collision")].tolist() == col.astype(float).tolist(), what
    refused = {
        "0-d": (np.array(1.0), "shape"),
        "matrix": (np.asmatrix(col.astype(float)), "shape"),
        "too long": (np.zeros(7, bool), "shape"),
        "complex": (col.astype(complex), "dtype"),
        "strings": (np.array(["1"] * 6), "dtype"),
        "objects": (np.array([0] * 6, dtype=object), "dtype"),
        "not 0/1": (np.full(6, 2, dtype=np.int64), "bool"),
        "NaN": (np.full(6, np.nan), "NaN"),
        "infinite": (np.full(6, -np.inf), "NaN or infinity"),
    }
    for what, (a, msg) in refused.items():
        with pytest.raises(ValueError, match=f"input 'collision'.*{msg}") as e:
            ctl.step(st, {**base, "collision": a})
        assert "collision" in str(e.value), what
    # a family member out of range, through the fast path's plan
    with pytest.raises(ValueError, match="input 'floor' is a member of 'area'"):
        ctl.step(st, {**base, "floor": np.full(6, 2, dtype=np.int64)})
    # the step's reused input buffer never leaks into what it returns
    first = ctl.step(st, base)
    snapshot = {k: v.copy() for k, v in first.items()}
    ctl.step(st, {**base, "collision": ~col})
    for k in first:
        np.testing.assert_array_equal(first[k], snapshot[k])


def test_messages_of_any_layout_step_as_contiguous_ones_and_step_agrees_with_raw_step():
    """The kernel takes contiguous int64 and float64 messages: messages given strided, as float32
    or int32, give the same tick as the same messages contiguous (a strided float64 distance
    once ended in a TypeError from the dispatcher), and every tick of ``step`` equals
    ``raw_step``'s, also after the state's F was replaced."""
    ctl = compile_model(HIBAS)
    n = 4
    base = ctl.init(n, seed=2, families={"area": 2})
    rng = np.random.default_rng(1)
    inputs = {s.name: (rng.integers(0, 2, n) if s.dtype.startswith("index:") else rng.random(n) < 0.5)
              for s in ctl.layout.inputs}
    off, src = np.array([0, 1, 2, 2, 3]), np.array([1, 2, 0])
    dist, bear = np.array([40.0, 120.0, 300.0]), np.array([0.5, -1.0, 2.0])
    good = endocrine.Messages(off, src, dist, bear)
    layouts = {
        "strided": endocrine.Messages(np.repeat(off, 2)[::2], np.repeat(src, 2)[::2], np.repeat(dist, 2)[::2],
                                      np.repeat(bear, 2)[::2]),
        "float32 and int32": endocrine.Messages(off.astype(np.int32), src.astype(np.int32), dist.astype(np.float32),
                                                bear.astype(np.float32)),
    }
    want = base.copy()
    ctl.step(want, inputs, good)
    for what, m in layouts.items():
        got = base.copy()
        ctl.step(got, inputs, m)
        np.testing.assert_allclose(got.F, want.F, rtol=1e-6, err_msg=what)
        np.testing.assert_array_equal(got.I, want.I, err_msg=what)
    a, b = base.copy(), base.copy()
    for t in range(6):
        if t == 3:
            a.F = a.F.copy()          # a state whose arrays were replaced steps alike
        ctl.step(a, inputs, good)
        O = np.empty((len(ctl.output_names), n))
        ctl.raw_step(b, ctl.inputs_array(b, inputs), O, ctl.messages_arrays(b, good))
        np.testing.assert_array_equal(a.F, b.F)
        np.testing.assert_array_equal(a.I, b.I)
    assert a.tick == b.tick == 6


def test_a_constant_dividing_by_zero_names_its_line(tmp_path):
    p = tmp_path / "k.endo"
    p.write_text("model k host foraging\nparam w = 2\ninput demand: float\nlet y = demand * (1 / w)\noutput speed = y\n")
    ctl = endocrine.compile_model(p)
    with pytest.raises(ZeroDivisionError, match=r"k.endo:4:23: division by zero"):
        ctl.set_params({"w": 0})
        ctl.step(ctl.init(1), {"demand": np.array([1.0])})


def test_hostile_controller_calls_are_value_errors_that_name_what_is_wrong():
    """What a host can hand ``init`` and ``step`` that is not what they take: a ValueError that
    names the argument, never a bare TypeError from inside, and no NaN carried into the kernel."""
    ctl = compile_model(HIBAS)
    st = ctl.init(3, families={"area": 2})
    inputs = {s.name: np.zeros(3) for s in ctl.layout.inputs}

    def msgs(dist, bear):
        return Messages(np.array([0, 1, 1, 1]), np.array([1]), np.array(dist), np.array(bear))
    calls = {
        "seed -1": (lambda: ctl.init(3, seed=-1, families={"area": 2}), "seed must be a whole number >= 0"),
        "seed NaN": (lambda: ctl.init(3, seed=float("nan"), families={"area": 2}), "seed must be"),
        "seed 1.5": (lambda: ctl.init(3, seed=1.5, families={"area": 2}), "seed must be"),
        "inputs None": (lambda: ctl.step(st, None), "inputs must be a mapping"),
        "inputs a list": (lambda: ctl.step(st, [0, 1]), "inputs must be a mapping"),
        "NaN distance": (lambda: ctl.step(st, inputs, msgs([np.nan], [0.0])), "messages.distance must be finite"),
        "infinite bearing": (lambda: ctl.step(st, inputs, msgs([5.0], [-np.inf])), "messages.bearing must be finite"),
        "text distance": (lambda: ctl.step(st, inputs, msgs(["a"], [0.0])), "messages.distance must be finite"),
    }
    for what, (call, message) in calls.items():
        with pytest.raises(ValueError, match=message):
            call()
    assert st.tick == 0                            # nothing refused advanced the state
    ctl.step(st, inputs, msgs([5.0], [0.0]))
    assert st.tick == 1
