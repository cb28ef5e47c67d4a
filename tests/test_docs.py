import re

import pytest
from pathlib import Path

from endocrine.lang.diagnostics import CATALOG, Diagnostic, Span, render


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


# ---- the Python snippets run as written ------------------------------------------------------
SKIP = "# not run"        # a block whose first line starts so is shown, not run (it says why)
PYTHON_DOCS = ["README.md", "docs/python-api.md", "docs/embedding.md"]


def python_blocks(doc: str) -> list[str]:
    return re.findall(r"```python\n(.*?)```", Path(doc).read_text(), re.S)


@pytest.mark.parametrize("doc", PYTHON_DOCS)
def test_python_snippets_run_as_written(doc, capsys):
    """Each document's python blocks run in order in one namespace, as a reader would paste them
    (from the top of the checkout)."""
    blocks = python_blocks(doc)
    assert blocks, f"{doc} has no python blocks"
    ran = 0
    ns: dict = {"__name__": "__snippet__"}
    for i, code in enumerate(blocks):
        if code.lstrip().startswith(SKIP):
            continue
        try:
            exec(compile(code, f"{doc} (python block {i + 1})", "exec"), ns)
        except Exception as e:      # name the block, not just the line
            pytest.fail(f"{doc}, python block {i + 1} fails: {type(e).__name__}: {e}")
        ran += 1
    assert ran >= 1
    capsys.readouterr()


def test_skipped_snippets_say_why():
    for doc in PYTHON_DOCS:
        for code in python_blocks(doc):
            first = code.lstrip().split("\n", 1)[0]
            if first.startswith(SKIP):
                assert len(first) > len(SKIP) + 5, f"{doc}: a skipped block must say why: {first!r}"


def test_fidelity_page_is_assembled_from_its_chapter_sections():
    """docs/fidelity.md is written by docs/fidelity/assemble.py from docs/fidelity/*.md; every
    image it shows exists."""
    import importlib.util
    from conftest import ROOT
    spec = importlib.util.spec_from_file_location("assemble", ROOT / "docs/fidelity/assemble.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    text = (ROOT / "docs/fidelity.md").read_text()
    assert text == mod.assembled(), "run python docs/fidelity/assemble.py"
    images = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text)
    assert images and all((ROOT / "docs" / im).is_file() for im in images)
