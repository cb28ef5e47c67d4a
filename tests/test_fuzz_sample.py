"""A small sample of the fuzz campaign (benchmarks/fuzz.py; the full campaign's figures are in
docs/fuzzing.md): generated and mutated models and hostile command lines, none may fail."""
import importlib.util

from conftest import ROOT


def _fuzz():
    spec = importlib.util.spec_from_file_location("endocrine_fuzz", ROOT / "benchmarks" / "fuzz.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_fuzz_sample(tmp_path):
    res = _fuzz().run(200, seed=2026, out=tmp_path / "fuzz.json", progress_every=10 ** 9,
                      share={"grammar": 0.45, "mutant": 0.45, "cli": 0.10}, light_cli=True)
    assert res["inputs"] >= 200 and min(res["by_kind"].values()) > 0
    assert res["failures"] == 0, res["examples"][:3]
    assert res["outcomes"].get("checked", 0) > 0 and res["outcomes"].get("refused with diagnostics", 0) > 0
