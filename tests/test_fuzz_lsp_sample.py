"""A sample of the language server's fuzz campaign (benchmarks/fuzz_lsp.py; the campaign that
counts is in docs/fuzzing.md): a few dozen structured cases against a real server, each under
a kernel CPU limit set on the server's pid, with no failure."""
import resource
import sys
from pathlib import Path

import pytest

pytest.importorskip("pygls", reason="the language server needs the 'lsp' extra (pygls)")
pytest.importorskip("hypothesis")

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

import fuzz_lsp  # noqa: E402


def test_the_cpu_limit_is_set_on_the_server_process(tmp_path):
    srv = fuzz_lsp.Server(str(tmp_path))
    try:
        srv.limit_cpu(7)
        soft, hard = resource.prlimit(srv.proc.pid, resource.RLIMIT_CPU)
        assert srv.cpu() + 7 <= soft <= srv.cpu() + 9 and hard == resource.RLIM_INFINITY
    finally:
        srv.close()


@pytest.mark.slow
def test_a_sample_of_the_campaign_has_no_failures(tmp_path):
    res = fuzz_lsp.run(40, 5, 40, 20.0, tmp_path / "result.json")
    assert res["cases"] == 40 and res["requests"] > 0
    assert res["failures"] == 0, res["examples"][:3]
