"""Every fixture states its diagnostics (`# expect: CODE @LINE`); the checker must produce
exactly those, no more and no fewer."""
import re
from pathlib import Path

import pytest

from endocrine import check_file
from conftest import FIXTURES

INVALID = sorted((FIXTURES / "check" / "invalid").glob("*.endo"))
VALID = sorted((FIXTURES / "check" / "valid").glob("*.endo"))


def expected(path: Path) -> list[tuple[str, int]]:
    return sorted((m.group(1), int(m.group(2)))
                  for m in re.finditer(r"#\s*expect:\s*([EW]\d{3})\s*@(\d+)", path.read_text()))


def found(path: Path) -> list[tuple[str, int]]:
    res = check_file(path)
    return sorted((d.code, d.span.line if d.span else 0) for d in res.diagnostics)


@pytest.mark.parametrize("path", INVALID, ids=lambda p: p.stem)
def test_invalid_fixture(path):
    want = expected(path)
    assert want, f"{path.name} states no '# expect:' line"
    assert found(path) == want


@pytest.mark.parametrize("path", VALID, ids=lambda p: p.stem)
def test_valid_fixture(path):
    assert found(path) == expected(path)
    assert check_file(path).ok


def test_must_reject_list_is_covered():
    """Every rule of the spec's "Must reject" list has an invalid fixture."""
    codes = {c for p in INVALID for c, _ in expected(p)}
    must = {
        "E001": "syntax errors", "E104": "undefined names", "E101": "duplicate definitions",
        "E201": "bool vs number", "E203": "wrong family index", "E501": "same-tick cycles",
        "E402": "inputs the host does not provide", "E404": "outputs the host cannot take",
        "W601": "unreachable state", "W602": "state with no way out", "W603": "hormone nothing reads",
        "E502": "decay outside (0, 1]", "E503": "division by zero", "E302": "a file that imports itself",
    }
    missing = {c: what for c, what in must.items() if c not in codes}
    assert not missing


def test_every_error_of_a_file_in_one_run():
    res = check_file(FIXTURES / "check" / "invalid" / "several_errors.endo")
    assert [d.code for d in res.errors] == ["E502", "E104", "E104"]
    lines = [d.span.line for d in res.diagnostics]
    assert lines == sorted(lines)


def test_did_you_mean_hint():
    res = check_file(FIXTURES / "check" / "invalid" / "undefined_name.endo")
    (d,) = res.errors
    assert d.message == "undefined name 'hungr'"
    assert d.hint == "did you mean 'hunger'?"
    assert (d.span.col, d.span.end_col) == (21, 26)


def test_every_syntax_error_of_a_file_and_the_rest_checked():
    """Parsing goes on past a syntax error: one error per broken definition, and the
    definitions that parse still get their semantic checks."""
    res = check_file(FIXTURES / "check" / "invalid" / "several_syntax_errors.endo")
    assert [(d.code, d.span.line) for d in res.diagnostics] == [
        ("E001", 8), ("E002", 11), ("E001", 16), ("E104", 19), ("E003", 24)]
    assert res.diagnostics[3].message == "undefined name 'undefined_thing'"
    assert not res.ok


def test_unclosed_block_blames_the_definition_before():
    res = check_file(FIXTURES / "check" / "invalid" / "unclosed_block_then_more.endo")
    first = res.diagnostics[0]
    # reported where the unfinished hormone stops (line 7), not at the next one (line 8)
    assert first.code == "E001" and "unfinished" in first.message and first.span.line == 7
    assert "is a '}' or ')' missing?" in first.hint
    # 'a' is defined only by the broken hormone: no echo 'undefined name a' for its readers
    assert [d.message for d in res.diagnostics if d.code == "E104"] == [
        "undefined name 'avoidng'", "undefined name 'nothing_here'"]


def test_syntax_errors_in_an_imported_module(tmp_path):
    (tmp_path / "part.endo").write_text("model part host foraging\ninput avoiding: bool\n"
                                        "param p = (1\nparam q = 2\nlet z = q + undefined_one\n")
    (tmp_path / "main.endo").write_text('model main host foraging\nimport "part.endo"\n'
                                        "let y = q + p\nlet w = = 1\n")
    res = check_file(tmp_path / "main.endo")
    got = [(d.code, d.span.file.rsplit("/", 1)[-1], d.span.line) for d in res.diagnostics]
    assert ("E001", "main.endo", 4) in got
    assert ("E001", "part.endo", 3) in got            # the unclosed '(' of p, where p stops
    assert ("E104", "part.endo", 5) in got            # the rest of the module is still checked
    assert not any(c == "E104" and f == "main.endo" for c, f, _ in got)   # 'p' is broken, not undefined
