"""Reporters (swarm-level values a user declares), traces of any replicates, and the metrics that
apply to a model: recorded values checked against the trace and the engine's own counts."""
import json
import sqlite3

import numpy as np
import pandas as pd
import pytest

import endocrine
from conftest import ROOT, run_cli

SLEEP = str(ROOT / "models" / "ch4" / "sleep.endo")
SPEED = str(ROOT / "models" / "ch6" / "speed.endo")
HIBAS = str(ROOT / "models" / "ch5" / "hibas.endo")
SYSTEM1 = str(ROOT / "models" / "ch3" / "system1.endo")
REPORTERS = {"mean_sleep": "mean(sleep)", "resting": "count(state == rest)", "searching": "fraction(in_state(search))",
             "avoiding_share": "fraction(avoiding)", "hungry": "fraction(hunger > 50 and not at_nest)",
             "spread": "max(hunger) - min(hunger)", "speed": "mean(speed_now)", "half": "sum(sleep) / 2"}


@pytest.fixture(scope="module")
def traced():
    """Every robot traced in replicates 0 and 2 of a small run with reporters."""
    return endocrine.run(SLEEP, "ch4/octagon", robots=6, ticks=400, trials=3, seed=5, reporters=REPORTERS,
                         trace=True, trace_replicates=[0, 2])


def _at(series, rep, name):
    s = series[(series.replicate == rep) & (series.metric == name)].sort_values("tick")
    return s["tick"].to_numpy(), s["value"].to_numpy()


def test_a_reporter_equals_the_value_computed_by_hand_from_the_trace(traced):
    tf = traced.trace_frame
    for rep in (0, 2):
        ticks, means = _at(traced.series, rep, "mean_sleep")
        assert len(ticks) == 4                     # every 100 of 400 ticks
        for T, value in zip(ticks, means):
            rows = tf[(tf.replicate == rep) & (tf.tick == T - 1)]      # the sample at T holds tick T-1
            assert len(rows) == 6
            assert value == pytest.approx(rows["sleep"].mean(), rel=1e-12, abs=1e-12)
            at = dict(zip(*_at(traced.series, rep, "avoiding_share")))[T]
            assert at == pytest.approx(rows["input:avoiding"].mean())
            hungry = ((rows["hunger"] > 50) & (rows["input:at_nest"] == 0)).mean()
            assert dict(zip(*_at(traced.series, rep, "hungry")))[T] == pytest.approx(hungry)
            spread = rows["hunger"].max() - rows["hunger"].min()
            assert dict(zip(*_at(traced.series, rep, "spread")))[T] == pytest.approx(spread)
            assert dict(zip(*_at(traced.series, rep, "half")))[T] == pytest.approx(rows["sleep"].sum() / 2)
            resting = int((rows["state"] == "rest").sum())
            assert dict(zip(*_at(traced.series, rep, "resting")))[T] == resting
    # a host input the model does not declare is still the host's: a speed in cm/s
    speeds = traced.series[traced.series.metric == "speed"]["value"]
    assert (speeds >= 0).all() and (speeds <= 60).all() and speeds.max() > 0


def test_count_in_a_state_equals_the_engines_state_counts(traced):
    s = traced.series
    for rep in range(3):
        ticks, resting = _at(s, rep, "resting")
        _, occupancy = _at(s, rep, "occupancy:rest")      # the engine's share of active robots in rest
        assert np.allclose(resting, occupancy * 6)
        _, searching = _at(s, rep, "searching")
        _, occ = _at(s, rep, "occupancy:search")
        assert np.allclose(searching, occ)


def test_final_holds_the_last_sample_and_the_config_the_expressions(traced):
    f = traced.final
    for name in REPORTERS:
        assert name in f.columns
        for rep in range(3):
            _, v = _at(traced.series, rep, name)
            assert f.loc[rep, name] == pytest.approx(v[-1])
    assert traced.config["reporters"] == REPORTERS
    doc = traced.to_json()
    assert doc["replicates"][1]["series"]["mean_sleep"][-1] == pytest.approx(f.loc[1, "mean_sleep"])


