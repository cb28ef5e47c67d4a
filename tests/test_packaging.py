"""What a user installs: the grammar and the models ship as package data; examples run."""
import runpy
import subprocess
import sys
from importlib import metadata

import pytest

from conftest import ROOT


def test_installed_distribution_ships_grammar_and_models():
    try:
        dist = metadata.distribution("endocrine")
    except metadata.PackageNotFoundError:
        pytest.skip("endocrine is not installed (running from a bare checkout)")
    files = {str(f) for f in (dist.files or [])}
    if not any(f.startswith("endocrine/") and f.endswith("cli.py") for f in files):
        pytest.skip("editable install: package data comes from the checkout")
    assert "endocrine/grammars/endo.lark" in files
    assert "endocrine/models/ch4/sleep.endo" in files
    assert "endocrine/models/ch5/hibas.endo" in files
    assert "endocrine/profiles/foraging.toml" in files
    assert "endocrine/argos/endocrine_footbot.cpp" in files   # for compile --target argos


def test_resources_found():
    from endocrine._resources import grammar_path, models_dir
    assert grammar_path().is_file()
    assert (models_dir() / "ch4" / "sleep.endo").is_file()


def test_python_host_example_runs(monkeypatch, capsys, tmp_path):
    monkeypatch.chdir(ROOT)
    monkeypatch.setenv("ENDOCRINE_CACHE_DIR", str(tmp_path))
    runpy.run_path(str(ROOT / "examples" / "python_host.py"), run_name="__main__")
    out = capsys.readouterr().out
    assert "after 500 ticks:" in out and "layout of sleep_arbitration" in out


def test_console_script_entry_point():
    res = subprocess.run([sys.executable, "-m", "endocrine.cli", "--version"], capture_output=True, text=True)
    assert res.returncode == 0 and "endocrine" in res.stdout
