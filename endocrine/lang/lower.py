"""Stage 2: Lark parse tree -> typed AST (:mod:`endocrine.lang.syntax`).

This is the project's only Lark Transformer. Method names are the grammar's rule names and
aliases; ``tests/test_lower.py`` pins the shapes so that a grammar edit that changes a tree
cannot slip through.

The same methods also run *while* the LALR parser reduces (:func:`parse_and_lower`, what
``check`` uses): no parse tree is built at all, each rule's syntax object is made as soon as
its rule is recognised, with the positions Lark's ``propagate_positions`` would have given its
tree node (see :class:`_Node`). Whatever is unusual (a syntax error, a number that is too large,
an expression nested too deep) goes the tree's way instead, so every diagnostic is the one the
tree gives.
"""
from __future__ import annotations

import math

from lark import Token, Transformer, Tree, v_args
from lark.exceptions import UnexpectedInput, VisitError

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


# ---- lowering while parsing ----------------------------------------------------------------------
class _Node:
    """A rule's result on the LALR parser's value stack: the value (a syntax object, or what a
    method of :class:`Lower` returns: a tuple, a string, None) and the *container* positions
    Lark's ``propagate_positions`` gives a tree node: from the start of its first child's
    container to the end of its last one's (a parenthesised expression keeps its own span; its
    container includes the brackets). ``depth``: the expression levels below and at it, as
    :func:`endocrine.lang.parse._expression_depth` counts them."""

    __slots__ = ("value", "line", "column", "end_line", "end_column", "depth")

    def __init__(self, value, line, column, end_line, end_column, depth):
        self.value = value
        self.line = line
        self.column = column
        self.end_line = end_line
        self.end_column = end_column
        self.depth = depth


class _Syntax(Exception):
    """The fast parse met a token its state does not accept (the tree's parse reports it)."""


class _Position:
    """What Lark's contextual lexer asks of the parser: the state it is in."""

    __slots__ = ("stack",)

    def __init__(self, stack):
        self.stack = stack

    @property
    def position(self):
        return self.stack[-1]