def test_same_numbers_for_any_workers(traced):
    again = endocrine.run(SLEEP, "ch4/octagon", robots=6, ticks=400, trials=3, seed=5, reporters=REPORTERS, workers=2)
    pd.testing.assert_frame_equal(traced.final, again.final)
    pd.testing.assert_frame_equal(traced.series, again.series)


def test_nothing_is_recorded_without_reporters():
    r = endocrine.run(SLEEP, "ch4/octagon", robots=3, ticks=100)
    assert r.replicates[0].reporters is None and r.sim.reporters is None
    assert "reporters" not in r.config


# ---- bad reporters ---------------------------------------------------------------------------
@pytest.mark.parametrize("text, message", [
    ("mean(slep)", "model 'sleep_arbitration' has no 'slep'; did you mean 'sleep'?"),
    ("mean(nothing_like_it)", "hormones: avoidance, hunger, sleep; inputs: at_nest, avoiding"),
    ("count(hunger)", "count(...) counts robots for which a condition holds; 'hunger' is a number"),
    ("count(state == sleeping)", "'sleeping' is not a state of model 'sleep_arbitration'"),
    ("mean(hunger", "syntax error"),
    ("hunger", "'hunger' is a value per robot; a reporter is one value for the swarm"),
    ("mean(mean(hunger))", "aggregates do not nest"),
    ("mean(hunger + at_nest)", "'+' takes numbers; 'at_nest' is a condition"),
    ("mean(random())", "no function 'random'"),
    ("mean(obstacle)", "'obstacle' is an input of the host mapping, not of 'foraging'"),
    ("mean(left_wheel)", "'left_wheel' is an output of the host mapping, not of 'foraging'"),
    ("mean(speed)", "model 'sleep_arbitration' has no output 'speed'"),
])
def test_a_bad_reporter_is_refused_before_anything_runs(text, message):
    with pytest.raises(endocrine.EndocrineError) as e:
        endocrine.run(SLEEP, "ch4/octagon", robots=3, ticks=10, reporters={"r": text})
    assert message in str(e.value)
    assert str(e.value).startswith("run(reporters=...): reporter 'r'")


def test_bad_reporter_names_are_refused():
    for name, message in (("energy", "already a metric"), ("two words", "is not a name")):
        with pytest.raises(endocrine.EndocrineError, match=message):
            endocrine.run(SLEEP, "ch4/octagon", robots=3, ticks=10, reporters={name: "mean(sleep)"})


def test_the_cli_refuses_a_bad_reporter_naming_the_option():
    code, _, err = run_cli("run", SLEEP, "--scenario", "ch4/octagon", "--robots", 3, "--ticks", 10,
                           "--reporter", "x=mean(hungr)")
    assert code == 2 and "--reporter: reporter 'x'" in err and "did you mean 'hunger'?" in err
    assert "Traceback" not in err
    code, _, err = run_cli("run", SLEEP, "--scenario", "ch4/octagon", "--reporter", "mean(sleep)")
    assert code == 2 and "--reporter wants NAME=EXPRESSION" in err


def test_the_cli_prints_and_writes_reporters(tmp_path):
    csv = tmp_path / "final.csv"
    code, out, _ = run_cli("run", SLEEP, "--scenario", "ch4/octagon", "--robots", 4, "--ticks", 200, "--trials", 2,
                           "--reporter", "resting=count(state == rest)", "--reporter", "h=mean(hunger)",
                           "--csv", csv, "--json")
    assert code == 0
    doc = json.loads(out)
    api = endocrine.run(SLEEP, "ch4/octagon", robots=4, ticks=200, trials=2,
                        reporters={"resting": "count(state == rest)", "h": "mean(hunger)"})
    for rep in doc["replicates"]:
        assert rep["final"]["h"] == pytest.approx(api.final.loc[rep["replicate"], "h"])
        assert rep["series"]["resting"] == api.to_json()["replicates"][rep["replicate"]]["series"]["resting"]
    assert list(pd.read_csv(csv)["h"]) == pytest.approx(list(api.final["h"]))
    code, out, _ = run_cli("run", SLEEP, "--scenario", "ch4/octagon", "--robots", 4, "--ticks", 200,
                           "--reporter", "h=mean(hunger)")
    assert code == 0 and "reporters at the end:" in out


