"""Reading model files safely: size, encoding and binary checks before anything parses."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from endocrine.lang.diagnostics import Diagnostic, Span

MAX_BYTES = 1_000_000  # a hormone model is a few kB; anything larger is refused (E006)


@dataclass(frozen=True)
class Source:
    path: str   # as the user named it (used in diagnostics)
    text: str


def span_at(path: str, line: int = 1, col: int = 1, width: int = 1) -> Span:
    return Span(file=path, line=line, col=col, end_line=line, end_col=col + width)


def read_source(path: str | Path, display: str | None = None) -> tuple[Source | None, list[Diagnostic]]:
    """Read a model file; return the text or a diagnostic saying why it cannot be used."""
    name = display or str(path)
    p = Path(path)
    try:
        if p.is_dir():
            return None, [Diagnostic.make("E004", f"'{name}' is a directory, not a model file", span_at(name),
                                          hint="give the path of a .endo file")]
        if not p.is_file():
            what = "does not exist" if not p.exists() else "is not a regular file (a device, pipe or socket)"
            return None, [Diagnostic.make("E004", f"'{name}' {what}", span_at(name),
                                          hint="give the path of a .endo file")]
        size = p.stat().st_size
        if size > MAX_BYTES:
            return None, [Diagnostic.make("E006", f"file is {size} bytes; models are limited to {MAX_BYTES}",
                                          span_at(name), hint="split the model into modules and import them")]
        with open(p, "rb") as fh:       # never more than the limit (a /proc file says size 0)
            data = fh.read(MAX_BYTES + 1)
    except (OSError, ValueError) as e:   # ValueError: a NUL in the path
        why = getattr(e, "strerror", None) or str(e)
        return None, [Diagnostic.make("E004", f"cannot read '{name}': {why}", span_at(name),
                                      hint="check the path and its permissions")]
    return decode_source(data, name)


def decode_source(data: bytes, name: str) -> tuple[Source | None, list[Diagnostic]]:
    if len(data) > MAX_BYTES:
        return None, [Diagnostic.make("E006", f"text is {len(data)} bytes; models are limited to {MAX_BYTES}",
                                      span_at(name), hint="split the model into modules and import them")]
    nul = data.find(b"\x00")
    if nul >= 0:
        line = data.count(b"\n", 0, nul) + 1
        col = nul - (data.rfind(b"\n", 0, nul) + 1) + 1
        return None, [Diagnostic.make("E004", "file contains NUL bytes; it looks like binary data",
                                      span_at(name, line, col), hint="a .endo model is plain UTF-8 text")]
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        line = data.count(b"\n", 0, e.start) + 1
        col = e.start - (data.rfind(b"\n", 0, e.start) + 1) + 1
        return None, [Diagnostic.make("E004", f"byte 0x{data[e.start]:02x} is not valid UTF-8",
                                      span_at(name, line, col), hint="save the file as UTF-8")]
    text = text.replace("\r\n", "\n").replace("\r", "\n")
    return Source(name, text), []