class _Direct:
    """An LALR driver over Lark's own tables and lexer whose reductions build syntax objects.

    Built once per parser: each rule's child filter is Lark's (so placeholders and dropped
    tokens are exactly those of the tree), then the :class:`Lower` method of its name (or a
    plain Tree for Lark's helper rules, which the parent unpacks); a rule that only passes its
    one child on (``?sum: product``) just changes the state. The loop is Lark's
    ``ParserState.feed_token`` without what only the tree or an error needs."""

    def __init__(self, lark):
        from lark.lexer import Token as _Token, LexerThread
        from lark.parse_tree_builder import ExpandSingleChild, PropagatePositions
        from lark.parsers.lalr_analysis import Shift
        from endocrine.lang.parse import _EXPR_NODES
        self.lower: Lower | None = None
        self.meta = None
        self._token, self._thread = _Token, LexerThread
        frontend = lark.parser
        self.lexer = frontend.lexer
        table = frontend.parser.parser.parse_table
        self.start_state = table.start_states["start"]
        self.end_state = table.end_states["start"]
        reduce = {}
        for rule, chain in lark._parse_tree_builder.rule_builders:
            filters = [w for w in chain if w is not ExpandSingleChild and w is not PropagatePositions]
            name = rule.alias or rule.options.template_source or rule.origin.name
            expand1 = ExpandSingleChild in chain
            if expand1 and not filters and len(rule.expansion) == 1:
                cb = None                           # '?sum: product': the child itself, positions and all
            else:
                method = getattr(Lower, name, None)
                method = getattr(method, "base_func", method)
                cb = self._callback(name, method, filters, expand1, name in _EXPR_NODES)
            reduce[rule] = (len(rule.expansion), cb, rule.origin.name)
        self.states = {state: {term: (True, arg) if action is Shift else (False, reduce[arg])
                               for term, (action, arg) in acts.items()}
                       for state, acts in table.states.items()}
        self.lexers = self._lexers(frontend.lexer, table.states)

    @staticmethod
    def _lexers(contextual, states):
        """Lark's contextual lexer, one state's terminals at a time, as (its regular expressions,
        its callbacks (a keyword matched as a NAME gets its own type), the ignored types), by
        parser state; None (then Lark's lexer runs) where this Lark keeps them elsewhere."""
        try:
            out, seen = {}, {}
            for state in states:
                lexer = contextual.lexers[state]
                if id(lexer) not in seen:
                    mres = list(lexer.scanner._mres)
                    callback, ignore = dict(lexer.callback), frozenset(lexer.ignore_types)
                    if ignore & set(callback) or not all(hasattr(m, "match") for m in mres):
                        return None
                    seen[id(lexer)] = (mres, callback, ignore)
                out[state] = seen[id(lexer)]
            return out
        except (AttributeError, KeyError, TypeError):
            return None

    def _callback(self, name, method, filters, expand1, is_expr):
        state = self

        if method is not None:
            def build(children):
                return method(state.lower, state.meta, children)
        else:
            def build(children):
                return Tree(name, children)
        if expand1:
            inner = build

            def build(children):
                return children[0] if len(children) == 1 else inner(children)
        for w in filters:
            build = w(build)

        def callback(raw):
            first = last = None
            depth = 0
            values = []
            for c in raw:
                if type(c) is _Node:
                    if c.line is not None:
                        if first is None:
                            first = c
                        last = c
                    if c.depth > depth:
                        depth = c.depth
                    values.append(c.value)
                else:                       # a Token
                    if first is None:
                        first = c
                    last = c
                    values.append(c)
            if first is None:
                meta = _Node(None, None, None, None, None, 0)
            else:
                meta = _Node(None, first.line, first.column, last.end_line, last.end_column, 0)
            state.meta = meta
            value = build(values)
            if is_expr and not (expand1 and any(value is v for v in values)):    # (a new node)
                depth += 1
            meta.value, meta.depth = value, depth
            return meta
        return callback

    def parse(self, text: str, file: str) -> _Node:
        self.lower = Lower(file)
        states = self.states
        stack = [self.start_state]
        values = []
        token = None
        try:
            for token in (self._tokens(text, stack) if self.lexers is not None else
                          self._thread.from_text(self.lexer, text).lex(_Position(stack))):
                typ = token.type
                while True:
                    act = states[stack[-1]].get(typ)
                    if act is None:
                        raise _Syntax()
                    if act[0]:
                        stack.append(act[1])
                        values.append(token)
                        break
                    size, cb, origin = act[1]
                    if cb is None:
                        del stack[-1]
                    else:
                        s = values[-size:]
                        del stack[-size:]
                        del values[-size:]
                        values.append(cb(s))
                    stack.append(states[stack[-1]][origin][1])
            while True:                     # the end of the text: reduce to the start rule
                act = states[stack[-1]].get("$END")
                if act is None or act[0]:
                    raise _Syntax()
                size, cb, origin = act[1]
                if cb is None:
                    del stack[-1]
                else:
                    s = values[-size:]
                    del stack[-size:]
                    del values[-size:]
                    values.append(cb(s))
                stack.append(states[stack[-1]][origin][1])
                if stack[-1] == self.end_state:
                    return values[-1]
        finally:
            self.lower = self.meta = None

    def _tokens(self, text: str, stack: list):
        """The tokens of ``text`` as Lark's contextual lexer makes them (the terminals of the
        parser's state, the longest match first as Lark orders them, a keyword's own type for a
        NAME that is one; line and column as Lark's line counter counts them)."""
        lexers, make = self.lexers, self._token
        pos, end, line, line_start = 0, len(text), 1, 0
        while pos < end:
            mres, callback, ignore = lexers[stack[-1]]
            for mre in mres:
                m = mre.match(text, pos)
                if m is not None:
                    break
            else:
                raise _Syntax()
            value, typ = m.group(0), m.lastgroup
            nl = value.count("\n")
            if nl:
                new_line, new_start = line + nl, pos + value.rindex("\n") + 1
            else:
                new_line, new_start = line, line_start
            new_pos = pos + len(value)
            if typ not in ignore:
                tok = make(typ, value, pos, line, pos - line_start + 1, new_line, new_pos - new_start + 1, new_pos)
                if typ in callback:
                    tok = callback[typ](tok)
                yield tok
            pos, line, line_start = new_pos, new_line, new_start


_direct: "_Direct | None" = None


def parse_and_lower(src):
    """Parse and lower one source: ``(parse result, module or None, lowering diagnostics)``.

    The fast way first: the syntax objects are built while the parser reduces (no parse tree);
    anything unusual (a syntax error, a lowering error, an expression nested too deep) is
    parsed again the tree's way, :func:`endocrine.lang.parse.parse_recovering` and
    :func:`lower`, so that the diagnostics are theirs. ``ParseResult.tree`` is None when the
    fast way succeeded (the module is what there is)."""
    global _direct
    from endocrine.lang import parse as P
    early = P.refuse_early(src)
    if early is not None:
        return early, None, []
    if _direct is None:
        _direct = _Direct(P.parser())
    try:
        node = _direct.parse(src.text, src.path)
    except (UnexpectedInput, _Syntax):
        parsed = P.parse_items(src)         # (the whole text does not parse: item by item)
        return parsed, *_lower_parsed(parsed, src.path)
    except LowerError:
        node = None
    if node is None or node.depth > P.MAX_DEPTH:
        parsed = P.parse_recovering(src)
        return parsed, *_lower_parsed(parsed, src.path)
    return P.ParseResult(None, []), node.value, []


def _lower_parsed(parsed, file: str):
    if parsed.tree is None:
        return None, []
    try:
        return lower(parsed.tree, file)
    except RecursionError:
        from endocrine.lang.diagnostics import too_deep
        return None, [too_deep(Span(file=file, line=1, col=1, end_line=1, end_col=2))]
