"""Stage 2: Lark parse tree -> typed AST (:mod:`endocrine.lang.syntax`).

This is the project's only Lark Transformer. Method names are the grammar's rule names and
aliases; ``tests/test_lower.py`` pins the shapes so that a grammar edit that changes a tree
cannot slip through.
"""
from __future__ import annotations

import math

from lark import Token, Transformer, Tree, v_args
from lark.exceptions import VisitError

from endocrine.lang import syntax as S
from endocrine.lang.diagnostics import Diagnostic, Span


class LowerError(Exception):
    def __init__(self, diag: Diagnostic):
        self.diag = diag


def _unquote(tok: Token) -> str:
    body = str(tok)[1:-1]
    out, i = [], 0
    while i < len(body):
        c = body[i]
        if c == "\\" and i + 1 < len(body):
            nxt = body[i + 1]
            out.append({"n": "\n", "t": "\t", '"': '"', "\\": "\\"}.get(nxt, nxt))
            i += 2
        else:
            out.append(c)
            i += 1
    return "".join(out)


@v_args(meta=True)
class Lower(Transformer):
    def __init__(self, file: str):
        super().__init__(visit_tokens=False)
        self.file = file

    # ---- spans ----
    def _span(self, meta) -> Span:
        return Span(file=self.file, line=meta.line, col=meta.column, end_line=meta.end_line,
                    end_col=meta.end_column)

    def _tok(self, tok: Token) -> Span:
        return Span(file=self.file, line=tok.line, col=tok.column, end_line=tok.end_line or tok.line,
                    end_col=tok.end_column or tok.column + len(str(tok)))

    # ---- module ----
    def start(self, meta, children):
        header, *items = children
        name, name_span, doc, host, host_span = header
        return S.Module(self.file, name, doc, host, host_span, tuple(items), self._span(meta), name_span)

    def model_header(self, meta, children):
        name, doc, host = children
        host_name, host_span = host if host else (None, None)
        return (str(name), self._tok(name), doc, host_name, host_span)

    def host_clause(self, meta, children):
        return (str(children[0]), self._tok(children[0]))

    def doc(self, meta, children):
        return _unquote(children[0])

    def override(self, meta, children):
        return True

    def import_decl(self, meta, children):
        return S.Import(_unquote(children[0]), self._span(meta))

    def tick_decl(self, meta, children):
        num, unit = children
        if str(unit) != "s":
            raise LowerError(Diagnostic.make("E008", f"a tick length is written in seconds ('tick {num} s'), "
                                             f"not in {unit}", self._tok(unit), hint=f"write: tick {num} s"))
        value = float(str(num))
        if not value > 0 or value != value or value == float("inf"):
            raise LowerError(Diagnostic.make("E008", f"a tick of {num} s: the tick length must be a positive "
                                             "number of seconds", self._tok(num), hint="e.g. tick 0.1 s"))
        return S.TickDecl(value, str(num), self._span(meta))

    def family_decl(self, meta, children):
        name, doc, members = children
        return S.FamilyDecl(str(name), doc, members, self._span(meta), self._tok(name))

    def family_from_host(self, meta, children):
        return None

    def family_members(self, meta, children):
        return tuple(str(c) for c in children)

    def param_decl(self, meta, children):
        ov, name, default, rng, doc = children
        return S.ParamDecl(str(name), default, rng, doc, bool(ov), self._span(meta), self._tok(name))

    def input_decl(self, meta, children):
        name, typ, rng, doc = children
        return S.InputDecl(str(name), str(typ), self._tok(typ), rng, doc, self._span(meta), self._tok(name))

    def range(self, meta, children):
        return S.Range(children[0], children[1], self._span(meta))

    def neg_number(self, meta, children):
        num = self.number(meta, children)
        return S.Num(-num.value, "-" + num.text, self._span(meta))

    def hormone_decl(self, meta, children):
        ov, name, index, rng, doc, *clauses = children
        return S.HormoneDecl(str(name), index, rng, doc, tuple(clauses), bool(ov), self._span(meta),
                             self._tok(name))

    def family_index(self, meta, children):
        var, fam = children
        return S.FamilyIndex(str(var), str(fam), self._span(meta), self._tok(fam))

    def _clause(kind):
        def method(self, meta, children):
            expr = children[0]
            cond = children[1] if len(children) > 1 else None
            return S.HormoneClause(kind, expr, cond, self._span(meta))
        return method

    def decay_over(self, meta, children):
        expr, unit = children
        if str(unit) not in ("s", "ticks"):
            raise LowerError(Diagnostic.make("E008", f"'{unit}' is not a unit of time here", self._tok(unit),
                                             hint="write the duration in seconds ('decay over 60 s') or in ticks "
                                                  "('decay over 600 ticks')"))
        return S.HormoneClause("decay", expr, None, self._span(meta), unit=str(unit), unit_span=self._tok(unit))

    base = _clause("base")
    decay = _clause("decay")
    init = _clause("init")
    stimulus = _clause("stimulus")
    inhibitor = _clause("inhibitor")
    del _clause

    def when(self, meta, children):
        return ("when", children[0])

    def unless(self, meta, children):
        return ("unless", children[0])

    def let_decl(self, meta, children):
        ov, name, index, expr, doc = children
        return S.LetDecl(str(name), index, expr, doc, bool(ov), self._span(meta), self._tok(name))

    def memory_decl(self, meta, children):
        ov, name, typ, init, doc, body = children
        return S.MemoryDecl(str(name), str(typ), self._tok(typ), init, doc, tuple(body or ()), bool(ov),
                            self._span(meta), self._tok(name))

    def memory_body(self, meta, children):
        return tuple(children)

    def every(self, meta, children):
        return S.MemoryClause("every", None, None, None, children[0], self._span(meta))

    def on_enter(self, meta, children):
        state, expr = children
        return S.MemoryClause("enter", str(state), self._tok(state), None, expr, self._span(meta))

    def on_when(self, meta, children):
        cond, expr = children
        return S.MemoryClause("when", None, None, cond, expr, self._span(meta))

    def emit_decl(self, meta, children):
        ov, name, index, expr = children
        return S.EmitDecl(str(name), index, expr, bool(ov), self._span(meta), self._tok(name))

    def output_decl(self, meta, children):
        ov, name, expr, doc = children
        return S.OutputDecl(str(name), expr, doc, bool(ov), self._span(meta), self._tok(name))

    def states_block(self, meta, children):
        return S.StatesBlock(tuple(children), self._span(meta))

    def state_def(self, meta, children):
        ov, name, beh, doc = children
        return S.StateDef(str(name), str(beh), self._tok(beh), doc, bool(ov), self._span(meta), self._tok(name))

    def initial_decl(self, meta, children):
        ov, name = children
        return S.InitialDecl(str(name), bool(ov), self._span(meta), self._tok(name))

    def transition(self, meta, children):
        ov, src, dst, guard = children
        return S.Transition(str(src), str(dst), guard, bool(ov), self._span(meta), self._tok(src), self._tok(dst))

    def entry_block(self, meta, children):
        state, *assigns = children
        return S.EntryBlock(str(state), self._tok(state), tuple(assigns), self._span(meta))

    def assignment(self, meta, children):
        name, expr = children
        return S.Assignment(str(name), expr, self._span(meta), self._tok(name))

    # ---- expressions ----
    def number(self, meta, children):
        tok = children[0]
        value = float(str(tok))
        if not math.isfinite(value):
            raise LowerError(Diagnostic.make("E008", f"number '{tok}' is too large", self._tok(tok),
                                             hint="numbers must be finite 64-bit floats"))
        return S.Num(value, str(tok), self._tok(tok))

    def true(self, meta, children):
        return S.BoolLit(True, self._span(meta))

    def false(self, meta, children):
        return S.BoolLit(False, self._span(meta))

    def name(self, meta, children):
        return S.Name(str(children[0]), self._tok(children[0]))

    def ifelse(self, meta, children):
        return S.IfElse(children[0], children[1], children[2], self._span(meta))

    def or_op(self, meta, children):
        return S.Binary("or", children[0], children[1], self._span(meta))

    def and_op(self, meta, children):
        return S.Binary("and", children[0], children[1], self._span(meta))

    def not_op(self, meta, children):
        return S.Unary("not", children[0], self._span(meta))

    def compare(self, meta, children):
        left, op, right = children
        return S.Binary(str(op), left, right, self._span(meta))

    def binary(self, meta, children):
        left, op, right = children
        return S.Binary(str(op), left, right, self._span(meta))

    def neg(self, meta, children):
        return S.Unary("-", children[0], self._span(meta))

    def pow(self, meta, children):
        return S.Binary("**", children[0], children[1], self._span(meta))

    def index(self, meta, children):
        return S.Index(children[0], children[1], self._span(meta))

    def attr(self, meta, children):
        base, name = children
        return S.Attr(base, str(name), self._tok(name), self._span(meta))

    def call(self, meta, children):
        func, *args = children
        args = tuple(a for a in args if a is not None)
        return S.Call(str(func), self._tok(func), args, self._span(meta))

    def kwarg(self, meta, children):
        name, value = children
        return S.Keyword(str(name), value, self._span(meta))

    def comprehension(self, meta, children):
        body, var, source, where = children
        return S.Comprehension(body, str(var), str(source), self._tok(source), where, self._span(meta))

    def selection(self, meta, children):
        var, source, where = children
        return S.Selection(str(var), str(source), self._tok(source), where, self._span(meta))

    def where(self, meta, children):
        return children[0]


def lower(tree: Tree, file: str) -> tuple[S.Module | None, list[Diagnostic]]:
    """Turn a parse tree into a :class:`syntax.Module`; numeric-literal errors become diagnostics."""
    try:
        return Lower(file).transform(tree), []
    except VisitError as e:
        if isinstance(e.orig_exc, LowerError):
            return None, [e.orig_exc.diag]
        if isinstance(e.orig_exc, RecursionError):
            from endocrine.lang.diagnostics import too_deep
            return None, [too_deep(Span(file=file, line=1, col=1, end_line=1, end_col=2))]
        raise
    except LowerError as e:
        return None, [e.diag]
