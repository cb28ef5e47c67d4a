"""Status lines and progress for long work, on stderr: how chatty the commands are.

One verbosity for the process (the CLI's ``--quiet`` and ``--verbose`` set it): 0 quiet (results
and errors only), 1 normal (status lines such as "compiling <model>"), 2 verbose (timings and
details). :class:`LineProgress` prints plain progress lines where no progress bar can be
drawn (stderr not a terminal: CI logs, notebooks, pipes).

>>> import io
>>> out = io.StringIO()
>>> p = LineProgress("demo", stream=out, clock=iter(range(100)).__next__)
>>> p(0, 4)
>>> for _ in range(4):
...     p(1, None)
>>> print(out.getvalue(), end="")
demo: 4 replicates to run
demo: 1/4 replicates (25%), 1 s, about 3 s left
demo: 2/4 replicates (50%), 2 s, about 2 s left
demo: 3/4 replicates (75%), 3 s, about 1 s left
demo: 4/4 replicates (100%), 4 s
"""
from __future__ import annotations

import sys
import time
from typing import Callable, TextIO

QUIET, NORMAL, VERBOSE = 0, 1, 2
_level = NORMAL


def level() -> int:
    """The current verbosity: 0 quiet, 1 normal, 2 verbose."""
    return _level


def set_level(value: int) -> None:
    global _level
    _level = int(value)


def status(message: str, at: int = NORMAL) -> None:
    """Print a status line on stderr when the verbosity is at least ``at``."""
    if _level >= at:
        print(message, file=sys.stderr, flush=True)


class LineProgress:
    """A progress callback ``(n, total)`` that prints lines: ``(done, total)`` starts (or
    restarts) a count, ``(k, None)`` adds ``k`` finished items. A line every ``fraction`` of the
    total, or every ``seconds``, whichever comes first, and one at the end; every item when
    verbose."""

    def __init__(self, label: str, stream: TextIO | None = None, fraction: float = 0.1, seconds: float = 30.0,
                 every_item: bool | None = None, unit: str = "replicates", clock: Callable[[], float] = time.monotonic):
        self.label, self.unit, self._unit0 = label, unit, unit
        self.stream = stream
        self.fraction, self.seconds = fraction, seconds
        self.every_item = (_level >= VERBOSE) if every_item is None else every_item
        self.clock = clock
        self.done = self.total = self.start = 0
        self.phase = 0
        self._last_t = self._last_step = 0

    def section(self, label: str, unit: str | None = None) -> None:
        """Name what the next counts are for (a study of a reproduction), and what they count
        (``unit``; the unit given at construction when None).

        >>> import io
        >>> out = io.StringIO()
        >>> p = LineProgress("ch4", stream=out, clock=iter(range(100)).__next__)
        >>> p.section("ch4 octagon GA, 5 robots", unit="GA simulations")
        >>> p(0, 2)
        >>> p.section("ch4 octagon")
        >>> p(0, 3)
        >>> print(out.getvalue(), end="")
        ch4 octagon GA, 5 robots: 2 GA simulations to run
        ch4 octagon: 3 replicates to run
        """
        self.label, self.phase = label, 0
        self.unit = unit or self._unit0

    def _print(self, text: str) -> None:
        print(text, file=self.stream or sys.stderr, flush=True)

    def __call__(self, n: int, total: int | None) -> None:
        now = self.clock()
        if total is not None:
            self.phase += 1
            self.done, self.total, self.start0 = n, total, n
            self.start = self._last_t = now
            self._last_step = 0
            todo = total - n
            label = self.label if self.phase == 1 else f"{self.label} (part {self.phase})"
            self._label = label
            self._print(f"{label}: {todo} {self.unit} to run" + (f" ({n} already stored)" if n else ""))
            return
        self.done += n
        ran = self.done - self.start0
        todo = max(self.total - self.start0, 1)
        step = int(ran / todo / self.fraction) if self.fraction > 0 else 0
        end = self.done >= self.total
        if not (end or self.every_item or step > self._last_step or now - self._last_t >= self.seconds):
            return
        self._last_step, self._last_t = step, now
        elapsed = now - self.start
        line = f"{self._label}: {self.done}/{self.total} {self.unit} ({100 * self.done / max(self.total, 1):.0f}%), {elapsed:.0f} s"
        if not end and ran > 0:
            left = elapsed / ran * (self.total - self.done)
            line += f", about {left:.0f} s left"
        self._print(line)
