"""Stage 1: text -> Lark parse tree, or a syntax diagnostic with its position.

Lark stays inside this module and :mod:`endocrine.lang.lower`.
"""
from __future__ import annotations

import bisect
import re
from dataclasses import dataclass, field, replace
from functools import lru_cache

from lark import Lark, Token, Tree
from lark.tree import Meta
from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken

from endocrine._resources import grammar_path
from endocrine.lang.diagnostics import Diagnostic, Span
from endocrine.lang.source import Source, span_at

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
    a cache that cannot be written or read only costs that second. Besides the whole file
    (``start``) it parses one header (``model_header``) or one item (``item``) alone: the
    recovery after a syntax error parses the items one by one."""
    text = grammar_path().read_text(encoding="utf-8")
    kw = dict(parser="lalr", lexer="contextual", propagate_positions=True, maybe_placeholders=True,
              start=["start", "model_header", "item"])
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


_NEST = re.compile(r'[\n#"([{)\]}]')
_STRING_END = re.compile(r'["\n]')


def _nesting(src: Source) -> Diagnostic | None:
    """E007 at the first bracket nested more than MAX_DEPTH deep (outside comments and strings;
    a string ends at its closing quote or at the end of its line). The text is searched for the
    characters that matter only, so that a long doc string costs one search."""
    text = src.text
    depth, line, line_start, pos = 0, 1, 0, 0
    search, string_end = _NEST.search, _STRING_END.search
    while True:
        m = search(text, pos)
        if m is None:
            return None
        i = m.start()
        ch = text[i]
        pos = i + 1
        if ch == "\n":
            line, line_start = line + 1, i + 1
        elif ch == "#":
            j = text.find("\n", i)
            if j < 0:
                return None
            pos = j
        elif ch == '"':
            e = string_end(text, i + 1)
            if e is None:
                return None
            pos = e.start() + (text[e.start()] == '"')
        elif ch in "([{":
            depth += 1
            if depth > MAX_DEPTH:
                return Diagnostic.make("E007", f"brackets nested more than {MAX_DEPTH} deep",
                                       span_at(src.path, line, i - line_start + 1),
                                       hint=DEPTH_HINT)
        else:
            depth = max(0, depth - 1)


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

# An item starts (outside strings and comments) at one of these words, at 'on enter NAME {', or
# at 'NAME ->'. None of them can occur inside another item, so they are where a parse re-syncs.
_ITEM_WORDS = {"import", "family", "param", "input", "hormone", "let", "memory", "emit", "output",
               "states", "initial", "override"}
_LEX = re.compile(r'(?P<ws>\s+)|(?P<comment>#[^\n]*)|(?P<string>"([^"\\\n]|\\.)*"?)|'
                  r'(?P<name>[A-Za-z_][A-Za-z0-9_]*)|(?P<arrow>->)|(?P<other>.)')
_DECL = re.compile(r"(?:override\s+)?(param|input|hormone|let|memory|emit|output|family|initial|states|"
                   r"import)\b\s*([A-Za-z_][A-Za-z0-9_]*)?")


def tokens(text: str) -> list[tuple[str, int, str]]:
    """(kind, offset, text) of every token outside whitespace and comments, by :data:`_LEX`
    (kinds: string, name, arrow, other; an unterminated string runs to the end of its line)."""
    return [(m.lastgroup, m.start(), m.group()) for m in _LEX.finditer(text)
            if m.lastgroup not in ("ws", "comment")]


def item_starts(text: str, toks: list | None = None) -> list[int]:
    r"""Offsets where top-level items begin (the first is the model header, at its first token).

    >>> t = 'model m\nparam a = 1\nx -> y when a > 1 on enter x { m = 1 }'
    >>> [t[i:i + 5] for i in item_starts(t)]
    ['model', 'param', 'x -> ', 'on en']
    """
    toks = tokens(text) if toks is None else toks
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


class _Lines:
    """Offsets to 1-based (line, column), by a binary search over the line starts."""

    def __init__(self, text: str):
        self.starts = [0] + [m.end() for m in re.finditer("\n", text)]

    def at(self, offset: int) -> tuple[int, int]:
        i = bisect.bisect_right(self.starts, offset) - 1
        return i + 1, offset - self.starts[i] + 1


def _shift(tree: Tree, lo: int, line: int, col: int) -> None:
    """Move the positions of a tree parsed from text[lo:] (which starts at line, col) to those
    of the whole text: an iterative walk over every token and every node's meta."""
    dl, dc = line - 1, col - 1

    def move(x):
        if getattr(x, "line", None) is None:
            return
        if x.line == 1:
            x.column += dc
        if getattr(x, "end_line", None) == 1 and x.end_column is not None:
            x.end_column += dc
        x.line += dl
        if getattr(x, "end_line", None) is not None:
            x.end_line += dl
        if getattr(x, "start_pos", None) is not None:
            x.start_pos += lo
        if getattr(x, "end_pos", None) is not None:
            x.end_pos += lo

    stack = [tree]
    while stack:
        node = stack.pop()
        if not node.meta.empty:
            move(node.meta)
        for ch in node.children:
            if isinstance(ch, Tree):
                stack.append(ch)
            elif isinstance(ch, Token):
                move(ch)


