"""Stage 1: text -> Lark parse tree, or a syntax diagnostic with its position.

Lark stays inside this module and :mod:`endocrine.lower`.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field, replace
from functools import lru_cache

from lark import Lark, Token, Tree
from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken

from ._resources import grammar_path
from .diagnostics import Diagnostic, Span
from .source import Source, span_at

# The one nesting limit of the language (E007): brackets, and operations inside one expression
# (each operator, 'not', unary minus, 'if', '**', call, index, field or reduction is a level).
# Every later stage - the lowering, the resolver, the IR's JSON form, the Python and C code
# generators and their compilers - handles expressions of this depth; deeper ones are refused
# here with a location, before anything recurses over them.
MAX_DEPTH = 64
DEPTH_HINT = "name intermediate values with 'let'"

# Lark tree nodes that are one level of an expression (the grammar's expression aliases)
_EXPR_NODES = frozenset({"ifelse", "or_op", "and_op", "not_op", "compare", "binary", "neg", "pow", "index",
                         "attr", "call", "kwarg", "comprehension", "selection", "where"})

# How terminals are named to a user.
_TERMINAL_NAMES = {
    "NAME": "a name", "NUMBER": "a number", "STRING": "a string", "COMP_OP": "a comparison",
    "ADD_OP": "'+' or '-'", "MUL_OP": "'*' or '/'", "LBRACE": "'{'", "RBRACE": "'}'",
    "LPAR": "'('", "RPAR": "')'", "LSQB": "'['", "RSQB": "']'", "COLON": "':'", "COMMA": "','",
    "EQUAL": "'='", "MINUS": "'-'", "DOT": "'.'", "$END": "end of file", "__ANON_0": "'->'",
}


@lru_cache(maxsize=1)
def parser() -> Lark:
    """The LALR parser. Building its tables takes about a second, so Lark caches them (in the
    system's temporary folder, under a name that includes the grammar's hash and Lark's version);
    a cache that cannot be written or read only costs that second."""
    text = grammar_path().read_text(encoding="utf-8")
    kw = dict(parser="lalr", lexer="contextual", propagate_positions=True, maybe_placeholders=True, start="start")
    try:
        return Lark(text, cache=True, **kw)
    except (OSError, EOFError, ValueError):
        return Lark(text, **kw)


def _terminal_text(name: str) -> str:
    if name in _TERMINAL_NAMES:
        return _TERMINAL_NAMES[name]
    try:
        pattern = parser().get_terminal(name).pattern
        if pattern.type == "str":
            return f"'{pattern.value}'"
    except (KeyError, AttributeError):
        pass
    return name.lower()


def _expected(names) -> str:
    words = sorted({_terminal_text(n) for n in names})
    if len(words) > 8:
        words = words[:8] + ["..."]
    return ", ".join(words)


def _nesting(src: Source) -> Diagnostic | None:
    depth, line, col = 0, 1, 0
    in_comment = in_string = False
    for ch in src.text:
        col += 1
        if ch == "\n":
            line, col, in_comment, in_string = line + 1, 0, False, False
            continue
        if in_comment:
            continue
        if in_string:
            if ch == '"':
                in_string = False
            continue
        if ch == "#":
            in_comment = True
        elif ch == '"':
            in_string = True
        elif ch in "([{":
            depth += 1
            if depth > MAX_DEPTH:
                return Diagnostic.make("E007", f"brackets nested more than {MAX_DEPTH} deep",
                                       span_at(src.path, line, col),
                                       hint=DEPTH_HINT)
        elif ch in ")]}":
            depth = max(0, depth - 1)
    return None


def parse(src: Source) -> tuple[Tree | None, list[Diagnostic]]:
    """Parse one source: the tree, or None and every syntax error (see :func:`parse_recovering`,
    which also gives the tree of what parsed)."""
    res = parse_recovering(src)
    return (None if res.diagnostics else res.tree), res.diagnostics


@dataclass
class ParseResult:
    """A parse that went on past syntax errors.

    ``tree`` is the parse of the file with every broken item blanked out (so spans are those of
    the original text), or None when nothing usable is left (the header is broken, the file is
    empty or nested too deep). ``broken`` lists the blanked regions; ``broken_names`` the names
    those items declared (so that later stages can keep quiet about them).
    """
    tree: Tree | None
    diagnostics: list[Diagnostic]
    broken: list[tuple[int, int]] = field(default_factory=list)
    broken_names: set[str] = field(default_factory=set)
    broken_kinds: set[str] = field(default_factory=set)


MAX_SYNTAX_ERRORS = 100
MAX_REPARSED_CHARS = 20_000_000   # bounds the work of recovery on a large file

# An item starts (outside strings and comments) at one of these words, at 'on enter NAME {', or
# at 'NAME ->'. None of them can occur inside another item, so they are where a parse re-syncs.
_ITEM_WORDS = {"import", "family", "param", "input", "hormone", "let", "memory", "emit", "output",
               "states", "initial", "override"}
_LEX = re.compile(r'(?P<ws>\s+)|(?P<comment>#[^\n]*)|(?P<string>"([^"\\\n]|\\.)*"?)|'
                  r'(?P<name>[A-Za-z_][A-Za-z0-9_]*)|(?P<arrow>->)|(?P<other>.)')
_DECL = re.compile(r"(?:override\s+)?(param|input|hormone|let|memory|emit|output|family|initial|states|"
                   r"import)\b\s*([A-Za-z_][A-Za-z0-9_]*)?")


def item_starts(text: str) -> list[int]:
    r"""Offsets where top-level items begin (the first is the model header, at its first token).

    >>> t = 'model m\nparam a = 1\nx -> y when a > 1 on enter x { m = 1 }'
    >>> [t[i:i + 5] for i in item_starts(t)]
    ['model', 'param', 'x -> ', 'on en']
    """
    toks = [(m.lastgroup, m.start(), m.group()) for m in _LEX.finditer(text)
            if m.lastgroup not in ("ws", "comment")]
    starts: list[int] = [toks[0][1]] if toks else []
    prev_override = False
    for i, (kind, pos, word) in enumerate(toks):
        nxt = toks[i + 1] if i + 1 < len(toks) else None
        start = False
        if kind == "name" and word in _ITEM_WORDS:
            start = not prev_override
        elif kind == "name" and word == "on":
            start = (i + 3 < len(toks) and toks[i + 1][2] == "enter" and toks[i + 2][0] == "name"
                     and toks[i + 3][2] == "{")
        elif kind == "name" and nxt is not None and nxt[0] == "arrow":
            start = not prev_override
        elif kind == "name" and word == "tick" and nxt is not None and nxt[2][:1].isdigit():
            start = True        # 'tick 0.1 s' (elsewhere 'tick' is an ordinary name)
        if start and pos > starts[-1]:
            starts.append(pos)
        prev_override = kind == "name" and word == "override"
    return starts


def _blank(text: str, lo: int, hi: int) -> str:
    return text[:lo] + "".join(c if c == "\n" else " " for c in text[lo:hi]) + text[hi:]


def _error_offset(text: str, e: UnexpectedInput) -> int:
    if isinstance(e, UnexpectedToken) and e.token.type != "$END":
        return e.token.start_pos if e.token.start_pos is not None else len(text)
    if isinstance(e, UnexpectedCharacters):
        return e.pos_in_stream
    return len(text)


def parse_recovering(src: Source) -> ParseResult:
    """Parse one source; report every syntax error (one per broken item) and parse the rest.

    After an error the item it lies in (or, when the error is the first token of an item, the
    unfinished item before it) is blanked out, keeping every offset, and the file is parsed
    again, until it parses or only the model header is left broken.
    """
    if not src.text.strip() or all(l.strip().startswith("#") or not l.strip() for l in src.text.split("\n")):
        return ParseResult(None, [Diagnostic.make(
            "E005", "the file holds no model", span_at(src.path),
            hint="a model starts with: model NAME \"description\" host PROFILE")])
    deep = _nesting(src)
    if deep:
        return ParseResult(None, [deep])
    text = src.text
    starts = item_starts(text)
    diags: list[Diagnostic] = []
    res = ParseResult(None, diags)
    for attempt in range(MAX_SYNTAX_ERRORS):
        if attempt and attempt * len(text) > MAX_REPARSED_CHARS:
            return _stopped(res)    # a huge file with many errors: report those found so far
        try:
            res.tree = parser().parse(text)
            deep = _expression_depth(src, res.tree)
            if deep:
                return ParseResult(None, diags + [deep])
            return res
        except UnexpectedInput as e:
            diags.append(_syntax_diagnostic(src, e, text))
            at = _error_offset(text, e)
            k = max((i for i, s in enumerate(starts) if s <= at), default=0)
            if k > 0 and starts[k] == at and not isinstance(e, UnexpectedCharacters):
                k -= 1          # the item before this one is unfinished
                d = diags[-1]
                diags[-1] = replace(d, hint=f"{d.hint}; the definition before it is unfinished "
                                             "(is a '}' or ')' missing?)")
            if k == 0:
                return res      # the model header itself is broken: nothing to go on with
            lo, hi = starts[k], starts[k + 1] if k + 1 < len(starts) else len(text)
            if (lo, hi) in res.broken:
                return res
            res.broken.append((lo, hi))
            m = _DECL.match(text, lo)
            if m:
                res.broken_kinds.add(m.group(1))
                if m.group(1) == "states":
                    res.broken_names.update(re.findall(r"([A-Za-z_][A-Za-z0-9_]*)\s*:", text[lo:hi]))
                elif m.group(2) and m.group(1) not in ("initial", "import"):
                    res.broken_names.add(m.group(2))
            else:
                res.broken_kinds.add("transition" if "->" in text[lo:hi] else "entry")
            text = _blank(text, lo, hi)
    return _stopped(res)


def _expression_depth(src: Source, tree: Tree) -> Diagnostic | None:
    """E007 at the first expression level deeper than MAX_DEPTH (an iterative walk: the tree
    itself may be far deeper than Python's recursion limit)."""
    stack = [(tree, 0)]
    while stack:
        node, depth = stack.pop()
        if node.data in _EXPR_NODES:
            depth += 1
            if depth > MAX_DEPTH:
                meta = node.meta
                line = getattr(meta, "line", 1)
                col = getattr(meta, "column", 1)
                return Diagnostic.make("E007", f"expression nested more than {MAX_DEPTH} deep",
                                       span_at(src.path, line, col), hint=DEPTH_HINT)
        for ch in node.children:
            if isinstance(ch, Tree):
                stack.append((ch, depth))
    return None


def _stopped(res: ParseResult) -> ParseResult:
    d = res.diagnostics[-1]
    res.diagnostics[-1] = replace(d, notes=d.notes + (
        f"stopped after {len(res.diagnostics)} syntax errors; fix these and check again",))
    res.tree = None
    return res


def _end_lines(src: Source, text: str | None) -> list[str]:
    # the original text keeps its trailing spaces; a text with blanked items ends at its last token
    return (src.text.rstrip("\n") if text is None or text == src.text else text.rstrip()).split("\n")


def _syntax_diagnostic(src: Source, e: UnexpectedInput, text: str | None = None) -> Diagnostic:
    if isinstance(e, UnexpectedEOF):
        lines = _end_lines(src, text)
        line = len(lines)
        col = len(lines[-1]) + 1
        return Diagnostic.make("E003", "the file ends in the middle of a definition",
                               span_at(src.path, line, col),
                               hint=f"expected {_expected(e.expected)}; is a '}}' or ')' missing?")
    if isinstance(e, UnexpectedCharacters):
        ch = src.text[e.pos_in_stream] if 0 <= e.pos_in_stream < len(src.text) else "?"
        shown = ch if ch.isprintable() else f"U+{ord(ch):04X}"
        hint = None
        if ch == "'":
            hint = "strings use double quotes"
        elif ch == ".":
            hint = "write decimals with a leading digit, e.g. 0.5"
        elif ch == "=" :
            hint = "compare with '==', define with '='"
        return Diagnostic.make("E002", f"unexpected character '{shown}'",
                               span_at(src.path, e.line, e.column), hint=hint)
    assert isinstance(e, UnexpectedToken)
    tok: Token = e.token
    if tok.type == "$END":
        lines = _end_lines(src, text)
        return Diagnostic.make("E003", "the file ends in the middle of a definition",
                               span_at(src.path, len(lines), len(lines[-1]) + 1),
                               hint=f"expected {_expected(e.expected)}; is a '}}' or ')' missing?")
    text = str(tok)
    width = max(1, len(text))
    span = Span(file=src.path, line=tok.line, col=tok.column, end_line=tok.line, end_col=tok.column + width)
    what = f"'{text}'" if text else tok.type
    hint = f"expected {_expected(e.expected)}"
    if text == "=" and "COMP_OP" in e.expected:
        hint = "to compare, write '=='"
    return Diagnostic.make("E001", f"unexpected {what}", span, hint=hint)
