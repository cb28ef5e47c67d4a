"""The GA tuner (DEAP): elitism, determinism, the params file round trip, bad input."""
import json

import pytest

from conftest import run_cli

ARGS = ["tune", "models/ch6/static_speed.endo", "--scenario", "ch6/square", "--param", "static=5..50",
        "--population", "6", "--generations", "3", "--trials", "1", "--ticks", "600", "--objective", "items_delivered"]



@pytest.mark.slow
def test_tune_is_elitist_deterministic_and_writes_params(tmp_path):
    out = tmp_path / "best.toml"
    code, text, err = run_cli(*ARGS, "--seed", "3", "--json", "-o", out)
    assert code == 0, err
    res = json.loads(text)
    best = [h["best"] for h in res["history"]]
    assert len(best) == 4 and best == sorted(best)                 # the elite never gets worse
    assert 5 <= res["best"]["static"] <= 50
    assert res["fitness"] == best[-1]
    again = json.loads(run_cli(*ARGS, "--seed", "3", "--json")[1])
    assert again["history"] == res["history"]                       # same seed, same run
    assert "[params]" in out.read_text()
    code, text, err = run_cli("run", "models/ch6/static_speed.endo", "--scenario", "ch6/square", "--ticks", "600",
                              "--params-file", out, "--json", "--seed", "4")
    assert code == 0, err
    assert json.loads(text)["config"]["params"]["static"] == pytest.approx(res["best"]["static"])
    # the tuned value reproduces its fitness (the tuner evaluates with seed + 1, replicate 0)
    assert json.loads(text)["replicates"][0]["final"]["items_delivered"] == res["fitness"]


def test_tune_bad_input():
    assert run_cli("tune", "models/ch6/static_speed.endo", "--scenario", "ch6/square", "--param", "static=50..5")[0] == 2
    assert run_cli("tune", "models/ch6/static_speed.endo", "--scenario", "ch6/square", "--param", "static")[0] == 2
    code, _, err = run_cli("tune", "models/ch6/static_speed.endo", "--scenario", "ch6/square", "--param", "statik=5..50",
                           "--population", "2", "--generations", "0")
    assert code == 1 and "did you mean 'static'" in err


def test_params_file_errors(tmp_path):
    p = tmp_path / "p.toml"
    p.write_text("[params]\nstatic = 'fast'\n")
    code, _, err = run_cli("run", "models/ch6/static_speed.endo", "--scenario", "ch6/square", "--params-file", p)
    assert code == 1 and "params.static must be a number" in err
