"""Fewer cyclic garbage collections while a model is checked or compiled.

Checking and compiling build one large graph of objects (the parse tree, the syntax tree, the
IR, the lowered statements) that lives until the end and forms few reference cycles. With
Python's default thresholds (700, 10, 10) every full collection walks all of it again: on a
3,000-hormone model that was a quarter of the CPU time of ``compile --target c`` and grew
faster than the model (``benchmarks/check_scaling.py --c-generation``). Inside
:func:`few_collections` the young generation is collected after 200,000 allocations instead
of 700 (so the older ones rarely); the thresholds are put back afterwards. Memory is still
reclaimed by reference counting as usual; only cycles wait longer.
"""
from __future__ import annotations

import gc
from contextlib import contextmanager

THRESHOLDS = (200_000, 30, 30)


@contextmanager
def few_collections():
    """Run the body with :data:`THRESHOLDS` (unless the collector is tuned higher already)."""
    before = gc.get_threshold()
    if before[0] < THRESHOLDS[0]:
        gc.set_threshold(*THRESHOLDS)
    try:
        yield
    finally:
        gc.set_threshold(*before)
