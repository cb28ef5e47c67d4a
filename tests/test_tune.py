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


def test_tune_stops_early_when_the_best_stops_improving():
    """patience: the GA ends once its best has not improved for that many generations; without
    it every generation runs, and the history up to the stop is the same."""
    import endocrine
    from endocrine.sim.runner import Simulation
    from endocrine.sim.scenario import load
    from endocrine.lab.tune import tune
    sim = Simulation(endocrine.compile_model("models/ch6/static_speed.endo"), load("ch6/square"), robots=4, ticks=200)
    full = tune(sim, {"static": (5.0, 50.0)}, population=4, generations=8, trials=1, seed=1,
                objective="items_delivered")
    early = tune(sim, {"static": (5.0, 50.0)}, population=4, generations=8, trials=1, seed=1,
                 objective="items_delivered", patience=2)
    best = [h["best"] for h in full.history]
    assert full.generations == 8
    # the first generation g >= 2 whose best equals the best two generations before
    stop = next((g for g in range(2, 9) if best[g] == best[g - 2]), 8)
    assert early.generations == stop
    assert early.history == full.history[:stop + 1]


def test_finalists_are_chosen_on_fresh_seeds():
    """finalists: the best distinct individuals of the last population run again on fresh seeds;
    the result is the best mean there, and its fitness is that mean (checked against runs made
    here with the same parameters and seeds), not its score on the GA's own trials."""
    import numpy as np
    import endocrine
    from endocrine.sim.engine import METRICS
    from endocrine.sim.runner import Simulation
    from endocrine.sim.scenario import load
    from endocrine.lab.tune import tune
    sim = Simulation(endocrine.compile_model("models/ch6/static_speed.endo"), load("ch6/square"), robots=4, ticks=300)
    plain = tune(sim, {"static": (5.0, 50.0)}, population=5, generations=2, trials=1, seed=2,
                 objective="items_delivered")
    res = tune(sim, {"static": (5.0, 50.0)}, population=5, generations=2, trials=1, seed=2,
               objective="items_delivered", finalists=3, reevaluate=4)
    assert res.history == plain.history                          # the GA itself is unchanged
    assert 1 <= len(res.reevaluation) <= 3 and res.best == res.reevaluation[0]["params"]
    means = [row["mean"] for row in res.reevaluation]
    assert means == sorted(means, reverse=True) and res.fitness == means[0]
    assert res.ga_fitness == res.reevaluation[0]["ga_fitness"]
    col = METRICS.index("items_delivered")
    P = sim.ctl.param_vector_for(res.best)
    again = [sim.run_replicate(k, 2 + 1 + 1_000_003, P=P).samples[-1, col] for k in range(4)]
    assert res.fitness == pytest.approx(float(np.mean(again)))
    assert plain.reevaluation == [] and plain.ga_fitness == plain.fitness
    # every simulation is counted: runs of 300 ticks (no item target is met that soon), 4 robots
    assert res.robot_ticks == res.evaluations * 300 * 4 and plain.robot_ticks == plain.evaluations * 300 * 4
    two = tune(sim, {"static": (5.0, 50.0)}, population=5, generations=2, trials=1, seed=2,
               objective="items_delivered", finalists=3, reevaluate=4, workers=2)
    assert two.best == res.best and two.robot_ticks == res.robot_ticks       # threads: the same numbers
