"""`endocrine fmt`: one layout, idempotent, comments and alignment kept, syntax errors refused."""
import random
import re
import subprocess
import sys
from pathlib import Path

import pytest

from endocrine.lang.fmt import FormatError, _tokens, format_text
from conftest import FIXTURES, run_cli

ROOT = Path(__file__).resolve().parents[1]
MODELS = sorted((ROOT / "models").rglob("*.endo")) + sorted((FIXTURES / "check" / "valid").rglob("*.endo"))

MESSY = '''model m   "a model"
  host foraging
# a comment at the top
param a=1 in 0..2 "doc"#tight comment
input avoiding:bool
hormone h[x in area] in 0..( a*250 ) {decay relevance( 100,sat = 250 )
stimulus -a*avoiding when not( avoiding )   # trailing
        inhibitor 0.1 *
    h[x]
}
family area = {a1,b2}


states {search:random_walk,  # first
 rest : idle}
initial search
search->rest when h [ a1 ] >1 and in_state( search )
rest   ->   search when h[b2]<-1
'''

FORMATTED = '''model m   "a model"
host foraging
# a comment at the top
param a = 1 in 0..2 "doc"  #tight comment
input avoiding: bool
hormone h[x in area] in 0..(a * 250) { decay relevance(100, sat=250)
    stimulus -a * avoiding when not (avoiding)   # trailing
    inhibitor 0.1 *
        h[x]
}
family area = { a1, b2 }

states { search: random_walk,  # first
    rest: idle }
initial search
search -> rest when h[a1] > 1 and in_state(search)
rest   ->   search when h[b2] < -1
'''


def test_a_messy_file():
    assert format_text(MESSY) == FORMATTED


def test_idempotent_on_the_messy_file():
    assert format_text(FORMATTED) == FORMATTED


@pytest.mark.parametrize("path", MODELS, ids=lambda p: str(p.relative_to(ROOT)))
def test_bundled_models_are_formatted(path):
    text = path.read_text()
    assert format_text(text, str(path)) == text


def _comments(text):
    return [t.text for t in _tokens(text) if t.kind == "comment"]


@pytest.mark.parametrize("path", MODELS[:8], ids=lambda p: p.stem)
def test_idempotent_and_lossless_on_scrambled_layouts(path):
    """Scramble the spacing and indentation of a model (seeded); formatting gives the same
    tokens and comments, is idempotent, and the model checks exactly as before."""
    from endocrine import check_text
    text = path.read_text()
    rng = random.Random(hash(path.name) % 1000)
    scrambled = []
    for line in text.split("\n"):
        line = " " * rng.choice([0, 0, 2, 7]) + line.strip()
        if "#" not in line and '"' not in line:
            line = re.sub(r" +", lambda m: rng.choice([" ", "  ", " "]), line)
            line = re.sub(r"\s*([*+,])\s*", lambda m: rng.choice([m.group(1), f" {m.group(1)} ", f"{m.group(1)} "]), line)
        scrambled.append(line)
    scrambled = "\n".join(scrambled) + "\n\n\n"
    once = format_text(scrambled, str(path))
    assert format_text(once, str(path)) == once
    assert [(t.kind, t.text) for t in _tokens(once)] == [(t.kind, t.text) for t in _tokens(text)]
    assert _comments(once) == _comments(text)
    a = check_text(text, str(path), path.parent)
    b = check_text(once, str(path), path.parent)
    assert [(d.code, d.span.line) for d in a.diagnostics] == [(d.code, d.span.line) for d in b.diagnostics]
    assert a.model.model_dump(exclude={"span"}).keys() == b.model.model_dump(exclude={"span"}).keys()


def test_refuses_syntax_errors():
    with pytest.raises(FormatError) as e:
        format_text("model m host foraging\nparam a = * 2\nparam b = (\n")
    assert [d.code for d in e.value.diagnostics] == ["E001", "E003"]


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "endocrine", "fmt", *args], capture_output=True, text=True, cwd=cwd)


def test_cli(tmp_path):
    # the real entry point in a process of its own for the first call and the refused file;
    # the other calls in-process (each `python -m endocrine` costs an interpreter and the imports)
    f = tmp_path / "m.endo"
    f.write_text(MESSY)
    out = _cli(str(f))
    assert out.returncode == 0 and out.stdout == FORMATTED and f.read_text() == MESSY
    code, _, err = run_cli("fmt", "--check", f)
    assert code == 1 and "not formatted" in err and f.read_text() == MESSY
    code, _, _ = run_cli("fmt", "--write", f)
    assert code == 0 and f.read_text() == FORMATTED
    assert run_cli("fmt", "--check", f)[0] == 0
    assert run_cli("fmt", "--check", ROOT / "models")[0] == 0
    bad = tmp_path / "bad.endo"
    bad.write_text("model m host foraging\nparam a = * 2\n")
    out = _cli("--write", str(bad))
    assert out.returncode == 1 and "error[E001]" in out.stderr and "not formatted" in out.stderr
    assert "Traceback" not in out.stderr and bad.read_text() == "model m host foraging\nparam a = * 2\n"
    assert run_cli("fmt", tmp_path / "missing.endo")[0] == 2
