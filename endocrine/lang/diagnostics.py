"""Diagnostics as data: a code from one catalog, a severity, a message, a span, notes, a hint.

Every stage of the front end *returns* diagnostics; nothing below the CLI prints. The
renderer formats them the way a compiler does::

    >>> d = Diagnostic.make("E104", "undefined name 'hungr'",
    ...     Span(file="bad.endo", line=2, col=14, end_line=2, end_col=19),
    ...     hint="did you mean 'hunger'?")
    >>> print(render(d, {"bad.endo": "hormone h in 0..1 {\\n    stimulus hungr\\n}"}))
    bad.endo:2:14: error[E104]: undefined name 'hungr'
        2 |     stimulus hungr
          |              ^^^^^ did you mean 'hunger'?
"""
from __future__ import annotations

import difflib
from dataclasses import dataclass
from typing import Iterable, Literal

from pydantic import BaseModel, ConfigDict

Severity = Literal["error", "warning"]


class Span(BaseModel):
    """A region of a source file; lines and columns start at 1, ``end_col`` is exclusive."""

    model_config = ConfigDict(frozen=True)

    file: str
    line: int
    col: int
    end_line: int
    end_col: int

    def sort_key(self) -> tuple:
        return (self.file, self.line, self.col)

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.col}"


# The one catalog of diagnostic codes. E = error, W = warning. Each code has a short title;
# docs/language.md lists them all (a test checks the list is complete).
CATALOG: dict[str, str] = {
    # E0xx: reading and syntax
    "E001": "syntax error",
    "E002": "unexpected character",
    "E003": "unexpected end of file",
    "E004": "file cannot be read as UTF-8 text",
    "E005": "empty model",
    "E006": "file too large",
    "E007": "nesting too deep",
    "E008": "invalid literal",
    # E1xx: names and definitions
    "E101": "duplicate definition",
    "E102": "reserved name",
    "E103": "unknown function",
    "E104": "undefined name",
    "E105": "wrong arguments",
    "E106": "undefined state",
    "E107": "undefined family",
    "E108": "unknown message field",
    "E109": "misplaced construct",
    # E2xx: types
    "E201": "expected a boolean",
    "E202": "expected a number",
    "E203": "wrong family index",
    "E204": "family value used without an index",
    "E205": "index on a value that is not a family",
    "E206": "incompatible types",
    # E3xx: imports and composition
    "E301": "import not found",
    "E302": "import cycle",
    "E303": "conflicting definitions",
    "E304": "conflicting transitions",
    "E305": "override of nothing",
    "E306": "conflicting hosts",
    "E307": "imports nested too deep",
    # E4xx: host profile
    "E401": "unknown host profile",
    "E402": "input not provided by the host",
    "E403": "input type differs from the host's",
    "E404": "output the host cannot take",
    "E405": "behaviour not provided by the host",
    "E406": "family not provided by the host",
    "E407": "range outside the host's",
    "E408": "no host profile",
    # E5xx: meaning
    "E501": "same-tick dependency cycle",
    "E502": "decay outside (0, 1]",
    "E503": "possible division by zero",
    "E504": "missing clause",
    "E505": "invalid range",
    "E506": "state machine incomplete",
    "E507": "not a constant",
    "E508": "invalid message",
    "E509": "value outside the parameter's range",
    "E510": "parameter defined in terms of itself",
    "E511": "argument always outside the function's domain",
    "E512": "parameter without a finite value",
    "E513": "duration in seconds without a tick length",
    # W6xx: warnings
    "W601": "unreachable state",
    "W602": "state with no way out",
    "W603": "hormone that nothing reads",
    "W604": "threshold never reached",
    "W605": "unused parameter",
    # W606 (override of an identical definition) was never raised; its number is not reused
    "W607": "argument may leave the function's domain",
    "W608": "output constant outside the host's range",
    # E9xx: the compiler itself
    "E999": "internal compiler error",
}


