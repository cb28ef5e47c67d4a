import re
from pathlib import Path

from endocrine.diagnostics import CATALOG, Diagnostic, Span, render


def test_every_code_documented():
    text = Path("docs/language.md").read_text()
    missing = [c for c in CATALOG if f"| {c} |" not in text]
    assert not missing


def test_codes_are_well_formed():
    for code in CATALOG:
        assert re.fullmatch(r"[EW]\d{3}", code)


def test_unknown_code_is_refused():
    import pytest
    with pytest.raises(KeyError):
        Diagnostic.make("E000", "x", None)


def test_render_matches_issue_example():
    d = Diagnostic.make("E104", "undefined name 'hungr'",
                        Span(file="models/bad.endo", line=12, col=21, end_line=12, end_col=26),
                        hint="did you mean 'hunger'?")
    src = "\n" * 11 + "    stimulus 0.05 * hungr\n"
    assert render(d, {"models/bad.endo": src}) == (
        "models/bad.endo:12:21: error[E104]: undefined name 'hungr'\n"
        "    12 |     stimulus 0.05 * hungr\n"
        "       |                     ^^^^^ did you mean 'hunger'?")


def test_lexer_registered_and_highlights():
    from pygments import highlight
    from pygments.formatters import NullFormatter
    from pygments.lexers import get_lexer_for_filename
    from pygments.token import Error
    lexer = get_lexer_for_filename("sleep.endo")
    text = Path("models/ch4/sleep.endo").read_text()
    tokens = list(lexer.get_tokens(text))
    assert not [t for t in tokens if t[0] is Error]
    assert highlight(text, lexer, NullFormatter()) == text


def endo_blocks():
    for doc in [Path("README.md")] + sorted(Path("docs").glob("*.md")):
        for i, m in enumerate(re.finditer(r"```endo\n(.*?)```", doc.read_text(), re.S)):
            yield doc, i, m.group(1)


def test_endo_examples_in_docs_check_cleanly():
    from endocrine import check_text
    blocks = list(endo_blocks())
    assert len(blocks) >= 2
    for doc, i, text in blocks:
        res = check_text(text, f"{doc}#{i}")
        assert res.ok, (doc, i, [(d.code, d.message) for d in res.errors])


def test_gallery_covers_every_model():
    text = Path("docs/models.md").read_text()
    for p in sorted(Path("models").glob("ch*/*.endo")):
        key = f"{p.parent.name}/{p.stem}"
        assert f"### `{key}.endo`" in text, f"{key} missing from docs/models.md (run python docs/make_gallery.py)"
        assert Path("docs/models", f"{p.parent.name}_{p.stem}.png").is_file()