# ---- experiments ------------------------------------------------------------------------------
EXP = """
name = "rep"
replicates = 2
seed = 3

[reporters]
mean_sleep = "mean(sleep)"
resting = "count(state == rest)"

[[conditions]]
name = "hormone"
model = "{sleep}"
scenario = "ch4/octagon"
robots = [4]
ticks = 200
"""


def test_an_experiment_records_reporters_in_the_database_and_exports(tmp_path):
    p = tmp_path / "exp.toml"
    p.write_text(EXP.format(sleep=SLEEP))
    res = endocrine.experiment(p, tmp_path / "out")
    db = res.database
    con = sqlite3.connect(db)
    finals = [json.loads(f) for (f,) in con.execute("SELECT final FROM replicates ORDER BY replicate")]
    samples = [json.loads(m) for (m,) in con.execute("SELECT metrics FROM samples")]
    assert all("mean_sleep" in f and "resting" in f for f in finals) and all("resting" in s for s in samples)
    assert not any("mapped_points" in f or "correct_pct" in f for f in finals)        # they do not apply
    # the same numbers as a run of the same replicates
    run = endocrine.run(SLEEP, "ch4/octagon", robots=4, ticks=200, trials=2, seed=3,
                        reporters={"mean_sleep": "mean(sleep)", "resting": "count(state == rest)"})
    assert [f["mean_sleep"] for f in finals] == pytest.approx(list(run.final["mean_sleep"]))
    out = tmp_path / "final.csv"
    code, _, _ = run_cli("export", db, "-o", out)
    assert code == 0
    df = pd.read_csv(out)
    assert list(df["mean_sleep"]) == pytest.approx(list(run.final["mean_sleep"]))
    assert "mapped_points" not in df.columns and "correct_pct" not in df.columns
    code, _, _ = run_cli("export", db, "-o", tmp_path / "series.csv", "--table", "series")
    series = pd.read_csv(tmp_path / "series.csv")
    assert "resting" in series.columns and "mapped_points" not in series.columns
    code, out_text, _ = run_cli("stats", db, "--metric", "mean_sleep", "--consistency")
    assert code == 0
    code, _, _ = run_cli("export", db, "-o", tmp_path / "final.parquet")
    assert code == 0
    assert list(pd.read_parquet(tmp_path / "final.parquet")["resting"]) == list(df["resting"])
    code, _, err = run_cli("plot", db, "--metric", "resting", "--over-time", "-o", tmp_path / "resting.png")
    assert code == 0, err
    assert (tmp_path / "resting.png").read_bytes()[:4] == b"\x89PNG"


def test_an_experiment_refuses_a_bad_reporter_with_file_line_and_key(tmp_path):
    p = tmp_path / "exp.toml"
    p.write_text(EXP.format(sleep=SLEEP).replace('"count(state == rest)"', '"count(state == resting)"'))
    code, _, err = run_cli("experiment", p, "--out", tmp_path / "out")
    assert code == 1
    assert f"{p}:8: reporters.resting (condition hormone): reporter 'resting'" in err
    assert "'resting' is not a state of model 'sleep_arbitration'" in err and "states: search" in err
    assert not (tmp_path / "out" / "results.sqlite").exists()


def test_an_experiment_without_reporters_is_stored_as_before(tmp_path):
    from endocrine.lab.experiment import Experiment
    exp = Experiment.model_validate({"name": "x", "replicates": 1, "conditions": [
        {"name": "a", "model": SLEEP, "scenario": "ch4/octagon"}]})
    assert "reporters" not in exp.model_dump_json(by_alias=True, exclude={"reporters"})
    assert exp.reporters == {}


# ---- traces of any replicates -----------------------------------------------------------------
def test_traces_of_replicates_0_and_2_differ_and_each_is_its_replicate(traced):
    assert traced.traced_replicates == [0, 2]
    t0, t2 = traced.traces[0], traced.traces[2]
    assert t0.attrs["replicate"] == 0 and t2.attrs["replicate"] == 2
    assert not np.allclose(t0["hunger"].values, t2["hunger"].values)
    # replicate 2 of the run is the simulator's replicate 2, whatever was run before it
    sim = traced.sim
    alone = sim.run_replicate(2, 5, trace_ids=list(range(6)))
    assert np.array_equal(alone.trace, traced.replicates[2].trace)
    assert traced.replicates[1].trace is None
    with pytest.raises(endocrine.EndocrineError, match="replicate 1 kept no trace; traced: 0, 2"):
        traced.trace_of(1)


