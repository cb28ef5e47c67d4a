"""The fast parse (issue 22 item 3: 3,000 hormones to C): `check` builds the syntax objects while
the LALR parser reduces (endocrine.lang.lower.parse_and_lower), with its own driver and lexer loop
over Lark's tables. It must give exactly what the parse tree and the Transformer give: the same
syntax objects with the same spans, the same diagnostics, the same recovery."""
from __future__ import annotations

import random
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from endocrine.lang import lower as L
from endocrine.lang.parse import MAX_DEPTH, _nesting, parse_recovering
from endocrine.lang.source import Source, span_at

ROOT = Path(__file__).resolve().parents[1]
FILES = sorted(ROOT.glob("models/**/*.endo")) + sorted(ROOT.glob("tests/fixtures/**/*.endo")) + \
    sorted(ROOT.glob("examples/**/*.endo"))


def by_tree(src: Source):
    parsed = parse_recovering(src)
    module, d = L.lower(parsed.tree, src.path) if parsed.tree is not None else (None, [])
    return parsed, module, d


def same(text: str, path: str = "t.endo"):
    src = Source(path, text)
    p1, m1, d1 = by_tree(src)
    p2, m2, d2 = L.parse_and_lower(src)
    assert m1 == m2
    assert d1 == d2
    assert (p1.diagnostics, p1.broken, p1.broken_names, p1.broken_kinds) == \
        (p2.diagnostics, p2.broken, p2.broken_names, p2.broken_kinds)
    return m2, p2.diagnostics + d2


def test_the_fast_lexer_is_in_use():
    L.parse_and_lower(Source("t.endo", "model m host foraging\n"))
    assert L._direct is not None and L._direct.lexers is not None


@pytest.mark.parametrize("path", FILES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_model_and_fixture_parses_to_the_same_syntax_tree(path):
    same(path.read_text(encoding="utf-8", errors="replace"), str(path))


@pytest.mark.parametrize("text, code", [
    ("model m host foraging\nparam p = 1e999\n", "E008"),                     # a lowering error: the tree's way
    ("model m host foraging\ntick 0.1 min\n", "E008"),
    ("model m host foraging\nlet x = " + " + ".join(["a"] * 70) + "\n", "E007"),   # deeper than 64 operations
    ("model m host foraging\nlet x = " + "-" * 70 + "1\n", "E007"),
    ("model m host foraging\nlet x = (1\nparam q = * 2\n", "E001"),            # syntax errors: item by item
    ("model m host foraging\nlet x = 1 @ 2\n", "E002"),
    ("model m host foraging\nparam p = 1e999\nparam q = * 2\n", "E001"),      # a lowering and a syntax error
])
def test_unusual_texts_give_the_trees_diagnostics(text, code):
    _, diags = same(text)
    assert diags and diags[0].code == code, diags


def test_spans_of_parenthesised_and_keyword_led_items_match():
    m, _ = same("model m host foraging\noverride param p = (1 + 2) * 3 \"doc\"\n"
                "hormone h in 0..(2 * 5) { decay (0.5) stimulus -(p) when not (p > 1) }\n")
    p, h = m.items
    assert (p.span.line, p.span.col) == (2, 1)            # from 'override'
    assert (p.default.span.col, p.default.left.span.col) == (20, 21)    # "(1 + 2) * 3" from its bracket


MUTANT_SEEDS = [p.read_text(encoding="utf-8") for p in sorted(ROOT.glob("models/**/*.endo"))]


@settings(max_examples=150, deadline=None, database=None, suppress_health_check=list(HealthCheck))
@given(st.sampled_from(range(len(MUTANT_SEEDS))), st.lists(st.tuples(
    st.sampled_from(["delete", "insert", "dup"]), st.integers(0, 10 ** 6), st.sampled_from(
        ["(", ")", "{", "}", "not ", "-", "**", " 1e999 ", "\"", "#", "->", " when ", " and ", "if ", "[a]", "\n"])),
    min_size=1, max_size=4))
def test_mutated_models_give_the_same_results_both_ways(k, ops):
    text = MUTANT_SEEDS[k]
    for op, at, piece in ops:
        i = at % (len(text) + 1)
        if op == "delete":
            text = text[:i] + text[i + 7:]
        elif op == "insert":
            text = text[:i] + piece + text[i:]
        else:
            text = text[:i] + text[max(0, i - 40):i] + text[i:]
    same(text)


def _nesting_by_character(text: str):
    """The bracket-depth scan as it was (one character at a time): the reference."""
    depth, line, col = 0, 1, 0
    in_comment = in_string = False
    for ch in text:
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
                return line, col
        elif ch in ")]}":
            depth = max(0, depth - 1)
    return None


def test_the_bracket_scan_agrees_with_the_character_by_character_one():
    rnd = random.Random(7)
    alphabet = '([{)]}"#\n ab\\'
    deep = 0
    for _ in range(4000):
        weights = [rnd.random() * (6 if c in "([{" else 1) for c in alphabet]
        text = "".join(rnd.choices(alphabet, weights=weights, k=rnd.choice([5, 60, 400])))
        want = _nesting_by_character(text)
        d = _nesting(Source("f", text))
        assert (None if d is None else (d.span.line, d.span.col)) == want, repr(text)
        assert d is None or d.span == span_at("f", *want)
        deep += want is not None
    assert deep > 100
