"""The recovering parser on damaged models: never a traceback, the syntax errors it reports
are in the damaged definitions, and the rest of the model is still checked."""
import random
from pathlib import Path

import pytest

from endocrine import check_text
from endocrine.lang.parse import parse_recovering
from endocrine.lang.source import Source

ROOT = Path(__file__).resolve().parents[1]
MODELS = sorted((ROOT / "models").rglob("*.endo"))
SYNTAX = {"E001", "E002", "E003"}


def damage(text: str, rng: random.Random, n: int) -> str:
    chars = list(text)
    for _ in range(n):
        i = rng.randrange(len(chars))
        op = rng.choice(["del", "ins", "dup"])
        if op == "del":
            del chars[i]
        elif op == "ins":
            chars.insert(i, rng.choice("(){}[]*+-=:,.$'\"<> \nabc1"))
        else:
            chars.insert(i, chars[i])
    return "".join(chars)


@pytest.mark.parametrize("path", MODELS, ids=lambda p: p.stem)
def test_damaged_models_never_crash(path):
    rng = random.Random(path.stem)
    text = path.read_text()
    for k in range(15):
        bad = damage(text, rng, rng.choice([1, 2, 5]))
        res = check_text(bad, str(path), path.parent)          # must not raise
        for d in res.diagnostics:
            assert d.code[0] in "EW" and (d.span is None or d.span.line >= 1)


def test_one_error_per_broken_definition():
    text = (ROOT / "models" / "ch4" / "sleep.endo").read_text()
    lines = text.split("\n")
    # break three separate definitions
    targets = [i for i, l in enumerate(lines) if l.startswith(("param gamma_A", "hormone sleep", "rest "))]
    for i in targets:
        for mark in ("=", "{", "when"):
            if mark in lines[i]:
                lines[i] = lines[i].replace(mark, mark + " *", 1)
                break
    res = parse_recovering(Source("s.endo", "\n".join(lines)))
    assert [d.span.line for d in res.diagnostics] == [i + 1 for i in targets]
    assert res.tree is not None
    assert {"gamma_A", "sleep"} <= res.broken_names


def test_rest_of_a_damaged_model_still_checked():
    text = (ROOT / "models" / "ch4" / "sleep.endo").read_text()
    bad = text.replace("param gamma_A  = 0.2", "param gamma_A  = 0.2 *", 1).replace(
        "stimulus gamma_h * delivered", "stimulus gamma_h * deliverd", 1)
    res = check_text(bad, "s.endo", ROOT / "models" / "ch4")
    got = [(d.code, d.message) for d in res.diagnostics]
    assert got[0][0] == "E001"
    assert ("E104", "undefined name 'deliverd'") in got
    # gamma_A's definition is broken: its reader is not told 'undefined name gamma_A'
    assert not any("gamma_A" in m for c, m in got if c == "E104")


def test_language_server_features_on_damaged_models(tmp_path):
    """Every feature answers (or declines) on damaged text at any position, without raising."""
    from endocrine.lang.lsp import Workspace
    rng = random.Random(7)
    ws = Workspace([str(tmp_path)])
    for path in MODELS[::3]:
        target = tmp_path / path.name
        text = damage(path.read_text(), rng, 3)
        target.write_text(text)
        ws.open(str(target), text)
        ws.diagnostics(str(target))
        ws.symbols(str(target))
        ws.format(str(target))
        lines = text.split("\n")
        for _ in range(20):
            ln = rng.randrange(len(lines)) + 1
            col = rng.randrange(len(lines[ln - 1]) + 1) + 1
            ws.hover(str(target), ln, col)
            ws.definition(str(target), ln, col)
            try:
                ws.references(str(target), ln, col)
            except ValueError as e:             # a syntax error hides some occurrences
                assert "syntax error hides" in str(e)
            ws.completions(str(target), ln, col)
            try:
                edits = ws.rename(str(target), ln, col, "renamed_x")
                assert edits is None or isinstance(edits, (list, dict))
            except ValueError as e:                 # refused, with one of the documented reasons
                assert any(w in str(e) for w in ("syntax error hides", "no defined name here", "host profile",
                                                 "already defined", "not a name", "cannot rename a name of kind")), str(e)


def test_recovery_stops_after_many_errors():
    text = "model m host foraging\n" + "".join(f"param p{i} = * {i}\n" for i in range(150))
    res = parse_recovering(Source("s.endo", text))
    assert len(res.diagnostics) == 100 and res.tree is None
    assert "stopped after 100 syntax errors" in res.diagnostics[-1].notes[-1]
