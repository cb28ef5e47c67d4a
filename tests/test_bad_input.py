"""Nothing a user writes ends in a traceback: every bad input gets a positioned diagnostic."""
import os


from endocrine import check_file, check_text
from endocrine.lang.source import MAX_BYTES
from conftest import run_cli


def codes(res):
    return [d.code for d in res.diagnostics]


def test_empty_file(tmp_path):
    p = tmp_path / "empty.endo"
    p.write_text("")
    assert codes(check_file(p)) == ["E005"]


def test_binary_data(tmp_path):
    p = tmp_path / "bin.endo"
    p.write_bytes(b"model m\n\x00\x01\x02\xff")
    res = check_file(p)
    assert codes(res) == ["E004"] and res.diagnostics[0].span.line == 2


def test_invalid_utf8(tmp_path):
    p = tmp_path / "latin.endo"
    p.write_bytes(b"model m host foraging\nparam caf\xe9 = 1\n")
    d = check_file(p).diagnostics
    assert [x.code for x in d] == ["E004"] and (d[0].span.line, d[0].span.col) == (2, 10)


def test_huge_file(tmp_path):
    p = tmp_path / "huge.endo"
    p.write_text("model m host foraging\n" + "# padding\n" * (MAX_BYTES // 10 + 1))
    assert codes(check_file(p)) == ["E006"]


def test_deep_nesting():
    res = check_text("model m host foraging\nlet x = " + "(" * 5000 + "1" + ")" * 5000)
    assert codes(res) == ["E007"]


def test_long_expression_chain():
    """A sum of 65 terms is 64 operations deep: the one nesting limit (E007) applies."""
    res = check_text("model m host foraging\noutput speed = " + " + ".join(["1"] * 65))
    assert res.ok
    res = check_text("model m host foraging\noutput speed = " + " + ".join(["1"] * 66))
    assert codes(res) == ["E007"]
    res = check_text("model m host foraging\noutput speed = " + " + ".join(["1"] * 5000))
    assert codes(res) == ["E007"] and "let" in res.diagnostics[0].hint


def test_unterminated_block():
    res = check_text("model m host foraging\nhormone h in 0..1 {\n decay 0.9\n")
    assert codes(res) == ["E003"]


def test_unknown_characters():
    for ch in ["@", "$", "\u00e9", "\u2603", "`", "'"]:
        res = check_text(f"model m host foraging\nlet x = 1 {ch} 2\n")
        assert codes(res) == ["E002"], ch
        assert res.diagnostics[0].span.line == 2


def test_self_import(tmp_path):
    p = tmp_path / "loop.endo"
    p.write_text('model m host foraging\nimport "loop.endo"\n')
    res = check_file(p)
    assert codes(res) == ["E302"] and res.diagnostics[0].span.line == 2


def test_import_cycle(tmp_path):
    (tmp_path / "a.endo").write_text('model a host foraging\nimport "b.endo"\n')
    (tmp_path / "b.endo").write_text('model b host foraging\nimport "a.endo"\n')
    res = check_file(tmp_path / "a.endo")
    assert "E302" in codes(res)
    assert "a.endo -> b.endo -> a.endo" in next(d.message for d in res.diagnostics if d.code == "E302")


def test_missing_import(tmp_path):
    p = tmp_path / "m.endo"
    p.write_text('model m host foraging\nimport "nope.endo"\nimport "."\n')
    res = check_file(p)
    assert codes(res) == ["E301", "E301"]


def test_directory_and_missing_file(tmp_path):
    assert codes(check_file(tmp_path)) == ["E004"]
    assert codes(check_file(tmp_path / "none.endo")) == ["E004"]


def test_python_looking_names_are_only_names():
    """Names and strings from a model never reach Python as code."""
    res = check_text('model m "__import__(\'os\').system(\'echo hi\')" host foraging\n'
                     'param lambda = 0.9\nparam class = 1\nparam __class__ = 2\n'
                     'input avoiding: bool\n'
                     'hormone def in 0..1 { decay lambda stimulus class * __class__ * avoiding }\n'
                     'output speed = def')
    assert res.ok, res.diagnostics


def test_big_numbers():
    res = check_text("model m host foraging\noutput speed = 1e999\n")
    assert codes(res) == ["E008"]


def test_cli_on_binary_file(tmp_path):
    p = tmp_path / "bin.endo"
    p.write_bytes(os.urandom(256) + b"\x00")
    code, _, err = run_cli("check", p)
    assert code == 1 and "error[E004]" in err and "Traceback" not in err
