"""A small sample of the fuzz campaign (benchmarks/fuzz.py; the full campaign's figures are in
docs/fuzzing.md): generated and mutated models and hostile command lines, none may fail."""
import importlib.util

import pytest

from conftest import ROOT


def _fuzz():
    spec = importlib.util.spec_from_file_location("endocrine_fuzz", ROOT / "benchmarks" / "fuzz.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _front_end_sample(tmp_path, n):
    res = _fuzz().run(n, seed=2026, out=tmp_path / "fuzz.json", progress_every=10 ** 9,
                      share={"grammar": 0.45, "mutant": 0.45, "cli": 0.10}, light_cli=True)
    assert res["inputs"] >= n and min(res["by_kind"].values()) > 0
    assert res["failures"] == 0, res["examples"][:3]
    assert res["outcomes"].get("checked", 0) > 0 and res["outcomes"].get("refused with diagnostics", 0) > 0


def test_fuzz_sample(tmp_path):
    _front_end_sample(tmp_path, 80)


@pytest.mark.slow
def test_a_larger_fuzz_sample(tmp_path):
    _front_end_sample(tmp_path, 400)


def _past_the_front_end(tmp_path, sizes):
    fuzz = _fuzz()
    for fmt, n in sizes:
        res = fuzz.run_formats(fmt, n, seed=2026, out=tmp_path / f"{fmt}.json", cpu_limit=60, progress_every=10 ** 9)
        assert res["inputs"] == n and res["done"]
        assert res["hangs"] == 0 and res["tracebacks"] == 0 and res["unnamed"] == 0, res["examples"][:2]
        assert res["outcomes"].get("exit 1", 0) > 0          # refusals ...
        assert res["outcomes"].get("exit 0", 0) > 0          # ... and cases that ran


def test_fuzz_sample_of_scenario_and_experiment_files(tmp_path):
    """A sample of the campaign past the front end (docs/fuzzing.md): hostile scenario and
    experiment files, each case in a worker under RLIMIT_CPU: no traceback, no hang."""
    _past_the_front_end(tmp_path, (("scenario", 16), ("experiment", 8)))


@pytest.mark.slow
def test_a_larger_sample_of_scenario_and_experiment_files(tmp_path):
    _past_the_front_end(tmp_path, (("scenario", 120), ("experiment", 60)))


def test_the_fuzz_harness_catches_a_hang(tmp_path):
    """The CPU limit is the kernel's: a case that spins is stopped and counted as a hang."""
    w = _fuzz().Worker("selftest-spin", cpu_limit=1, wall_limit=120)
    try:
        res = w.run(tmp_path)
    finally:
        w.stop()
    assert "hang" in res and "SIGXCPU" in res["hang"], res


def test_the_fork_per_case_harness_catches_a_hang_and_a_crash(tmp_path):
    """The fork server's child sets its own RLIMIT_CPU: a case that spins dies of SIGXCPU and is
    a hang; a child that dies of another signal is a failure, not a hang."""
    fuzz = _fuzz()
    res = fuzz.ForkPerCase("selftest-spin", cpu_limit=1, wall_limit=120).run(tmp_path)
    assert "hang" in res and "SIGXCPU" in res["hang"], res
    f = fuzz.ForkPerCase("selftest-spin", cpu_limit=1, wall_limit=120)
    real = fuzz._case_in_child
    def crash(fmt, d):
        import faulthandler
        import os
        faulthandler.disable()         # pytest's handler, inherited by the child, would print a dump
        os.kill(os.getpid(), 11)
    fuzz._case_in_child = crash
    try:
        res = f.run(tmp_path)
    finally:
        fuzz._case_in_child = real
    assert res == {"traceback": "the process died of SIGSEGV"}, res


@pytest.mark.slow
def test_both_isolations_classify_a_sample_alike(tmp_path):
    fuzz = _fuzz()
    seen = {}
    for iso in ("fork-per-case", "worker"):
        seen[iso] = []
        res = fuzz.run_formats("scenario", 12, seed=7, out=tmp_path / f"{iso}.json", cpu_limit=60,
                               progress_every=10 ** 9, isolation=iso, record_outcomes=seen[iso])
        assert res["failures"] == 0
    assert seen["fork-per-case"] == seen["worker"] and len(seen["worker"]) == 12
