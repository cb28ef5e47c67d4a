"""Where the engine's compiled code is cached, and when it is stale.

Numba's own cache is keyed by each function's source file alone, so a loop compiled against
an older ``physics.py`` would be loaded again after that file changed. The engine's functions
are therefore cached under ``$ENDOCRINE_CACHE_DIR/engine-<hash>/`` (default
``~/.cache/endocrine``), where the hash covers every source file of the engine and the host
declaration: any change compiles the whole engine again, once, for every model.
"""
from __future__ import annotations

import hashlib
import importlib.util
import os
from pathlib import Path

from numba.core import caching

from ..host import BEHAVIOUR_DECLS

ENGINE_DIR = Path(__file__).resolve().parent


def _sources() -> list[Path]:
    """The engine's sources, the host declaration, and the module of every behaviour declared
    with a function outside the engine (``Behaviour.fn``; ``host.declare_behaviour``)."""
    out = sorted(ENGINE_DIR.glob("*.py")) + [ENGINE_DIR.parent / "host.py"]
    for b in BEHAVIOUR_DECLS:
        if b.fn:
            spec = importlib.util.find_spec(b.fn.partition(":")[0])
            if spec is None or not spec.origin:
                raise LookupError(f"behaviour '{b.name}': no module for its function '{b.fn}'")
            out.append(Path(spec.origin))
    return out


_SOURCES = _sources()
ENGINE_HASH = hashlib.sha256(b"".join(p.read_bytes() for p in _SOURCES)
                             + repr([(b.name, b.fn) for b in BEHAVIOUR_DECLS]).encode()).hexdigest()[:16]


def engine_cache_dir() -> Path:
    base = Path(os.environ.get("ENDOCRINE_CACHE_DIR") or Path.home() / ".cache" / "endocrine")
    return base / f"engine-{ENGINE_HASH}"


class EngineCacheLocator(caching._SourceFileBackedLocatorMixin, caching._CacheLocator):
    """Numba cache locator for the engine's files (see the module docstring)."""

    def __init__(self, py_func, py_file):
        self._py_file = py_file
        self._lineno = py_func.__code__.co_firstlineno
        self._cache_path = str(engine_cache_dir())

    def get_cache_path(self):
        return self._cache_path

    def get_source_stamp(self):
        return ENGINE_HASH

    @classmethod
    def from_function(cls, py_func, py_file):
        try:
            if Path(py_file).resolve().parent != ENGINE_DIR and Path(py_file).resolve() not in _SOURCES:
                return None
        except OSError:
            return None
        self = cls(py_func, py_file)
        try:
            self.ensure_cache_path()
        except OSError:
            return None
        return self


if EngineCacheLocator not in caching.CacheImpl._locator_classes:
    caching.CacheImpl._locator_classes.insert(0, EngineCacheLocator)