def test_bad_trace_replicates_are_refused():
    with pytest.raises(endocrine.EndocrineError, match="replicate 3 is not among the 2 replicates"):
        endocrine.run(SLEEP, "ch4/octagon", robots=3, ticks=10, trials=2, trace=True, trace_replicates=[3])
    code, _, err = run_cli("run", SLEEP, "--scenario", "ch4/octagon", "--ticks", 10, "--trace", "t.csv",
                           "--trace-replicates", "0,x")
    assert code == 2 and "--trace-replicates wants numbers" in err


def test_the_trace_csv_labels_replicates_and_plot_trace_draws_each(tmp_path):
    trace = tmp_path / "t.csv"
    code, _, _ = run_cli("run", SLEEP, "--scenario", "ch4/octagon", "--robots", 3, "--ticks", 60, "--trials", 3,
                         "--trace", trace, "--trace-robots", "1", "--trace-replicates", "0,2")
    assert code == 0
    df = pd.read_csv(trace)
    assert list(df.columns[:3]) == ["tick", "robot", "replicate"]
    assert sorted(df.replicate.unique()) == [0, 2] and len(df) == 2 * 60
    api = endocrine.run(SLEEP, "ch4/octagon", robots=3, ticks=60, trials=3, trace=[1], trace_replicates=[0, 2])
    two = api.trace_frame[api.trace_frame.replicate == 2]
    assert np.allclose(df[df.replicate == 2]["hunger"].to_numpy(), two["hunger"].to_numpy())
    svg = tmp_path / "t.svg"
    code, _, err = run_cli("plot-trace", trace, "-o", svg, "--model", SLEEP)
    assert code == 0, err
    text = svg.read_text()
    assert "replicate 0," in text and "replicate 2," in text
    assert "rep2robot1" in text


# ---- metrics that apply -----------------------------------------------------------------------
def test_a_foraging_models_tables_have_no_mapping_or_area_metrics():
    r = endocrine.run(SLEEP, "ch4/octagon", robots=3, ticks=200)
    for table in (r.final.columns, set(r.series.metric)):
        assert "mapped_points" not in table and "correct_pct" not in table
        assert "items_delivered" in table and "energy" in table
    assert "mapped_points" not in r.to_json()["replicates"][0]["series"]


def test_a_mapping_model_has_map_points_but_no_item_metrics():
    r = endocrine.run(SYSTEM1, "ch3/obstacles", robots=3, ticks=200)
    assert "mapped_points" in r.final.columns
    for m in ("items_delivered", "energy_efficiency", "food_per_energy", "target_pct", "correct_pct", "carrying_end"):
        assert m not in r.final.columns, m
    assert "energy" in r.final.columns
    code, out, err = run_cli("run", SYSTEM1, "--scenario", "ch3/obstacles", "--robots", 3, "--ticks", 100)
    assert code == 0, err
    head = out.splitlines()[1].split()
    assert head == ["replicate", "energy", "mapped_points", "stop_tick"]
    assert "carrying at end" not in out and "blocked %" in out


def test_an_area_model_with_two_wheel_types_has_correct_pct():
    from endocrine.sim.runner import metrics_that_apply
    r = endocrine.run(HIBAS, "ch5/two_area", robots=4, ticks=100)
    assert "correct_pct" in r.final.columns and "mapped_points" not in r.final.columns
    assert "correct_pct" in metrics_that_apply(r.sim)


