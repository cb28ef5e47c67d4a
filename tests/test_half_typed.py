"""Half-typed models, as an editor sends them while the user types: one diagnostic for the
unfinished line, in the right place, and the semantic checks of everything else kept; the
recovery's work stays linear in the size of the file."""
from pathlib import Path

import pytest

import endocrine
from endocrine import check_text
from endocrine.lang import parse as P
from endocrine.lang.source import Source

ROOT = Path(__file__).resolve().parents[1]
SLEEP = ROOT / "models" / "ch4" / "sleep.endo"
SYNTAX = {"E001", "E002", "E003"}


def check(text: str):
    return check_text(text, "half.endo", SLEEP.parent)


def line_of(text: str, needle: str) -> int:
    return text[:text.index(needle)].count("\n") + 1


def test_a_lone_input_line_is_one_diagnostic():
    text = SLEEP.read_text().replace("input at_nest: bool\n", "input at_nest: bool\ninput \n", 1)
    res = check(text)
    (d,) = res.diagnostics                         # was 13, one on every later definition
    assert d.code == "E001" and (d.span.line, d.span.col, d.span.end_col) == (line_of(text, "input \n"), 1, 6)
    assert "nothing follows 'input'" in d.message and "expected a name" in d.hint
    # every other definition parsed and was resolved
    assert res.model is not None and {"avoidance", "hunger", "sleep"} <= set(res.hormone_names)
    assert len(res.model.transitions) == len(check(SLEEP.read_text()).model.transitions)


def test_a_lone_input_line_keeps_the_semantic_diagnostics_of_the_rest():
    text = SLEEP.read_text().replace("input at_nest: bool\n", "input at_nest: bool\ninput \n", 1)
    text = text.replace("stimulus gamma_h * delivered", "stimulus gamma_h * deliverd", 1)
    text = text.replace("rest     -> search   when sleep < hunger", "rest     -> search   when sleep < hungr", 1)
    got = [(d.code, d.message) for d in check(text).diagnostics]
    assert [c for c, _ in got if c in SYNTAX] == ["E001"]
    assert ("E104", "undefined name 'deliverd'") in got and ("E104", "undefined name 'hungr'") in got


GUARD = "search   -> retreat  when avoidance > hunger"


def _typos(text: str) -> str:
    return text.replace("stimulus gamma_h * delivered", "stimulus gamma_h * deliverd", 1).replace(
        "stimulus gamma_S * avoidance", "stimulus gamm_S * avoidance", 1)


def test_a_guard_ending_in_and_is_reported_at_the_and():
    text = _typos(SLEEP.read_text()).replace(GUARD, GUARD + " and", 1)
    res = check(text)
    syntax = [d for d in res.diagnostics if d.code in SYNTAX]
    (d,) = syntax                                  # not one per later transition
    line = line_of(text, GUARD)
    col = len(GUARD) + 2
    assert (d.code, d.span.line, d.span.col, d.span.end_col) == ("E001", line, col, col + 3)
    assert "nothing follows 'and'" in d.message and "a name" in d.hint and f"line {line + 1}" in d.hint
    assert "file ends" not in d.message
    # the two undefined names above it are still reported
    assert {m for c, m in ((x.code, x.message) for x in res.diagnostics) if c == "E104"} == {
        "undefined name 'deliverd'", "undefined name 'gamm_S'"}
    assert len(res.model.transitions) == len(check(SLEEP.read_text()).model.transitions) - 1  # all the others


def test_a_guard_ending_in_and_at_the_end_of_the_file():
    text = _typos(SLEEP.read_text()).rstrip("\n") + " and\n\n"
    res = check(text)
    (d,) = [d for d in res.diagnostics if d.code in SYNTAX]
    last = text.rstrip("\n").split("\n")
    assert (d.code, d.span.line, d.span.col) == ("E003", len(last), len(last[-1]) + 1)
    assert sum(d.code == "E104" for d in res.diagnostics) == 2


def test_an_unclosed_block_is_blamed_where_it_stops():
    text = ("model m host foraging\ninput avoiding: bool\nhormone a in 0..10 {\n    decay 0.9\n"
            "hormone b in 0..10 { decay 0.9 stimulus 0.1 * avoidng }\n")
    res = check(text)
    assert [(d.code, d.span.line) for d in res.diagnostics] == [("E001", 4), ("E104", 5)]
    assert "'}'" in res.diagnostics[0].hint