def _states_names(toks: list) -> list[str]:
    """The state names a (broken) states block declares: every name followed by ':'."""
    return [w for (k, _, w), nxt in zip(toks, toks[1:]) if k == "name" and nxt[2] == ":"]


def parse_recovering(src: Source) -> ParseResult:
    """Parse one source; report every syntax error (one per broken item) and parse the rest.

    The whole file is parsed first; after a syntax error, each item (see :func:`item_starts`)
    is parsed on its own, so an unfinished item (a half-typed ``input`` line, a guard that ends
    in ``and``) is one diagnostic, the items after it parse as they are, and every character
    is parsed at most twice (the work stays linear in the size of the file).
    """
    early = refuse_early(src)
    if early is not None:
        return early
    text = src.text
    try:
        tree = parser().parse(text, start="start")
    except UnexpectedInput:
        return parse_items(src)
    deep = _expression_depth(src, tree)
    return ParseResult(None, [deep]) if deep else ParseResult(tree, [])


def refuse_early(src: Source) -> ParseResult | None:
    """The refusals made before parsing: an empty file (E005), brackets nested too deep (E007)."""
    if not src.text.strip() or all(l.strip().startswith("#") or not l.strip() for l in src.text.split("\n")):
        return ParseResult(None, [Diagnostic.make(
            "E005", "the file holds no model", span_at(src.path),
            hint="a model starts with: model NAME \"description\" host PROFILE")])
    deep = _nesting(src)
    if deep:
        return ParseResult(None, [deep])
    return None


