"""Embedding a compiled controller in a JAX host: the whole run is one jit-ed function.

The Chapter 4 sleep model for R replicates of N robots: the JAX target's batch step is
vmap-ed over replicates and driven by ``lax.scan`` over ticks, with the inputs a host
would compute (here: random, from a JAX key). Run it with ``python examples/jax_host.py``;
it checks itself against the reference interpreter on the same inputs.

Needs the optional extra: ``pip install 'endocrine[jax]'``.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

import endocrine
from endocrine.backend.jax import jax_module

MODEL = Path(__file__).resolve().parent.parent / "models" / "ch4" / "sleep.endo"


def main(replicates: int = 4, robots: int = 10, ticks: int = 200, seed: int = 1):
    import jax
    import jax.numpy as jnp
    from jax import lax

    model = endocrine.load_model(MODEL)
    ctl = endocrine.compile_model(model, target="reference")       # for init() and the parameter vector
    state = ctl.init(robots, seed=seed, replicates=replicates)      # robots of replicate k: columns k*N .. k*N+N-1
    mod, _, _ = jax_module(model)
    robot = mod.make((), tuple(int(o) for o in state.off))
    step = mod.batch(robot)                                         # one tick of N robots
    per_replicate = jax.vmap(step, in_axes=(None, None, 1, 1, 1, 0, 0, 0, 0), out_axes=(1, 1, 1, 1, 0, 0))

    def split(a):                                                   # (rows, R*N) -> (rows, R, N)
        return a.reshape(a.shape[0], replicates, robots)

    nx = len(ctl.layout.X)
    none = (jnp.zeros((replicates, robots, 1, 0)), jnp.zeros((replicates, robots, 1)),
            jnp.zeros((replicates, robots, 1)), jnp.zeros((replicates, robots, 1), bool))
    P = jnp.asarray(ctl.param_vector())

    @jax.jit
    def run(F, I, key):
        def tick(carry, t):
            F, I, key = carry
            key, sub = jax.random.split(key)
            X = (jax.random.uniform(sub, (nx, replicates, robots)) < 0.3).astype(jnp.float64)
            F, I, O, EN, err, chk = per_replicate(t, P, F, I, X, *none)
            return (F, I, key), (X, I[0])
        (F, I, _), (Xs, states) = lax.scan(tick, (F, I, key), jnp.arange(ticks))
        return F, I, Xs, states

    F, I, Xs, states = run(jnp.asarray(split(state.F)), jnp.asarray(split(state.I)), jax.random.PRNGKey(seed))
    # the same inputs through the reference interpreter
    names = [s.name for s in ctl.layout.X]
    Xs = np.asarray(Xs).reshape(ticks, nx, replicates * robots)
    for t in range(ticks):
        ctl.step(state, {n: Xs[t, k] for k, n in enumerate(names)})
    F = np.asarray(F).reshape(F.shape[0], -1)
    diff = float(np.max(np.abs(F - state.F)))
    same_states = bool((np.asarray(I).reshape(I.shape[0], -1) == state.I).all())
    print(f"{replicates} replicates x {robots} robots, {ticks} ticks in one jit-ed scan: "
          f"largest difference from the reference {diff:.1e}, states equal: {same_states}")
    return diff, same_states


if __name__ == "__main__":
    main()
