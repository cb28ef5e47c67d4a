"""Code generation for the Numba target (kept for compatibility): the printer is
:mod:`endocrine.backend.numba`, over the shared lowering :mod:`endocrine.backend.lowering`."""
from __future__ import annotations

from .backend.numba import CODEGEN_VERSION, SIGNATURE, NumbaPrinter, generate

__all__ = ["CODEGEN_VERSION", "SIGNATURE", "NumbaPrinter", "generate"]
