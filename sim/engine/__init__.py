"""The simulator's engine, compiled with Numba, one module per phase:

* :mod:`~sim.engine.core`: the world's data (``World``, named ``Settings``, ``Rep``), random
  numbers, geometry, grids;
* :mod:`~sim.engine.sensing`: proximity (diffusion vector, contact), item camera, host inputs,
  range-and-bearing messages;
* :mod:`~sim.engine.behaviours`: one function per behaviour, and the registry;
* :mod:`~sim.engine.physics`: wheel speeds, motion and collisions, pick-ups and deposits;
* :mod:`~sim.engine.energy`: energy and wear;
* :mod:`~sim.engine.metrics`: the sampled metrics, map points, stop rules;
* :mod:`~sim.engine.events`: timed events;
* :mod:`~sim.engine.loop`: the tick loop, compiled once for every model.

What the engine offers a model (inputs, outputs, behaviours) is declared in :mod:`endocrine.sim.host`.
"""
from endocrine.sim.engine import _cache  # noqa: F401  (first: where the engine's compiled code is cached)
from endocrine.sim.host import BEHAVIOURS, HOST_INPUTS, HOST_OUTPUTS  # noqa: F401
from endocrine.sim.engine.core import *  # noqa: F401,F403
from endocrine.sim.engine.core import INT_SETTINGS, SETTINGS, Rep, Settings, World  # noqa: F401
from endocrine.sim.engine.events import apply_events, place_robot  # noqa: F401
from endocrine.sim.engine.metrics import METRICS, finished, record, record_point  # noqa: F401
from endocrine.sim.engine.physics import free_spot, inside_arena, respawn_item, wheels_from_heading  # noqa: F401
from endocrine.sim.engine.sensing import gather_inputs, messages, nearest_item, sense  # noqa: F401
from endocrine.sim.engine.loop import act, run  # noqa: F401
