"""Code generation for C99 (kept for compatibility): the printer is :mod:`endocrine.backend.c`,
over the shared lowering :mod:`endocrine.backend.lowering`."""
from __future__ import annotations

from .backend.c import CODEGEN_VERSION, DEFAULT_FAMILY_SIZE, CPrinter, generate_c
from .backend.names import C_KEYWORDS, cname

__all__ = ["CODEGEN_VERSION", "C_KEYWORDS", "DEFAULT_FAMILY_SIZE", "CPrinter", "cname", "generate_c"]