@dataclass(frozen=True)
class Diagnostic:
    """One finding. ``code`` is a key of :data:`CATALOG`; the severity follows its letter."""

    code: str
    message: str
    span: Span | None
    notes: tuple[str, ...] = ()
    hint: str | None = None

    @property
    def severity(self) -> Severity:
        return "warning" if self.code.startswith("W") else "error"

    @classmethod
    def make(cls, code: str, message: str, span: Span | None, *, notes: Iterable[str] = (),
             hint: str | None = None) -> "Diagnostic":
        if code not in CATALOG:
            raise KeyError(f"diagnostic code {code} is not in the catalog")
        return cls(code, message, span, tuple(notes), hint)

    def sort_key(self) -> tuple:
        return self.span.sort_key() if self.span else ("", 0, 0)

    def to_json(self) -> dict:
        return {
            "code": self.code,
            "severity": self.severity,
            "title": CATALOG[self.code],
            "message": self.message,
            "span": self.span.model_dump() if self.span else None,
            "notes": list(self.notes),
            "hint": self.hint,
        }


def too_deep(span: Span | None) -> Diagnostic:
    """E007 for input deeper than Python can walk (a huge expression chain)."""
    return Diagnostic.make("E007", "an expression is nested too deeply (or is too long) to process", span,
                           hint="split long expressions into several 'let' values")


def sort_diagnostics(diags: Iterable[Diagnostic]) -> list[Diagnostic]:
    """Sorted by position, duplicates (same code, span and message) removed."""
    seen, out = set(), []
    for d in sorted(diags, key=Diagnostic.sort_key):
        key = (d.code, d.span, d.message)
        if key not in seen:
            seen.add(key)
            out.append(d)
    return out


def has_errors(diags: Iterable[Diagnostic]) -> bool:
    return any(d.severity == "error" for d in diags)


def did_you_mean(name: str, candidates: Iterable[str]) -> str | None:
    """A hint naming the closest candidate, or None.

    >>> did_you_mean("hungr", ["hunger", "sleep"])
    "did you mean 'hunger'?"
    """
    close = difflib.get_close_matches(name, sorted(set(candidates)), n=1, cutoff=0.6)
    return f"did you mean '{close[0]}'?" if close else None


def render(d: Diagnostic, sources: dict[str, str] | None = None, color: bool = False) -> str:
    """Format one diagnostic like a compiler: location, code, message, the line, a caret."""
    sev = d.severity
    loc = f"{d.span}: " if d.span else ""
    head = f"{loc}{sev}[{d.code}]: {d.message}"
    if color:
        c = "\x1b[1;31m" if sev == "error" else "\x1b[1;33m"
        head = f"\x1b[1m{loc}\x1b[0m{c}{sev}[{d.code}]\x1b[0m\x1b[1m: {d.message}\x1b[0m"
    lines = [head]
    text = (sources or {}).get(d.span.file) if d.span else None
    hint_done = False
    if text is not None and d.span is not None:
        src_lines = text.split("\n")
        if 1 <= d.span.line <= len(src_lines):
            src = src_lines[d.span.line - 1].replace("\t", " ")
            if len(src) > 200:
                src = src[:200] + " ..."
            num = str(d.span.line)
            pad = " " * len(num)
            start = max(d.span.col, 1)
            end = d.span.end_col if d.span.end_line == d.span.line else len(src) + 1
            width = max(1, min(end, len(src) + 1) - start)
            caret = " " * (start - 1) + "^" * width
            lines.append(f"    {num} | {src}")
            tail = f" {d.hint}" if d.hint else ""
            lines.append(f"    {pad} | {caret}{tail}")
            hint_done = True
    for note in d.notes:
        lines.append(f"    = note: {note}")
    if d.hint and not hint_done:
        lines.append(f"    = hint: {d.hint}")
    return "\n".join(lines)
