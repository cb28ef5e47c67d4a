"""endocrine: virtual-hormone controllers for robot swarms, written in .endo files.

Front end: :func:`check_file` / :func:`check_text` (diagnostics, IR, graph, analysis).
Kernels: :func:`compile_model` gives a :class:`Controller` (Numba or the reference interpreter).
Simulations and experiments (:mod:`endocrine.lab.api`, loaded on first use, with pandas):
:func:`run`, :func:`experiment`, :func:`reproduce`, :func:`load_results`; pictures:
:func:`draw`. See docs/python-api.md.
"""
from __future__ import annotations

from endocrine._version import __version__  # noqa: E402,F401

import sys as _sys
from pathlib import Path as _Path

# The simulator is the repository's sim/ folder, installed as endocrine.sim (the wheel maps it
# there; no top-level `sim` package is installed). In a source checkout or an editable install
# endocrine.sim is found in that folder:
_SOURCE_SIM = _Path(__file__).resolve().parent.parent / "sim"
if not (_Path(__file__).resolve().parent / "sim").is_dir() and (_SOURCE_SIM / "__init__.py").is_file():
    import importlib.abc as _abc
    import importlib.util as _util

    class _SourceSim(_abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name == "endocrine.sim":
                return _util.spec_from_file_location(name, _SOURCE_SIM / "__init__.py",
                                                     submodule_search_locations=[str(_SOURCE_SIM)])
            return None

    if not any(type(f).__name__ == "_SourceSim" for f in _sys.meta_path):
        _sys.meta_path.insert(0, _SourceSim())

# Every public name is loaded on first use (a module ``__getattr__``): ``import endocrine``, and
# so every ``python -m endocrine`` command and every ``import endocrine.x``, costs no pydantic,
# numpy or networkx until a name that needs them is used. ``endocrine.check_file`` etc. work as
# before; the front end's names load the front end (pydantic, the IR), the kernels' load numpy,
# the simulator's API loads pandas and the engine.
_LAZY = {name: ("lang.frontend", name) for name in ("CheckResult", "check_file", "check_text", "load_model")}
_LAZY.update({name: ("backend.runtime", name) for name in ("Controller", "KernelError", "Messages", "State")})
_LAZY["compile_model"] = ("backend.targets", "compile_model")
_LAZY.update({name: ("lab.api", name) for name in ("run", "experiment", "reproduce", "load_results", "prepare",
                                                   "simulate", "RunResult", "ExperimentResult", "ReproduceResult",
                                                   "Results", "EndocrineError")})
_LAZY["draw"] = ("lang.frontend", "draw_model")
_LAZY["ModelGraph"] = ("lang.drawing", "ModelGraph")


def __getattr__(name):
    where = _LAZY.get(name)
    if where is None:
        raise AttributeError(f"module 'endocrine' has no attribute '{name}'")
    import importlib
    value = getattr(importlib.import_module(f"{__name__}.{where[0]}"), where[1])
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_LAZY))


__all__ = ["__version__"] + sorted(_LAZY)
