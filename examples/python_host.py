"""A minimal Python host for a compiled controller: 20 robots, a toy world, 500 ticks.

Run:  python examples/python_host.py
The "world" here is random events; a real host computes the inputs from its simulation.
"""
import numpy as np

import endocrine

ctl = endocrine.compile_model("models/ch4/sleep.endo", params={"gamma_A": 0.2})
print(ctl.layout)

state = ctl.init(n_robots=20, seed=1)
rng = np.random.default_rng(1)
at_nest = np.ones(20, bool)
for tick in range(500):
    behaviour = [ctl.layout.behaviours[s] for s in state.state]
    moving = np.array([b != "idle" for b in behaviour])
    inputs = {
        "avoiding": moving & (rng.random(20) < 0.3),
        "item_visible": moving & (rng.random(20) < 0.01),
        "holding": np.zeros(20, bool),
        "delivered": np.zeros(20, bool),
        "at_nest": at_nest,
    }
    out = ctl.step(state, inputs)
    at_nest = np.array([b in ("idle", "go_home") for b in behaviour])

counts = {s: int(np.sum(state.state == k)) for k, s in enumerate(ctl.layout.states)}
print("after 500 ticks:", counts)
print("mean avoidance %.3f, sleep %.3f, hunger %.3f" % (
    state.hormone("avoidance").mean(), state.hormone("sleep").mean(), state.hormone("hunger").mean()))
