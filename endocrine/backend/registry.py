"""The targets, found through the ``endocrine.targets`` entry points (pyproject.toml), as the
Pygments lexer is. A package adds a target by declaring one::

    [project.entry-points."endocrine.targets"]
    mytarget = "mypackage.backend:TARGET"

where ``TARGET`` is a :class:`Target`. Nothing here imports a target: each is loaded when
first asked for, so targets never import each other and an optional one (jax) costs nothing
until it is used.
"""
from __future__ import annotations

from dataclasses import dataclass
from importlib import import_module, metadata
from typing import Callable, Optional

GROUP = "endocrine.targets"
# the targets endocrine itself ships (used when the package metadata is not installed)
BUILTIN = {"reference": "endocrine.backend.reference_target:TARGET", "numba": "endocrine.backend.numba:TARGET",
           "c": "endocrine.backend.c_build:TARGET", "jax": "endocrine.backend.jax:TARGET",
           "argos": "endocrine.backend.argos:TARGET"}


@dataclass(frozen=True)
class Target:
    name: str
    description: str
    controller: Optional[Callable]       # (model, params=None, checked=False, families=None) -> Controller,
                                         # or None for a target that only writes sources (argos)
    source: Optional[Callable] = None    # (model, checked=False) -> generated source text, for `compile`
    output: str = "file"                 # what `compile -o` writes: a file, or a directory
    suffix: str = ""                     # file name ending of the generated source
    missing: Optional[Callable] = None   # () -> None when usable, else why not (a missing extra)
    write: Optional[Callable] = None     # (model, folder) -> the files written, for a target whose
                                         # output is several files (output="dir"; argos)


class UnknownTarget(ValueError):
    pass


_CACHE: dict[str, Target] = {}


_SPECS: dict[str, str] | None = None


def _specs() -> dict[str, str]:
    # The installed entry points are read once a process: reading them scans every installed
    # distribution's metadata (~0.03 s each time; the command line asks a dozen times at start-up).
    global _SPECS
    if _SPECS is None:
        specs = dict(BUILTIN)
        try:
            for ep in metadata.entry_points(group=GROUP):
                specs[ep.name] = ep.value
        except Exception:          # broken metadata: the built-in targets still work
            pass
        _SPECS = specs
    return dict(_SPECS)


def names() -> list[str]:
    """Every target's name, the built-in ones first."""
    specs = _specs()
    return [n for n in BUILTIN if n in specs] + sorted(n for n in specs if n not in BUILTIN)


def get(name: str) -> Target:
    if name not in _CACHE:
        specs = _specs()
        if name not in specs:
            raise UnknownTarget(f"unknown target '{name}'; targets are {', '.join(names())}")
        mod, _, attr = specs[name].partition(":")
        t = getattr(import_module(mod), attr)
        if not isinstance(t, Target) or t.name != name:
            raise UnknownTarget(f"entry point '{name}' ({specs[name]}) is not an endocrine Target named '{name}'")
        _CACHE[name] = t
    return _CACHE[name]


def with_source() -> list[str]:
    """Targets that `endocrine compile` can write."""
    return [n for n in names() if get(n).source is not None or get(n).write is not None]


def runnable() -> list[str]:
    """Targets that give a :class:`~endocrine.Controller` (for `run`, `verify`, ``compile_model``)."""
    return [n for n in names() if get(n).controller is not None]