def test_the_experiments_doc_example_runs_as_written(tmp_path):
    """docs/experiments.md, "Reporters": its experiment file (the model path made absolute) runs
    and its reporters are in the exported table."""
    import re
    text = (ROOT / "docs" / "experiments.md").read_text()
    section = text[text.index("## Reporters"):text.index("## On a Dask cluster")]
    toml = re.search(r"```toml\n(.*?)```", section, re.S).group(1).replace("../models/", f"{ROOT}/models/")
    p = tmp_path / "exp.toml"
    p.write_text(toml)
    res = endocrine.experiment(p, tmp_path / "demo")
    f = res.final
    assert len(f) == 2
    for name in ("mean_sleep", "resting", "hungry", "speed"):
        assert name in f.columns and f[name].notna().all()
    assert (f["resting"] == f["resting"].round()).all() and ((f["hungry"] >= 0) & (f["hungry"] <= 1)).all()


def test_an_experiment_dict_with_reporters_gives_the_same_numbers_on_two_workers(tmp_path):
    spec = {"name": "two", "replicates": 2, "seed": 4, "reporters": {"h": "mean(hunger)", "r": "fraction(state == rest)"},
            "conditions": [{"name": "a", "model": SLEEP, "scenario": "ch4/octagon", "robots": [3], "ticks": 150}]}
    one = endocrine.experiment(spec, tmp_path / "one")
    two = endocrine.experiment(spec, tmp_path / "two", workers=2)
    cols = ["condition", "robots", "replicate", "h", "r"]
    pd.testing.assert_frame_equal(one.final[cols], two.final[cols])
    pd.testing.assert_frame_equal(one.series[["replicate", "tick", "h", "r"]], two.series[["replicate", "tick", "h", "r"]])
    bad = {**spec, "reporters": {"h": "mean(hungr)"}}
    with pytest.raises(endocrine.EndocrineError, match=r"experiment: reporters.h \(condition a\): reporter 'h'"):
        endocrine.experiment(bad, tmp_path / "bad")


def test_a_run_that_stops_early_keeps_its_last_reporter_values(tmp_path):
    """One robot starts in the nest carrying the only item: it deposits it in tick 0 and the run
    stops (stop = all_items). The one sample recorded holds tick 0's values (holding, at the
    nest, still in state home); the later samples repeat them, as the metrics do."""
    from endocrine.lab.api import set_reporters
    from endocrine.sim.runner import Simulation
    from test_sim_behaviour import NEST_MODEL, compiled, placed, scene
    ctl = compiled(NEST_MODEL, tmp_path)
    sc = scene(boundary={"rect": [0, 0, 4, 6]}, regions=[{"name": "nest", "kind": "nest", "rect": [0, 4.0, 4, 6]}],
               items={"count": 1, "place": [[1.9, 1.0, 2.1, 1.2]]}, robots={"count": 1, "start": [0.2, 0.2, 3.8, 3.0]},
               ticks=600, sample_every=100, stop="all_items")

    def where(R):
        R.x[0], R.y[0] = 2.0, 5.0
        R.carry[0] = 0
        R.item_state[0] = 1
    sim = placed(Simulation(ctl, sc), where)
    set_reporters(sim, {"resting": "count(state == rest)", "carrying": "fraction(holding)", "home": "count(at_nest)"})
    r = sim.run_replicate(0, 0)
    assert r.stop_tick == 1 and len(r.samples) == 6
    assert r.reporters.tolist() == [[0.0, 1.0, 1.0]] * 6


def test_a_reporter_that_is_not_a_number_is_null_in_the_json():
    """0 / 0 at the swarm level is NaN (a reporter over no active robot is too): NaN in .final,
    null in `run --json`, which stays strict JSON."""
    code, out, _ = run_cli("run", SLEEP, "--scenario", "ch4/octagon", "--robots", 3, "--ticks", 100,
                           "--reporter", "none=mean(sleep) * 0 / 0", "--reporter", "n=count(at_nest or not at_nest)",
                           "--json")
    assert code == 0

    def strict(name):
        raise ValueError(name)
    doc = json.loads(out, parse_constant=strict)
    rep = doc["replicates"][0]
    assert rep["final"]["none"] is None and rep["series"]["none"] == [None]
    assert rep["final"]["n"] == 3
    r = endocrine.run(SLEEP, "ch4/octagon", robots=3, ticks=100, reporters={"none": "mean(sleep) * 0 / 0"})
    assert np.isnan(r.final.loc[0, "none"])
