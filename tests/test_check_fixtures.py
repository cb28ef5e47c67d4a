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
