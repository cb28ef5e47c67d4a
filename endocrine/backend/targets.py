"""Targets: turn a checked model into a :class:`~endocrine.backend.runtime.Controller`.

The targets come from the registry (:mod:`endocrine.backend.registry`, entry points
``endocrine.targets``): ``reference`` (the interpreter, the meaning of a model), ``numba``
(:mod:`endocrine.backend.numba`), ``c`` (:mod:`endocrine.backend.c`) and ``jax``
(:mod:`endocrine.backend.jax`, with the optional extra ``jax``).

Compiled kernels are cached in ``$ENDOCRINE_CACHE_DIR`` (default ``~/.cache/endocrine``).
"""
from __future__ import annotations

from endocrine.lang import ir
from endocrine.backend import registry
from endocrine.backend.cache import cache_dir
from endocrine.backend.numba import cache_key, numba_module
from endocrine.backend.runtime import Controller

__all__ = ["TARGETS", "cache_dir", "cache_key", "compile_model", "make_controller", "numba_module", "targets"]


def targets() -> list[str]:
    """The targets that give a Controller (argos writes sources only)."""
    return registry.runnable()


TARGETS = tuple(n for n in registry.BUILTIN if n != "argos")   # the targets that run


def make_controller(m: ir.Model, target: str = "numba", params=None, checked: bool = False,
                    families: dict | None = None) -> Controller:
    t = registry.get(target)
    if t.controller is None:
        raise registry.UnknownTarget(f"target '{target}' writes sources only (endocrine compile --target {target} "
                                     f"-o DIR); targets that run are {', '.join(registry.runnable())}")
    why = t.missing() if t.missing else None
    if why:
        raise registry.UnknownTarget(f"target '{target}' is not available: {why}")
    return t.controller(m, params=params, checked=checked, families=families)


def compile_model(model, params=None, target: str = "numba", checked: bool = False) -> Controller:
    """Compile a model (a path to a .endo file, or an IR Model) to a :class:`Controller`.

    ``params`` overrides parameter defaults (no recompilation). ``target="reference"`` gives
    the interpreter with the same interface. ``checked=True`` traps NaN and infinities and
    reports robot, tick, value and .endo line (:class:`endocrine.KernelError`).
    """
    if not isinstance(model, ir.Model):
        from endocrine.lang.frontend import load_model
        model = load_model(model)
    return make_controller(model, target, params, checked)
