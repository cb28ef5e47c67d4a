"""Tree-shape tests for the lowering stage: a grammar edit that changes what the
Transformer receives must fail here, not silently downstream."""
from endocrine.lang import syntax as S
from endocrine.lang.lower import lower
from endocrine.lang.parse import parse
from endocrine.lang.source import Source


def module(text: str) -> S.Module:
    tree, d = parse(Source("t.endo", text))
    assert not d, d
    m, d = lower(tree, "t.endo")
    assert not d, d
    return m


def expr(text: str):
    (item,) = module(f"model t host foraging\nlet x = {text}\n").items
    return item.expr


def shape(e):
    """A compact s-expression of an expression tree."""
    if isinstance(e, S.Num):
        return e.value
    if isinstance(e, S.BoolLit):
        return e.value
    if isinstance(e, S.Name):
        return e.id
    if isinstance(e, S.Unary):
        return (e.op, shape(e.operand))
    if isinstance(e, S.Binary):
        return (e.op, shape(e.left), shape(e.right))
    if isinstance(e, S.IfElse):
        return ("if", shape(e.cond), shape(e.then), shape(e.other))
    if isinstance(e, S.Index):
        return ("[]", shape(e.base), shape(e.index))
    if isinstance(e, S.Attr):
        return (".", shape(e.base), e.name)
    if isinstance(e, S.Call):
        return ("call", e.func) + tuple(shape(a) for a in e.args)
    if isinstance(e, S.Keyword):
        return ("kw", e.name, shape(e.value))
    if isinstance(e, S.Comprehension):
        return ("for", shape(e.body), e.var, e.source, shape(e.where) if e.where else None)
    if isinstance(e, S.Selection):
        return ("in", e.var, e.source, shape(e.where) if e.where else None)
    raise TypeError(e)


def test_precedence():
    assert shape(expr("1 + 2 * 3")) == ("+", 1.0, ("*", 2.0, 3.0))
    assert shape(expr("-2 ** 2")) == ("-", ("**", 2.0, 2.0))
    assert shape(expr("a - b - c")) == ("-", ("-", "a", "b"), "c")
    assert shape(expr("not a and b or c")) == ("or", ("and", ("not", "a"), "b"), "c")


def test_comparisons_do_not_chain():
    tree, d = parse(Source("t.endo", "model t host foraging\nlet x = a < b < c\n"))
    assert tree is None and d[0].code == "E001" and d[0].span.col == 15


def test_comparison_binds_looser_than_arithmetic():
    assert shape(expr("a + 1 > b * 2")) == (">", ("+", "a", 1.0), ("*", "b", 2.0))


def test_if_else_and_postfix():
    assert shape(expr("if a > 1 then p[k] else m.x")) == ("if", (">", "a", 1.0), ("[]", "p", "k"), (".", "m", "x"))
    assert shape(expr("m.pref[c]")) == ("[]", (".", "m", "pref"), "c")


def test_calls_and_reductions():
    assert shape(expr("clamp(x, 0, 1)")) == ("call", "clamp", "x", 0.0, 1.0)
    assert shape(expr("relevance(100, sat=250)")) == ("call", "relevance", 100.0, ("kw", "sat", 250.0))
    assert shape(expr("count(m in received where m.d > 1)")) == \
        ("call", "count", ("in", "m", "received", (">", (".", "m", "d"), 1.0)))
    assert shape(expr("max(m.d for m in received, default=5)")) == \
        ("call", "max", ("for", (".", "m", "d"), "m", "received", None), ("kw", "default", 5.0))
    assert shape(expr("random()")) == ("call", "random")


def test_declarations():
    m = module('''model t "doc" host foraging
import "other.endo"
family area from host
family colour = { red, blue }
param g = 0.2 in 0..1 "weight"
input d: float in -1..1
override hormone h[a in area] in 0..g "h doc" { base 1 decay 0.9 init 0 stimulus 2 when x inhibitor 3 unless y }
let l = 1
memory mm: float = 0 { every: mm + 1 on enter s: 0 on x: 2 }
emit h
emit total = 1
output speed = 1
states { s: idle, t: random_walk }
initial s
s -> t when x
on enter t { mm = 1 }
''')
    assert (m.name, m.doc, m.host) == ("t", "doc", "foraging")
    kinds = [type(i).__name__ for i in m.items]
    assert kinds == ["Import", "FamilyDecl", "FamilyDecl", "ParamDecl", "InputDecl", "HormoneDecl", "LetDecl",
                     "MemoryDecl", "EmitDecl", "EmitDecl", "OutputDecl", "StatesBlock", "InitialDecl",
                     "Transition", "EntryBlock"]
    imp, fam_host, fam_list, param, inp, h, let, mem, emit1, emit2, out, states, init, tr, entry = m.items
    assert imp.path == "other.endo"
    assert fam_host.members is None and fam_list.members == ("red", "blue")
    assert param.range.lo.value == 0 and param.range.hi.value == 1 and param.doc == "weight"
    assert inp.range.lo.value == -1.0
    assert h.override and h.index.var == "a" and h.index.family == "area" and h.doc == "h doc"
    assert [c.kind for c in h.clauses] == ["base", "decay", "init", "stimulus", "inhibitor"]
    assert h.clauses[3].cond[0] == "when" and h.clauses[4].cond[0] == "unless"
    assert [c.kind for c in mem.clauses] == ["every", "enter", "when"]
    assert emit1.expr is None and emit2.expr is not None
    assert [s.name for s in states.states] == ["s", "t"]
    assert (tr.src, tr.dst) == ("s", "t")
    assert entry.state == "t" and entry.assignments[0].name == "mm"


def test_spans_point_at_tokens():
    m = module("model t host foraging\nlet x = 1 +   zz\n")
    e = m.items[0].expr.right
    assert (e.span.line, e.span.col, e.span.end_col) == (2, 15, 17)
    assert m.items[0].name_span.col == 5
