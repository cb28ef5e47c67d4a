"""The reference interpreter as a target (:mod:`endocrine.backend.reference`): the meaning of a model."""
from __future__ import annotations

from endocrine.backend.registry import Target


def controller(m, params=None, checked: bool = False, families=None):
    from endocrine.backend.reference import Reference
    from endocrine.backend.runtime import Controller
    return Controller(m, Reference(m), "reference", params, checked=checked)


TARGET = Target("reference", "the reference interpreter (NumPy): slow, the meaning of a model", controller)
