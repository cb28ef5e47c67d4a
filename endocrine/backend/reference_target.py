"""The reference interpreter as a target (:mod:`endocrine.reference`): the meaning of a model."""
from __future__ import annotations

from .registry import Target


def controller(m, params=None, checked: bool = False, families=None):
    from ..reference import Reference
    from ..runtime import Controller
    return Controller(m, Reference(m), "reference", params, checked=checked)


TARGET = Target("reference", "the reference interpreter (NumPy): slow, the meaning of a model", controller)