def parse_items(src: Source) -> ParseResult:
    """The parse of a text that does not parse whole: item by item (see :func:`parse_recovering`)."""
    text = src.text
    toks = tokens(text)
    starts = item_starts(text, toks)
    bounds = list(zip(starts, starts[1:] + [len(text)]))
    bounds[0] = (0, bounds[0][1])
    lines = _Lines(text)
    res = ParseResult(None, [])
    trees: list[Tree] = []
    header_ok = False
    t = 0                                       # index into toks: the first token of the item
    for k, (lo, hi) in enumerate(bounds):
        first = t
        while t < len(toks) and toks[t][1] < hi:
            t += 1
        item_toks = toks[first:t]
        chunk = text[lo:hi]
        line, col = lines.at(lo)
        try:
            tree = parser().parse(chunk, start="model_header" if k == 0 else "item")
        except UnexpectedInput as e:
            res.diagnostics.append(_item_diagnostic(src, e, lo, hi, item_toks, k + 1 == len(bounds), lines, k == 0))
            res.broken.append((lo, hi))
            m = _DECL.match(text, starts[k])
            if k == 0:
                pass
            elif m:
                res.broken_kinds.add(m.group(1))
                if m.group(1) == "states":
                    res.broken_names.update(_states_names(item_toks))
                elif m.group(2) and m.group(1) not in ("initial", "import"):
                    res.broken_names.add(m.group(2))
            else:
                res.broken_kinds.add("transition" if any(x[0] == "arrow" for x in item_toks) else "entry")
            if len(res.diagnostics) >= MAX_SYNTAX_ERRORS and k + 1 < len(bounds):
                return _stopped(res)    # a file with very many errors: report those found so far
            continue
        _shift(tree, lo, line, col)
        if k == 0:
            header_ok = True
        trees.append(tree)
    if not header_ok:
        return res                      # the model header itself is broken: nothing to go on with
    meta = Meta()
    first, last = trees[0].meta, trees[-1].meta
    meta.empty = False
    meta.line, meta.column, meta.start_pos = first.line, first.column, first.start_pos
    meta.end_line, meta.end_column, meta.end_pos = last.end_line, last.end_column, last.end_pos
    res.tree = Tree("start", trees, meta)
    deep = _expression_depth(src, res.tree)
    if deep:
        return ParseResult(None, res.diagnostics + [deep])
    return res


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


def _item_diagnostic(src: Source, e: UnexpectedInput, lo: int, hi: int, toks: list, at_end: bool,
                     lines: _Lines, header: bool) -> Diagnostic:
    """The diagnostic of one item (text[lo:hi], its tokens toks) that does not parse alone."""
    if isinstance(e, UnexpectedCharacters):
        off = lo + e.pos_in_stream
        ch = src.text[off] if 0 <= off < len(src.text) else "?"
        shown = ch if ch.isprintable() else f"U+{ord(ch):04X}"
        hint = None
        if ch == "'":
            hint = "strings use double quotes"
        elif ch == ".":
            hint = "write decimals with a leading digit, e.g. 0.5"
        elif ch == "=":
            hint = "compare with '==', define with '='"
        elif ch == '"':
            hint = "a string ends on its own line with '\"'"
        line, col = lines.at(off)
        return Diagnostic.make("E002", f"unexpected character '{shown}'", span_at(src.path, line, col), hint=hint)
    tok = getattr(e, "token", None)
    if isinstance(e, UnexpectedEOF) or tok is None or tok.type == "$END":
        expected = _expected(e.expected)
        missing = "; is a '}' or ')' missing?" if ("RBRACE" in e.expected or "RPAR" in e.expected
                                                  or "RSQB" in e.expected) else ""
        if not toks:
            return Diagnostic.make("E003", "the file ends in the middle of a definition", span_at(src.path, *lines.at(lo)),
                                   hint=f"expected {expected}")
        _, off, word = toks[-1]
        line, col = lines.at(off)
        if at_end:      # right after the last token of the file
            return Diagnostic.make("E003", "the file ends in the middle of a definition",
                                   span_at(src.path, line, col + len(word)), hint=f"expected {expected}{missing}")
        nxt_line, _ = lines.at(hi)
        shown = word if len(word) <= 20 else word[:17] + "..."
        return Diagnostic.make(
            "E001", f"the {'model header' if header else 'definition'} is unfinished: nothing follows '{shown}'",
            span_at(src.path, line, col, max(1, min(len(word), 200))),
            hint=f"expected {expected} before the next definition (line {nxt_line}){missing}")
    off = lo + (tok.start_pos or 0)
    line, col = lines.at(off)
    text = str(tok)
    width = max(1, len(text))
    span = Span(file=src.path, line=line, col=col, end_line=line, end_col=col + width)
    what = f"'{text}'" if text else tok.type
    hint = f"expected {_expected(e.expected)}"
    if text == "=" and "COMP_OP" in e.expected:
        hint = "to compare, write '=='"
    return Diagnostic.make("E001", f"unexpected {what}", span, hint=hint)
