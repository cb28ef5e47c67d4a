"""Issue 25's smaller items: the "compiling" status line only when compiling, `endocrine
profiles` with what each input means, the 'by hand' commands of docs/embedding.md on a fresh
checkout, examples/argos/run_replicates.sh from anywhere."""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys

import pytest

from conftest import ROOT, run_cli, stable_model

SLEEP = ROOT / "models" / "ch4" / "sleep.endo"


def _endocrine(*args, cwd=None, timeout=600):
    return subprocess.run([sys.executable, "-m", "endocrine", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, timeout=timeout)


@pytest.mark.slow          # five commands in subprocesses: about 3 minutes on 2 shared cores
def test_compiling_is_said_only_when_compiling(tmp_path):
    """Once a model has run, `run --trace`, `run --render` and `view` load its kernel from the
    cache: none of them says "compiling ... (first run of this model)"."""
    text = SLEEP.read_text().replace("model sleep_arbitration", "model sleep_status_probe", 1)
    model = stable_model(text, "sleep_status_probe.endo")
    first = _endocrine("run", model, "--scenario", "ch4/octagon", "--ticks", "20")
    assert first.returncode == 0, first.stderr
    for args in (["--trace", tmp_path / "t.csv"], ["--render", tmp_path / "r.png"], ["--render", tmp_path / "r.gif"]):
        out = _endocrine("run", model, "--scenario", "ch4/octagon", "--ticks", "20", *args)
        assert out.returncode == 0, out.stderr
        assert "compiling sleep_status_probe" not in out.stderr, (args, out.stderr)
    proc = subprocess.Popen([sys.executable, "-m", "endocrine", "view", str(model), "--scenario", "ch4/octagon",
                             "--port", "0", "--no-browser"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        url = proc.stdout.readline()
        assert url.startswith("http://127.0.0.1:")
    finally:
        proc.terminate()
        _, err = proc.communicate(timeout=30)
    assert "compiling sleep_status_probe" not in err, err


def test_profiles_say_what_each_input_means():
    code, out, _ = run_cli("profiles")
    assert code == 0
    from endocrine.lang.profiles import available_profiles, load_profile
    for name in available_profiles():
        for k, v in {**load_profile(name).inputs, **load_profile(name).outputs}.items():
            assert v.doc, (name, k)                       # every one has a meaning to show
            assert re.search(rf"^    {re.escape(k)}\s+\S.*  {re.escape(v.doc)}$", out, re.M), (name, k)
    assert "item_visible  bool" in out and "a free item is seen within 2 m with line of sight" in out


def test_embedding_by_hand_commands_work_on_a_fresh_checkout(tmp_path):
    """The two `endocrine compile` lines of docs/embedding.md's 'By hand' block, with what comes
    before them, in a folder holding only the models (no build/ folder yet)."""
    text = (ROOT / "docs" / "embedding.md").read_text()
    block = text[text.index("By hand, the same is:"):]
    block = block[block.index("```sh") + 5:block.index("```", block.index("```sh") + 5)]
    lines = [ln for ln in block.splitlines() if ln.strip() and not ln.startswith("#")]
    upto = [ln for ln in lines[:lines.index(next(ln for ln in lines if ln.startswith("export")))]]
    assert any(ln.startswith("mkdir -p examples/argos/build/generated") for ln in upto)
    (tmp_path / "models").symlink_to(ROOT / "models")
    for ln in upto:
        words = ln.split()
        if words[0] == "mkdir":
            subprocess.run(words, cwd=tmp_path, check=True)
        else:
            assert words[0] == "endocrine"
            out = _endocrine(*words[1:], cwd=tmp_path)
            assert out.returncode == 0, (ln, out.stderr)
    assert (tmp_path / "examples/argos/build/generated/sleep_arbitration.h").is_file()
    assert (tmp_path / "examples/argos/build/generated/hibas.h").is_file()


def test_run_replicates_runs_from_anywhere(tmp_path):
    """From another directory, and as a copy outside the repository: the script finds its
    files and the models (it stops, here, only for want of ARGoS, saying so)."""
    if shutil.which("bash") is None:
        pytest.skip("no bash")
    script = ROOT / "examples" / "argos" / "run_replicates.sh"
    env = {**os.environ, "PATH": f"{os.path.dirname(sys.executable)}:/usr/bin:/bin"}
    env.pop("ARGOS_PREFIX", None)
    if shutil.which("argos3", path=env["PATH"]):
        pytest.skip("ARGoS is installed: this test checks the way to its check")
    h = subprocess.run(["bash", str(script), "-h"], cwd="/", capture_output=True, text=True, env=env)
    assert h.returncode == 0 and "runs from any directory" in h.stdout
    copy = tmp_path / "argos"
    copy.mkdir()
    for f in ("run_replicates.sh", "sleep_octagon.argos"):
        shutil.copy(ROOT / "examples" / "argos" / f, copy / f)
    for where in (script, copy / "run_replicates.sh"):
        out = subprocess.run(["bash", str(where), "-n", "1"], cwd="/", capture_output=True, text=True, env=env)
        assert out.returncode == 2, out.stderr
        assert "argos3 not found" in out.stderr and "cannot find the models" not in out.stderr, out.stderr