def test_e405_underlines_the_behaviour_not_the_state():
    text = ("model m host foraging\ninput at_nest: bool\nstates { search: wander, rest: idle }\n"
            "initial search\nsearch -> rest when at_nest\nrest -> search when not at_nest\n")
    (d,) = check(text).errors
    line = text.split("\n")[2]
    assert d.code == "E405" and d.span.line == 3
    assert line[d.span.col - 1:d.span.end_col - 1] == "wander"


def test_e405_in_an_imported_module_underlines_its_behaviour(tmp_path):
    (tmp_path / "part.endo").write_text("model part host foraging\nstates { search: random_walk,\n"
                                        "    rest: snooze }\ninitial search\n")
    (tmp_path / "main.endo").write_text('model main host foraging\nimport "part.endo"\ninput at_nest: bool\n'
                                        "search -> rest when at_nest\nrest -> search when not at_nest\n")
    res = endocrine.check_file(tmp_path / "main.endo")
    (d,) = [d for d in res.errors if d.code == "E405"]
    assert d.span.file.endswith("part.endo") and (d.span.line, d.span.col, d.span.end_col) == (3, 11, 17)


def test_str_of_endocrine_error_includes_the_diagnostics(tmp_path):
    p = tmp_path / "bad.endo"
    p.write_text("model m host foraging\ninput avoiding: bool\nhormone a in 0..250 { decay 0.999 stimulus avoidng }\n")
    with pytest.raises(endocrine.EndocrineError) as e:
        endocrine.run(p, "ch4/octagon", ticks=1)
    s = str(e.value)
    assert "has errors" in s and "E104" in s and "did you mean 'avoiding'?" in s and "bad.endo:3:" in s
    assert e.value.args[0].endswith("nothing run") and "E104" not in e.value.args[0]
    assert str(endocrine.EndocrineError("plain")) == "plain"


def _counting_parser(monkeypatch):
    """Count the characters the recovering parser hands to Lark."""
    real = P.parser()
    seen = []

    class Counting:
        def parse(self, text, start):
            seen.append(len(text))
            return real.parse(text, start=start)

    monkeypatch.setattr(P, "parser", lambda: Counting())
    return seen


@pytest.mark.parametrize("where", ["header", "param", "state", "hormone"])
@pytest.mark.parametrize("error", ['"', "param q = * 1", "input ", "s -> t when a and", "param q = 1 $"])
def test_a_long_doc_string_then_a_syntax_error_is_parsed_in_linear_work(monkeypatch, where, error):
    """Issue 22: a 100,000-character doc string followed by a syntax error took over 59 s
    (a regular expression over the broken states block was quadratic, and every error re-parsed
    the whole file). Now each character is parsed at most twice; the time is measured by
    benchmarks/check_scaling.py, not here."""
    doc = "x" * 100_000
    head = {"header": f'model m "{doc}" host foraging\n', "param": f'model m host foraging\nparam p = 1 "{doc}"\n',
            "state": "model m host foraging\n", "hormone": "model m host foraging\n"}[where]
    body = {"state": f'states {{ s: idle "{doc}", t: idle }}\n',
            "hormone": f'hormone h in 0..250 "{doc}" {{ decay 0.9 stimulus a }}\n'}.get(where, "states { s: idle, t: idle }\n")
    text = head + "input a: bool\n" + body + error + "\ninitial s\ns -> t when a\nt -> s when not a\n"
    seen = _counting_parser(monkeypatch)
    res = P.parse_recovering(Source("long.endo", text))
    assert sum(seen) <= 2 * len(text) + 100
    assert 1 <= len(res.diagnostics) <= 2 and res.diagnostics[0].code in SYNTAX


def test_many_broken_items_are_parsed_in_linear_work(monkeypatch):
    text = "model m host foraging\n" + "".join(f"param p{i} = * {i}\nparam q{i} = {i}\n" for i in range(60))
    seen = _counting_parser(monkeypatch)
    res = P.parse_recovering(Source("many.endo", text))
    assert len(res.diagnostics) == 60 and res.tree is not None
    assert sum(seen) <= 2 * len(text)
