"""The simulator's engine, compiled with Numba, one module per phase:

* :mod:`~sim.engine.data`: the engine's data declared once (per-robot fields, settings,
  counters, metrics, item states, region kinds, random call sites) and the slots derived from it;
* :mod:`~sim.engine.geometry`: point to segment, segments crossing, point in polygon, line of
  sight, the grid walk (plain Python, compiled by :mod:`~sim.engine.core`);
* :mod:`~sim.engine.core`: random numbers, the compiled geometry, regions, the nest, grids;
* :mod:`~sim.engine.sensing`: proximity (diffusion vector, contact), item camera, host inputs,
  range-and-bearing messages;
* :mod:`~sim.engine.behaviours`: one function per behaviour, and the registry built from the
  declarations of :mod:`endocrine.sim.host`;
* :mod:`~sim.engine.physics`: wheel speeds, motion and collisions, pick-ups and deposits;
* :mod:`~sim.engine.energy`: energy and wear;
* :mod:`~sim.engine.metrics`: the sampled metrics, map points, stop rules;
* :mod:`~sim.engine.events`: timed events;
* :mod:`~sim.engine.loop`: the tick loop, compiled once for every model.

What the engine offers a model (inputs, outputs, behaviours) is declared in :mod:`endocrine.sim.host`.
The compiled modules are imported on first use of a name here (``engine.sense``), so that
:mod:`~sim.engine.geometry` and :mod:`~sim.engine.data` load without Numba.
"""
_EXPORTS = {
    "core": ("rand", "wrap", "seg_point", "segments_cross", "clear_boxed", "ray_crosses", "around", "region_in",
             "in_nest", "nest_target", "nest_depth", "dist_to_nest", "build_grid", "cell_of"),
    "events": ("apply_events", "place_robot"),
    "metrics": ("METRIC_INFO", "finished", "record", "record_point", "metrics_markdown"),
    "physics": ("free_in", "inside_arena", "respawn_item", "wheels"),
    "sensing": ("sense", "messages", "nearest_item", "camera_holds", "gather_inputs", "area_demand"),
    "loop": ("act", "run", "compiled_loop", "Args", "ARGS", "LOOP_TICKS", "LOOP_STOP_RULE", "LOOP_MODEL_ERROR"),
}
_WHERE = {name: mod for mod, names in _EXPORTS.items() for name in names}


def __getattr__(name):
    import importlib
    if name in _WHERE:
        return getattr(importlib.import_module(f"{__name__}.{_WHERE[name]}"), name)
    data = importlib.import_module(f"{__name__}.data")
    if name in data.__all__ or name in ("FLOAT_FIELDS", "INT_FIELDS", "BOOL_FIELDS", "SETTINGS", "COUNTERS",
                                        "RANDOM_SITES", "WORLD_FIELDS", "REP_FIELDS", "robot_tables"):
        return getattr(data, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    from . import data
    return sorted(set(_WHERE) | set(data.__all__))
