"""The tutorial notebook (docs/tutorial.ipynb) runs from top to bottom, and is kept without outputs."""
import json
import sys

import pytest

from conftest import ROOT

NOTEBOOK = ROOT / "docs" / "tutorial.ipynb"


def test_tutorial_is_stored_without_outputs():
    nb = json.loads(NOTEBOOK.read_text())
    code = [c for c in nb["cells"] if c["cell_type"] == "code"]
    assert len(code) >= 10
    assert all(c["outputs"] == [] and c["execution_count"] is None for c in code), \
        "strip the notebook's outputs before committing (e.g. jupyter nbconvert --clear-output --inplace)"


def test_tutorial_runs(tmp_path, monkeypatch):
    nbformat = pytest.importorskip("nbformat", reason="nbformat is not installed (pip install '.[test]')")
    nbclient = pytest.importorskip("nbclient", reason="nbclient is not installed (pip install '.[test]')")
    pytest.importorskip("ipykernel", reason="ipykernel is not installed (pip install '.[test]')")
    nb = nbformat.read(NOTEBOOK, as_version=4)
    # a kernel on this interpreter (the installed "python3" spec runs whatever `python` is on PATH)
    spec = tmp_path / "jupyter" / "kernels" / "endocrine-test"
    spec.mkdir(parents=True)
    (spec / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "endocrine tests", "language": "python"}))
    monkeypatch.setenv("JUPYTER_PATH", str(tmp_path / "jupyter"))
    work = tmp_path / "work"
    work.mkdir()
    # run where a reader would: outside the checkout, with the session's kernel cache
    client = nbclient.NotebookClient(nb, timeout=600, kernel_name="endocrine-test",
                                     resources={"metadata": {"path": str(work)}})
    client.execute()
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    kinds = [k for o in outputs for k in o.get("data", {})]
    assert kinds.count("image/png") >= 3, "the trace, reporter and grid figures"
    assert "image/svg+xml" in kinds, "the model graph, drawn inline"
    html = "".join(o["data"]["text/html"] for o in outputs if "text/html" in o.get("data", {}))
    assert "RunResult" in html and "energy_efficiency" in html and "tired_at_grid" in html
    assert "mean_fatigue" in html and "param:set.items.count" in html      # a reporter, a grid axis
    text = "".join(o.get("text", "") for o in outputs)
    assert "no diagnostics" in text and "fatigue  0..100" in text
    assert "wrote " in text and "grid_export.csv: 12 rows" in text         # 3 x 2 conditions x 2 replicates
    assert "sensors.contact_range = -1: Input should be greater than 0" in text    # the override refused
