"""endocrine: virtual-hormone controllers for robot swarms, written in .endo files.

Front end: :func:`check_file` / :func:`check_text` (diagnostics, IR, graph, analysis).
Kernels: :func:`compile_model` gives a :class:`Controller` (Numba or the reference interpreter).
"""
from __future__ import annotations

__version__ = "0.1.0"

from .frontend import CheckResult, check_file, check_text, load_model  # noqa: E402
from .runtime import Controller, KernelError, Messages, State  # noqa: E402
from .targets import compile_model  # noqa: E402

__all__ = ["__version__", "CheckResult", "check_file", "check_text", "load_model", "compile_model",
           "Controller", "KernelError", "Messages", "State"]
