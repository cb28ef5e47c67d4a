"""``endocrine fmt``: lay a model out the one way, keeping every comment and every alignment.

The formatter works on tokens, not on the syntax tree, so nothing a person wrote is lost: it
re-indents (4 spaces per ``{``, continuation lines 4 more), puts one space between tokens
where the language reads that way (``a * b``, ``f(x, y)``, ``0..250``, ``sat=250`` inside a call,
``name: type``), keeps runs of spaces people use to line up columns, starts every definition
on its own line, keeps at most one blank line, drops trailing spaces and ends the file with
one newline. It refuses (:class:`FormatError`) a file with syntax errors, and it checks its
own output: the same tokens, the same comments, the same model.

>>> print(format_text('model m host foraging\\nparam a=1 "x" #  note\\n  hormone h in 0..1 {decay 0.9\\nstimulus a*-2}'), end="")
model m host foraging
param a = 1 "x"  #  note
hormone h in 0..1 { decay 0.9
    stimulus a * -2 }
"""
from __future__ import annotations

import re
from dataclasses import dataclass

from endocrine.lang.diagnostics import Diagnostic
from endocrine.lang.parse import item_starts, parse_recovering
from endocrine.lang.source import Source

_TOKEN = re.compile(r"""
    (?P<nl>\n) | (?P<ws>[ \t\f\v\r]+) | (?P<comment>\#[^\n]*) | (?P<string>"([^"\\\n]|\\.)*")
  | (?P<number>[0-9]+(\.[0-9]+)?([eE][+-]?[0-9]+)?) | (?P<name>[A-Za-z_][A-Za-z0-9_]*)
  | (?P<op>->|\.\.|<=|>=|==|!=|\*\*|[-+*/<>=]) | (?P<punct>[{}()\[\],:.]) | (?P<other>.)
""", re.VERBOSE)

# Words after which '(' / '[' open a group, not a call or an index, and after which '-' is unary.
KEYWORDS = {"model", "host", "import", "family", "from", "param", "input", "hormone", "in", "base",
            "decay", "init", "stimulus", "inhibitor", "when", "unless", "let", "memory", "every", "on",
            "enter", "emit", "output", "states", "initial", "override", "if", "then", "else", "or",
            "and", "not", "true", "false", "for", "where", "tick", "over"}
_CLAUSE_WORDS = {"base", "decay", "init", "stimulus", "inhibitor", "every", "on", "override", "}"}


class FormatError(Exception):
    """The file cannot be formatted; ``diagnostics`` says why when it has syntax errors."""

    def __init__(self, message: str, diagnostics: list[Diagnostic] | None = None):
        super().__init__(message)
        self.diagnostics = diagnostics or []


@dataclass
class _Tok:
    kind: str
    text: str
    pos: int
    gap: str           # the spaces before it on its line ("" at a line start)
    newlines: int      # line breaks between the previous token and this one


def _tokens(text: str) -> list[_Tok]:
    out: list[_Tok] = []
    gap, nls = "", 0
    for m in _TOKEN.finditer(text):
        k = m.lastgroup
        if k == "nl":
            nls, gap = nls + 1, ""
        elif k == "ws":
            gap = m.group()
        else:
            out.append(_Tok(k, m.group(), m.start(), gap, nls))
            gap, nls = "", 0
    return out


def _unary(prev: _Tok | None) -> bool:
    """Is a '-' after ``prev`` a sign (not a subtraction)?"""
    if prev is None:
        return True
    if prev.kind == "op" or prev.text in ("(", "[", ",", "{", ":"):
        return True
    return prev.kind == "name" and prev.text in KEYWORDS and prev.text not in ("true", "false")


def _space(a: _Tok, b: _Tok, before_a: _Tok | None, brackets: list[str]) -> str:
    """The canonical gap between two tokens on one line: '' or ' '."""
    if b.kind == "comment":
        return "  "
    if b.text in (",", ")", "]", ":", ".") or a.text in ("(", "[", "."):
        return ""
    if a.text == ".." or b.text == "..":
        return ""
    if b.text in ("(", "[") and (a.kind == "name" and a.text not in KEYWORDS or a.text in (")", "]")):
        return ""                                      # a call or an index
    if a.text == "-" and _unary(before_a):
        return ""
    if "=" in (a.text, b.text) and brackets and brackets[-1] == "(":
        return ""                                      # a named argument: sat=250
    return " "


