import json

import pytest

from endocrine import __version__
from conftest import run_cli

INVALID = "tests/fixtures/check/invalid"


def test_version():
    code, out, _ = run_cli("--version")
    assert code == 0 and __version__ in out


@pytest.mark.parametrize("cmd", ["check", "graph", "compile", "schema", "profiles"])
def test_help_on_every_command(cmd):
    code, out, _ = run_cli(cmd, "--help")
    assert code == 0 and "Usage:" in out


def test_check_exit_codes():
    assert run_cli("check", "models/ch4/sleep.endo")[0] == 0
    assert run_cli("check", f"{INVALID}/undefined_name.endo")[0] == 1
    assert run_cli("check", f"{INVALID}/unread_hormone.endo")[0] == 0   # warnings only
    assert run_cli("check")[0] == 2                                    # no file: usage
    assert run_cli("check", "no/such/file.endo")[0] == 2
    assert run_cli("check", "--format", "yaml", "models")[0] == 2


def test_check_renders_like_a_compiler():
    code, _, err = run_cli("check", "--no-color", f"{INVALID}/undefined_name.endo")
    assert code == 1
    assert f"{INVALID}/undefined_name.endo:7:21: error[E104]: undefined name 'hungr'" in err
    assert "    7 |     stimulus 0.05 * hungr" in err
    assert "      |                     ^^^^^ did you mean 'hunger'?" in err


def test_check_json():
    code, out, _ = run_cli("check", "--format", "json", f"{INVALID}/several_errors.endo", "models/ch4/sleep.endo")
    assert code == 1
    data = json.loads(out)
    assert [d["ok"] for d in data] == [False, True]
    codes = [(d["code"], d["severity"], d["span"]["line"]) for d in data[0]["diagnostics"]]
    assert codes == [("E502", "error", 7), ("E104", "error", 8), ("E104", "error", 10)]
    assert data[0]["diagnostics"][1]["hint"] == "did you mean 'avoiding'?"


def test_check_explain_table():
    code, out, _ = run_cli("check", "--explain", "models/ch4/sleep.endo")
    assert code == 0
    assert "settles at" in out and "window (ticks)" in out
    row = next(l for l in out.splitlines() if l.startswith("hunger"))
    # settling point alpha/(1-lambda) = 0.005/0.001 = 5; window ln(1/250)/ln(0.999) = 5518.7
    assert " 5 " in row and "5518.7" in row and "yes" in row
    code, out, _ = run_cli("check", "--explain", "--format", "json", "models/ch5/hibas.endo")
    a = json.loads(out)[0]["analysis"]
    assert {r["hormone"] for r in a["hormones"]} == {"food", "preference", "collision_h"}
    assert any(l["via_messages"] for l in a["feedback_loops"])


def test_compile_ir(tmp_path):
    out = tmp_path / "sleep.json"
    code, _, _ = run_cli("compile", "models/ch4/sleep.endo", "--target", "ir", "-o", out)
    assert code == 0
    data = json.loads(out.read_text())
    assert data["name"] == "sleep_arbitration" and len(data["hormones"]) == 3
    code, _, err = run_cli("compile", f"{INVALID}/undefined_name.endo", "-o", tmp_path / "x.json")
    assert code == 1 and "nothing written" in err and not (tmp_path / "x.json").exists()


def test_graph_usage_errors(tmp_path):
    assert run_cli("graph", "models/ch4/sleep.endo", "--format", "png")[0] == 2   # needs -o
    assert run_cli("graph", "models/ch4/sleep.endo", "-o", tmp_path / "x.bmp")[0] == 2
    code, out, _ = run_cli("graph", "models/ch4/sleep.endo", "--format", "json")
    assert code == 0 and json.loads(out)["directed"] is True


def test_schema_and_profiles():
    code, out, _ = run_cli("schema")
    assert code == 0 and json.loads(out)["title"] == "endocrine IR"
    code, out, _ = run_cli("profiles")
    assert code == 0 and "foraging_areas" in out and "messages:   yes" in out
