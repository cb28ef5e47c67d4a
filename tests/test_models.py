"""Every bundled model checks cleanly, round-trips through JSON, and can be drawn."""
import json

import pytest

from endocrine import check_file

from endocrine.lang import ir
from conftest import MODELS, run_cli


@pytest.mark.parametrize("path", MODELS, ids=lambda p: p.stem)
def test_model_checks_cleanly(path):
    res = check_file(path)
    assert res.ok, [str(d.span) + " " + d.message for d in res.diagnostics]
    assert res.diagnostics == []


@pytest.mark.parametrize("path", MODELS, ids=lambda p: p.stem)
def test_ir_round_trip(path):
    m = check_file(path).model
    text = m.model_dump_json()
    back = ir.Model.model_validate_json(text)
    assert back == m
    assert back.model_dump_json() == text


def test_ir_schema_validates_a_model():
    schema = ir.json_schema()
    assert schema["title"] == "endocrine IR"
    m = check_file(MODELS[0]).model
    data = json.loads(m.model_dump_json())
    assert set(data) <= set(schema["properties"])


def test_ir_is_frozen():
    m = check_file(MODELS[0]).model
    with pytest.raises(Exception):
        m.name = "changed"


@pytest.mark.parametrize("fmt", ["png", "svg"])
def test_graph_picture_of_ch4(tmp_path, fmt):
    out = tmp_path / f"sleep.{fmt}"
    code, _, err = run_cli("graph", "models/ch4/sleep.endo", "--format", fmt, "-o", out)
    assert code == 0, err
    data = out.read_bytes()
    if fmt == "png":
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000
    else:
        text = data.decode()
        assert "<svg" in text and "avoidance" in text and "hunger" in text


def test_graph_dot_styles_stimulus_and_inhibitor(tmp_path):
    code, out, _ = run_cli("graph", "tests/fixtures/check/valid/modules/speedy.endo", "--format", "dot")
    assert code == 0
    stim = [l for l in out.splitlines() if '"input:demand" -> "hormone:speed_h"' in l][0]
    inhib = [l for l in out.splitlines() if '"hormone:avoidance" -> "hormone:speed_h"' in l][0]
    assert "arrowhead=normal" in stim and "arrowhead=tee" in inhib and "dashed" in inhib


def test_ch4_graph_edges():
    g = check_file("models/ch4/sleep.endo").graph
    e = g.edges["hormone:avoidance", "hormone:sleep"]
    assert (e["timing"], e["role"], e["sign"]) == ("prev", "stimulus", 1)
    # the avoiding input reaches H_A the same tick, through A (which input is a reading) and the
    # state it counts in
    assert g.edges["input:avoiding", "let:A"]["timing"] == "same"
    assert g.edges["let:A", "let:counted"]["timing"] == "same"
    assert g.edges["let:counted", "hormone:avoidance"]["timing"] == "same"
    assert g.has_edge("hormone:sleep", "state:search")  # rest -> search when sleep < hunger