def _statement_start(toks: list[_Tok], i: int, brackets: list[str], starts: set[int]) -> bool:
    t = toks[i]
    if t.kind == "comment" or t.pos in starts or (t.text == "host" and not brackets):
        return True
    if not brackets:
        return False
    if brackets[-1] != "{":
        return False
    if t.text in _CLAUSE_WORDS:
        return True
    nxt = toks[i + 1].text if i + 1 < len(toks) else ""
    return t.kind == "name" and nxt in (":", "=", ",", "}")     # a state, an assignment, a member


def format_text(text: str, path: str = "<text>") -> str:
    """The formatted text; FormatError if it has syntax errors or formatting would change it."""
    src = Source(path, text.replace("\r\n", "\n").replace("\r", "\n"))
    parsed = parse_recovering(src)
    if parsed.diagnostics:
        n = len(parsed.diagnostics)
        raise FormatError(f"{path}: {n} error{'s' if n != 1 else ''} in the syntax; not formatted",
                          parsed.diagnostics)
    out = _layout(src.text)
    _same_model(src.text, out, path)
    return out


def _layout(text: str) -> str:
    toks = _tokens(text)
    starts = set(item_starts(text))
    lines: list[str] = []
    cur: list[str] = []
    brackets: list[str] = []          # open brackets
    bases: list[int] = []             # the indentation of each open bracket's content
    indent = 0                        # this line's indentation
    prev: _Tok | None = None
    before_prev: _Tok | None = None
    for i, t in enumerate(toks):
        new_line = prev is None or t.newlines > 0 or (t.pos in starts and not brackets)
        if new_line:
            if cur:
                lines.append("".join(cur).rstrip())
                cur = []
            if prev is not None and t.newlines > 1 and lines:
                lines.append("")
            orig = len(t.gap.expandtabs(4)) if t.newlines > 0 or prev is None else 0
            base = bases[-1] if bases else 0
            if t.text in ("}", ")", "]") and bases:
                indent = bases[-1] - 4
            elif _statement_start(toks, i, brackets, starts) or (brackets and brackets[-1] != "{"):
                indent = base if not brackets or brackets[-1] == "{" else max(base, orig)
            else:
                indent = max(base + 4, orig)           # a continuation line
            cur.append(" " * indent)
        else:
            want = _space(prev, t, before_prev, brackets)
            keep = want != "" and len(t.gap) >= 2 and set(t.gap) == {" "}
            cur.append(t.gap if keep else want)
        cur.append(t.text)
        if t.text in ("{", "(", "["):
            brackets.append(t.text)
            bases.append(indent + 4)
        elif t.text in ("}", ")", "]") and brackets:
            brackets.pop()
            bases.pop()
        before_prev, prev = prev, t
    if cur:
        lines.append("".join(cur).rstrip())
    while lines and not lines[-1]:
        lines.pop()
    return "\n".join(lines) + "\n" if lines else ""


def _same_model(before: str, after: str, path: str) -> None:
    """The formatter's own check: the same tokens, comments and model (spans aside)."""
    from endocrine.lang.lower import lower
    from endocrine.lang.loader import _shape
    a = [(t.kind, t.text) for t in _tokens(before)]
    b = [(t.kind, t.text) for t in _tokens(after)]
    if a != b:
        raise FormatError(f"{path}: formatting would change the text (an internal error); not formatted")
    trees = []
    for text in (before, after):
        res = parse_recovering(Source(path, text))
        if res.diagnostics or res.tree is None:
            raise FormatError(f"{path}: the formatted text does not parse (an internal error); not formatted")
        mod, d = lower(res.tree, path)
        trees.append(_shape(mod) if mod is not None else d)
    if trees[0] != trees[1]:
        raise FormatError(f"{path}: formatting would change the model (an internal error); not formatted")
