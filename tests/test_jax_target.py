"""The JAX target: verified against the reference like the others; jit- and vmap-able."""
import numpy as np
import pytest

import endocrine
from endocrine.backend.verify import verify
from conftest import MODELS, ROOT, every_model, run_cli

jax = pytest.importorskip("jax", reason="JAX is not installed (pip install 'endocrine[jax]')")
FIXTURES = sorted((ROOT / "tests/fixtures/check/valid").glob("*.endo"))


@pytest.fixture(autouse=True)
def private_cache(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("ENDOCRINE_CACHE_DIR", str(tmp_path_factory.getbasetemp() / "kernel-cache"))


@pytest.mark.parametrize("path", every_model(MODELS + FIXTURES))   # the core models by default, all with -m slow
def test_jax_matches_reference(path):
    rep = verify(endocrine.load_model(path), "jax", robots=8, ticks=60, seed=2)
    assert rep.ok, rep.table()


def test_verify_cli_target_jax():
    code, out, err = run_cli("verify", "models/ch5/hibas.endo", "--target", "jax", "--ticks", "30", "--family", "area=2")
    assert code == 0, out + err
    assert out.strip().endswith("OK")


def test_vmap_over_replicates_equals_separate_batches():
    from endocrine.backend.jax import jax_module
    import jax.numpy as jnp
    m = endocrine.load_model(ROOT / "tests/fixtures/check/valid/random_choice.endo")
    ctl = endocrine.compile_model(m, target="reference")
    R, n = 3, 5
    st = ctl.init(n, seed=4, families={"area": 3}, replicates=R)
    mod, _, _ = jax_module(m)
    step = mod.batch(mod.make((3,), tuple(int(o) for o in st.off)))
    per_rep = jax.jit(jax.vmap(step, in_axes=(None, None, 1, 1, 1, 0, 0, 0, 0), out_axes=(1, 1, 1, 1, 0, 0)))
    rng = np.random.default_rng(0)
    X = np.stack([rng.random((R, n)) < 0.4, rng.random((R, n)) < 0.4, rng.random((R, n)) < 0.5,
                  rng.integers(0, 3, (R, n))]).astype(float)
    none = (jnp.zeros((R, n, 1, 0)), jnp.zeros((R, n, 1)), jnp.zeros((R, n, 1)), jnp.zeros((R, n, 1), bool))
    P = jnp.asarray(ctl.param_vector())
    F, I = st.F.reshape(-1, R, n), st.I.reshape(-1, R, n)
    Fv, Iv, *_ = per_rep(0, P, F, I, X, *none)
    for k in range(R):
        Fk, Ik, *_ = step(0, P, F[:, k], I[:, k], X[:, k], *(a[k] for a in none))
        np.testing.assert_array_equal(np.asarray(Fv)[:, k], np.asarray(Fk))
        np.testing.assert_array_equal(np.asarray(Iv)[:, k], np.asarray(Ik))
    names = [s.name for s in ctl.layout.X]
    ctl.step(st, {name: X[i].reshape(-1) for i, name in enumerate(names)})
    np.testing.assert_allclose(np.asarray(Fv).reshape(F.shape[0], -1), st.F, rtol=1e-12, atol=1e-12)


def test_division_by_zero_and_checked_mode(tmp_path):
    p = tmp_path / "div.endo"
    p.write_text("model div host foraging\ninput demand: float\nlet ratio = if demand == 0 then 1 else 1 / demand\n"
                 "let other = 2 / (demand - 3)\noutput speed = clamp(ratio + other, 0, 50)\n")
    ctl = endocrine.backend.targets.make_controller(endocrine.check_file(p).model, "jax")
    st = ctl.init(3)
    out = ctl.step(st, {"demand": np.array([1.0, 0.0, 0.5])})           # the untaken branch would divide by 0
    np.testing.assert_allclose(out["speed"], [0.0, 1 / 3, 1.2])
    with pytest.raises(ZeroDivisionError, match=r"div.endo:4:18: division by zero"):
        ctl.step(st, {"demand": np.array([1.0, 3.0, 0.5])})
    q = tmp_path / "blowup.endo"
    q.write_text("model blowup host foraging\ninput demand: float\nlet boom = exp(demand * 10)\n"
                 "output speed = clamp(boom, 0, 50)\n")
    ctl = endocrine.backend.targets.make_controller(endocrine.check_file(q).model, "jax", checked=True)
    st = ctl.init(3)
    with pytest.raises(endocrine.KernelError, match=r"blowup.endo:3:5: derived value 'boom' became infinite at tick 0 for robot 2"):
        ctl.step(st, {"demand": np.array([1.0, 2.0, 80.0])})


def test_the_jax_host_example_runs(monkeypatch):
    monkeypatch.syspath_prepend(str(ROOT / "examples"))
    import jax_host
    diff, same = jax_host.main(replicates=2, robots=4, ticks=50)
    assert same and diff < 1e-9


def test_compile_target_jax_writes_an_importable_module(tmp_path):
    out = tmp_path / "sleep_jax.py"
    code, _, err = run_cli("compile", "models/ch4/sleep.endo", "--target", "jax", "-o", out)
    assert code == 0, err
    import importlib.util
    spec = importlib.util.spec_from_file_location("sleep_jax", out)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert callable(mod.make) and callable(mod.batch)
