"""Targets: turn a checked model into a kernel with the runtime signature.

* ``reference``: :class:`endocrine.reference.Reference`, the meaning of the model.
* ``numba``: generated source (:mod:`endocrine.codegen`) written to an on-disk cache, keyed by
  a hash of the IR, the options and the versions of endocrine, Numba, NumPy and Python, and
  compiled with ``numba.njit(cache=True)``: a second compile of the same model loads the
  machine code from the cache.

The cache lives in ``$ENDOCRINE_CACHE_DIR`` (default ``~/.cache/endocrine``).
"""
from __future__ import annotations

import hashlib
import importlib.util
import os
import platform
import sys
import threading
from pathlib import Path

import numpy as np

from . import __version__, ir
from .codegen import CODEGEN_VERSION, generate
from .runtime import Controller

TARGETS = ("numba", "reference", "c")


def cache_dir() -> Path:
    d = Path(os.environ.get("ENDOCRINE_CACHE_DIR") or Path.home() / ".cache" / "endocrine") / "kernels"
    d.mkdir(parents=True, exist_ok=True)
    return d


def cache_key(m: ir.Model, checked: bool) -> str:
    import numba
    h = hashlib.sha256()
    for part in (m.model_dump_json(), f"checked={checked}", __version__, CODEGEN_VERSION, numba.__version__,
                 np.__version__, platform.python_version(), platform.machine()):
        h.update(part.encode() + b"\0")
    return h.hexdigest()[:24]


_LOCK = threading.RLock()


def numba_module(m: ir.Model, checked: bool = False):
    """(module, source, spans, cache hit?) for a model's Numba kernel (thread-safe)."""
    with _LOCK:
        return _numba_module(m, checked)


def _numba_module(m: ir.Model, checked: bool = False):
    key = cache_key(m, checked)
    source, spans = generate(m, checked)
    path = cache_dir() / f"endo_{key}.py"
    hit = path.is_file() and path.read_text(encoding="utf-8") == source
    if not hit:
        tmp = path.with_suffix(f".tmp{os.getpid()}_{threading.get_ident()}")
        tmp.write_text(source, encoding="utf-8")
        os.replace(tmp, path)
    name = f"endocrine_kernel_{key}"
    mod = sys.modules.get(name)
    if mod is None:
        spec = importlib.util.spec_from_file_location(name, path)
        mod = importlib.util.module_from_spec(spec)
        sys.modules[name] = mod
        spec.loader.exec_module(mod)
    return mod, source, spans, hit


def make_controller(m: ir.Model, target: str = "numba", params=None, checked: bool = False,
                    families: dict | None = None) -> Controller:
    if target == "c":
        from .target_c import c_controller
        return c_controller(m, families, params)
    if target == "reference":
        from .reference import Reference
        return Controller(m, Reference(m), "reference", params, checked=checked)
    if target == "numba":
        mod, source, spans, _ = numba_module(m, checked)
        ctl = Controller(m, mod.step, "numba", params, checked=checked, source=source, spans=spans)
        ctl.module_path = mod.__file__
        return ctl
    raise ValueError(f"unknown target '{target}'; targets are {', '.join(TARGETS)}")


def compile_model(model, params=None, target: str = "numba", checked: bool = False) -> Controller:
    """Compile a model (a path to a .endo file, or an IR Model) to a :class:`Controller`.

    ``params`` overrides parameter defaults (no recompilation). ``target="reference"`` gives
    the interpreter with the same interface. ``checked=True`` traps NaN and infinities and
    reports robot, tick, value and .endo line (:class:`endocrine.KernelError`).
    """
    if not isinstance(model, ir.Model):
        from .frontend import load_model
        model = load_model(model)
    return make_controller(model, target, params, checked)
