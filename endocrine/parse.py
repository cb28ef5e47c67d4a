"""Stage 1: text -> Lark parse tree, or a syntax diagnostic with its position.

Lark stays inside this module and :mod:`endocrine.lower`.
"""
from __future__ import annotations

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
    return Lark(grammar_path().read_text(encoding="utf-8"), parser="lalr", lexer="contextual",
                propagate_positions=True, maybe_placeholders=True, start="start")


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
    """Parse one source; on failure return the first syntax error as a diagnostic."""
    if not src.text.strip() or all(l.strip().startswith("#") or not l.strip() for l in src.text.split("\n")):
        return None, [Diagnostic.make("E005", "the file holds no model", span_at(src.path),
                                      hint="a model starts with: model NAME \"description\" host PROFILE")]
    deep = _nesting(src)
    if deep:
        return None, [deep]
    try:
        tree = parser().parse(src.text)
    except UnexpectedInput as e:
        return None, [_syntax_diagnostic(src, e)]
    deep = _expression_depth(src, tree)
    if deep:
        return None, [deep]
    return tree, []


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


def _syntax_diagnostic(src: Source, e: UnexpectedInput) -> Diagnostic:
    if isinstance(e, UnexpectedEOF):
        lines = src.text.rstrip("\n").split("\n")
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
        lines = src.text.rstrip("\n").split("\n")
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
