"""The Python API (endocrine.lab.api): run, experiment, load_results, export, reprs, progress."""
import json
import os
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

import endocrine
from endocrine.sim import engine as E
from conftest import ROOT, run_cli

SLEEP = str(ROOT / "models" / "ch4" / "sleep.endo")
HIBAS = str(ROOT / "models" / "ch5" / "hibas.endo")
SMALL = dict(robots=5, ticks=300)


@pytest.fixture(scope="module")
def two():
    return endocrine.run(SLEEP, "ch4/octagon", trials=2, seed=3, **SMALL)


# ---- run --------------------------------------------------------------------------------------
def test_final_has_one_row_per_replicate_and_a_column_per_metric(two):
    f = two.final
    assert list(f["replicate"]) == [0, 1] and list(f["seed"]) == [3, 3]
    # the engine's metrics that apply to a foraging model without areas (no mapped_points, correct_pct)
    metrics = [m for m in E.METRICS if m not in ("tick", "mapped_points", "correct_pct")]
    assert list(f.columns[2:2 + len(metrics)]) == metrics
    assert "mapped_points" not in f.columns and "correct_pct" not in f.columns
    states = ["search", "approach", "carry", "retreat", "rest"]
    for c in ["stop_tick", "blocked_pct", "blocked_pct_max", "carrying_end", "max_dist_from_nest"] + \
             [f"occupancy:{s}" for s in states] + [f"time:{s}" for s in states]:
        assert c in f.columns, c
    assert (f["stop_tick"] == 300).all()
    assert np.allclose(f[[f"time:{s}" for s in states]].sum(axis=1), 1.0)
    assert two.state_names == states and two.metric_names == list(f.columns[2:])


def test_final_matches_the_cli_json(two):
    code, out, _ = run_cli("run", SLEEP, "--scenario", "ch4/octagon", "--robots", 5, "--ticks", 300, "--trials", 2,
                           "--seed", 3, "--json")
    assert code == 0
    doc = json.loads(out)
    assert doc["config"]["version"] == endocrine.__version__
    for rep in doc["replicates"]:
        row = two.final.iloc[rep["replicate"]]
        for k, v in rep["final"].items():
            assert row[k] == pytest.approx(v), k
    assert two.to_json()["config"] == {**doc["config"], "model": SLEEP}


def test_same_seed_same_dataframe_and_workers_do_not_matter(two):
    again = endocrine.run(SLEEP, "ch4/octagon", trials=2, seed=3, workers=2, **SMALL)
    pd.testing.assert_frame_equal(two.final, again.final)
    pd.testing.assert_frame_equal(two.series, again.series)
    other = endocrine.run(SLEEP, "ch4/octagon", trials=2, seed=4, **SMALL)
    assert not other.final.drop(columns="seed").equals(two.final.drop(columns="seed"))


def test_series_is_long_form(two):
    s = two.series
    assert list(s.columns) == ["replicate", "time", "tick", "metric", "value"]
    metrics = [m for m in E.METRICS if m not in ("tick", "mapped_points", "correct_pct")] + \
        [f"occupancy:{x}" for x in two.state_names]
    assert sorted(s["metric"].unique()) == sorted(metrics)
    assert len(s) == 2 * 3 * len(metrics)          # replicates x samples (every 100 of 300 ticks) x metrics
    assert np.allclose(s["time"], s["tick"] * 0.1)
    last = s[(s.replicate == 1) & (s.metric == "energy")].sort_values("tick")["value"].iloc[-1]
    assert last == pytest.approx(two.final.loc[1, "energy"])


def test_trace_per_robot_per_tick():
    r = endocrine.run(SLEEP, "ch4/octagon", trace=True, **SMALL)
    ds = r.trace
    import xarray as xr
    assert isinstance(ds, xr.Dataset)
    assert dict(ds.sizes) == {"tick": 300, "robot": 5}
    for v in ["avoidance", "hunger", "sleep", "input:avoiding", "input:at_nest", "state"]:
        assert v in ds.data_vars, v
    assert set(np.unique(ds["state"].values)) <= set(r.state_names)
    assert np.allclose(ds["time"].values, np.arange(300) * 0.1)
    tf = r.trace_frame
    assert len(tf) == 300 * 5 and list(tf.columns[:4]) == ["tick", "time", "robot", "replicate"]
    assert (tf["replicate"] == 0).all() and ds.attrs["replicate"] == 0
    one = tf[(tf.robot == 2)].set_index("tick")["hunger"]
    assert np.allclose(one.values, ds["hunger"].sel(robot=2).values)
    # hormones stay in their declared range; avoidance is stimulated only while avoiding
    assert float(ds["hunger"].max()) <= 250 and float(ds["avoidance"].min()) >= 0
    picked = endocrine.run(SLEEP, "ch4/octagon", trace=[1, 3], **SMALL)
    assert list(picked.trace["robot"].values) == [1, 3]
    assert np.allclose(picked.trace["hunger"].sel(robot=3).values, ds["hunger"].sel(robot=3).values)


def test_trace_without_xarray_is_a_dataframe(monkeypatch):
    r = endocrine.run(SLEEP, "ch4/octagon", trace=[0], robots=3, ticks=50)
    monkeypatch.setitem(sys.modules, "xarray", None)
    t = r.trace
    assert isinstance(t, pd.DataFrame) and len(t) == 50


def test_no_trace_is_a_clear_error(two):
    with pytest.raises(endocrine.EndocrineError, match="trace=True"):
        two.trace


def test_a_controller_can_be_run_and_keeps_its_parameters():
    ctl = endocrine.compile_model(SLEEP)
    r = endocrine.run(ctl, "ch4/octagon", params={"gamma_A": 0.5}, **SMALL)
    assert r.config["params"]["gamma_A"] == 0.5 and ctl.params["gamma_A"] == 0.2
    by_path = endocrine.run(SLEEP, "ch4/octagon", params={"gamma_A": 0.5}, **SMALL)
    pd.testing.assert_frame_equal(r.final, by_path.final)


@pytest.mark.parametrize("call, message", [
    (lambda: endocrine.run("nope.endo", "ch4/octagon"), "no such model file: nope.endo"),
    (lambda: endocrine.run(SLEEP, "ch9/nowhere"), "ch9/nowhere"),
    (lambda: endocrine.run(SLEEP, "ch4/octagon", robots=0), "robots must be a whole number >= 1"),
    (lambda: endocrine.run(SLEEP, "ch4/octagon", trials=1.5), "trials must be a whole number"),
    (lambda: endocrine.run(SLEEP, "ch4/octagon", trials=10 ** 9), "trials must be at most 100,000"),
    (lambda: endocrine.run(SLEEP, "ch4/octagon", robots=10 ** 6), "robots must be at most 100,000"),
    (lambda: endocrine.run(SLEEP, "ch4/octagon", ticks=10 ** 8), "ticks must be at most 10,000,000"),
    (lambda: endocrine.run(SLEEP, "ch4/octagon", workers=10 ** 4), "workers must be at most 256"),
    (lambda: endocrine.run(SLEEP, "ch4/octagon", params=[1, 2]), "params are a dict of parameter name -> number"),
    (lambda: endocrine.run(SLEEP, "ch4/octagon", params={"gama_A": 1}), "did you mean 'gamma_A'"),
    (lambda: endocrine.run(SLEEP, "ch4/octagon", robots=3, trace=[7]), "robot 7 is not in a swarm of 3"),
    (lambda: endocrine.run(HIBAS, "ch4/octagon"), "cannot run model"),
    (lambda: endocrine.compile_model(SLEEP, target="reference") and
     endocrine.run(endocrine.compile_model(SLEEP, target="reference"), "ch4/octagon"), "numba"),
])
def test_bad_input_is_a_clear_error(call, message):
    with pytest.raises(endocrine.EndocrineError) as e:
        call()
    assert message in str(e.value)


def test_a_model_with_errors_carries_its_diagnostics(tmp_path):
    p = tmp_path / "bad.endo"
    p.write_text("model m host foraging\ninput avoiding: bool\nhormone a in 0..250 { decay 0.999 stimulus avoidng }\n")
    with pytest.raises(endocrine.EndocrineError, match="has errors") as e:
        endocrine.run(p, "ch4/octagon")
    assert "E104" in e.value.details and "did you mean 'avoiding'?" in e.value.details


def test_to_csv_round_trip_and_never_onto_an_input(two, tmp_path):
    path = two.to_csv(tmp_path / "final.csv")
    back = pd.read_csv(path)
    assert list(back.columns) == list(two.final.columns) and len(back) == 2
    assert np.allclose(back["energy"], two.final["energy"])
    s = pd.read_csv(two.to_csv(tmp_path / "series.csv", table="series"))
    assert len(s) == len(two.series)
    with pytest.raises(endocrine.EndocrineError, match="input of this command"):
        two.to_csv(SLEEP)


def test_cli_run_csv(tmp_path):
    out = tmp_path / "run.csv"
    code, stdout, err = run_cli("run", SLEEP, "--scenario", "ch4/octagon", "--robots", 4, "--ticks", 200,
                                "--trials", 3, "--csv", out)
    assert code == 0 and f"wrote {out}" in err and "sleep_arbitration in octagon" in stdout
    df = pd.read_csv(out)
    assert len(df) == 3 and "energy_efficiency" in df.columns and "blocked_pct" in df.columns
    code, _, err = run_cli("run", SLEEP, "--scenario", "ch4/octagon", "--csv", SLEEP)
    assert code == 2 and "input of this command" in err


# ---- experiments, results, export -----------------------------------------------------------
def tiny_experiment(name="tiny"):
    return {"name": name, "replicates": 2, "seed": 1,
            "conditions": [{"name": "hormone", "model": SLEEP, "scenario": "ch4/octagon", "robots": [4], "ticks": 200}],
            "sweeps": [{"name": "g", "model": SLEEP, "scenario": "ch4/octagon", "param": "gamma_A",
                        "values": [0.1, 0.4], "robots": [4], "ticks": 200}]}


@pytest.fixture(scope="module")
def exp_db(tmp_path_factory):
    out = tmp_path_factory.mktemp("exp")
    res = endocrine.experiment(tiny_experiment(), out=out)
    return res, out


def test_experiment_from_a_dict(exp_db):
    res, out = exp_db
    assert res.summary["ran"] == 6 and res.summary["jobs"] == 6
    f = res.final
    assert len(f) == 6 and sorted(f["condition"].unique()) == ["g=0.1", "g=0.4", "hormone"]
    assert list(f.columns[:6]) == ["condition", "robots", "replicate", "seed", "param:gamma_A", "seconds"]
    assert f.loc[f.condition == "g=0.4", "param:gamma_A"].tolist() == [0.4, 0.4]
    assert f.loc[f.condition == "hormone", "param:gamma_A"].isna().all()
    assert "energy_efficiency" in f.columns and "blocked_pct" in f.columns
    again = endocrine.experiment(tiny_experiment(), out=out)      # resumes: nothing left to run
    assert again.summary["ran"] == 0 and again.summary["skipped"] == 6
    # the numbers are those of run() with the experiment's seed
    r = endocrine.run(SLEEP, "ch4/octagon", robots=4, ticks=200, trials=2, seed=1)
    hormone = f[f.condition == "hormone"].reset_index(drop=True)
    assert np.allclose(hormone["energy"], r.final["energy"])
    assert "ExperimentResult tiny: 0 replicates run, 6 already stored" in repr(again)


def test_load_results_series(exp_db):
    res, out = exp_db
    s = endocrine.load_results(out / "results.sqlite").series
    assert list(s.columns[:5]) == ["condition", "robots", "replicate", "tick", "time"]
    assert len(s) == 6 * 2                               # 2 samples (ticks 100, 200) per replicate
    assert "energy" in s.columns and "occupancy:rest" in s.columns
    r = endocrine.load_results(out / "results.sqlite")
    assert "Results results.sqlite: 6 replicates" in repr(r) and r.conditions == ["g=0.1", "g=0.4", "hormone"]


def test_compare_is_the_stats_command(exp_db):
    res, out = exp_db
    db = out / "results.sqlite"
    cmp = endocrine.load_results(db).compare("items_delivered")
    code, stdout, _ = run_cli("stats", db, "--metric", "items_delivered", "--json")
    rows = json.loads(stdout)
    assert code == 0 and len(cmp) == len(rows) == 3          # three conditions at one swarm size: 3 pairs
    assert list(cmp["a"]) == [r["a"] for r in rows] and np.allclose(cmp["A"], [r["A"] for r in rows])
    with pytest.raises(endocrine.EndocrineError, match="did you mean 'energy_efficiency'"):
        endocrine.load_results(db).compare("energy_eficiency")


def test_reproduce_passes_progress_and_the_cli_prints_lines(tmp_path, monkeypatch):
    """The wiring (the chapters themselves run in the slow tests of test_reproduce.py)."""
    import endocrine.lab.reproduce as R
    seen = []

    def fake_run_chapter(ch, out, quick, reps, workers, scheduler=None, progress=None, **options):
        seen.append((ch, quick, reps, workers))
        for _ in range(2):                       # two studies of 2 replicates each
            progress(0, 2)
            for _ in range(2):
                progress(1, None)
        return {"chapter": ch, "quick": quick, "version": endocrine.__version__,
                "comparisons": [{"study": "s", "a": "x", "b": "y", "metric": "m", "better": "neither"}],
                "robot_ticks": 10, "seconds": 1.0, "wall_seconds": 1.0, "flags": [], "degenerate": 0}

    monkeypatch.setattr(R, "run_chapter", fake_run_chapter)
    code, out, err = run_cli("reproduce", "ch3", "--quick", "--out", tmp_path)
    assert code == 0 and seen == [("ch3", True, None, 1)]
    assert "ch3: 2 replicates to run" in err and "ch3: 2/2 replicates (100%)" in err
    assert "ch3 (part 2): 2 replicates to run" in err
    assert "ch3: 1 comparisons (0 significant)" in out
    rep = endocrine.reproduce("ch5", out=tmp_path, quick=True, progress=lambda n, total: None)
    assert list(rep.comparisons["chapter"]) == ["ch5"] and rep.reports["ch5"] == tmp_path / "ch5" / "report.md"
    with pytest.raises(endocrine.EndocrineError, match="chapter must be one of"):
        endocrine.reproduce("ch7")


def test_bad_experiments(tmp_path):
    bad = tiny_experiment()
    bad["conditions"][0]["params"] = {"gama_A": 1}
    with pytest.raises(endocrine.EndocrineError, match="did you mean 'gamma_A'"):
        endocrine.experiment(bad, out=tmp_path / "x")
    with pytest.raises(endocrine.EndocrineError, match="no such results database"):
        endocrine.load_results(tmp_path / "none.sqlite")
    (tmp_path / "f").write_text("")
    with pytest.raises(endocrine.EndocrineError, match="is a file"):
        endocrine.experiment(tiny_experiment(), out=tmp_path / "f")


def test_export_csv_and_parquet_round_trip(exp_db, tmp_path):
    res, out = exp_db
    db = out / "results.sqlite"
    code, _, err = run_cli("export", db, "-o", tmp_path / "final.csv")
    assert code == 0 and "6 rows" in err
    back = pd.read_csv(tmp_path / "final.csv")
    assert list(back.columns) == list(res.final.columns)
    assert np.allclose(back["energy"], res.final["energy"])
    code, _, _ = run_cli("export", db, "-o", tmp_path / "final.parquet")
    assert code == 0
    pq = pd.read_parquet(tmp_path / "final.parquet")
    pd.testing.assert_frame_equal(pq, res.final, check_dtype=False)
    code, _, _ = run_cli("export", db, "--table", "series", "--format", "csv", "-o", tmp_path / "s.txt")
    assert code == 0 and len(pd.read_csv(tmp_path / "s.txt")) == len(res.series)


def test_export_bad_input(exp_db, tmp_path, monkeypatch):
    db = exp_db[1] / "results.sqlite"
    code, _, err = run_cli("export", db, "-o", tmp_path / "x.xlsx")
    assert code == 2 and "--format csv|parquet" in err
    code, _, err = run_cli("export", db, "--format", "csv", "-o", db)
    assert code == 2 and "input of this command" in err
    monkeypatch.setitem(sys.modules, "pyarrow", None)
    code, _, err = run_cli("export", db, "-o", tmp_path / "x.parquet")
    assert code == 1 and "needs pyarrow" in err and not (tmp_path / "x.parquet").exists()
    (tmp_path / "not.sqlite").write_text("hello")
    code, _, err = run_cli("export", tmp_path / "not.sqlite", "-o", tmp_path / "y.csv")
    assert code == 1 and "not a results database" in err


def test_experiment_progress_lines_off_a_terminal(tmp_path):
    toml = tmp_path / "e.toml"
    toml.write_text(f'''name = "prog"
replicates = 3
[[conditions]]
name = "a"
model = "{SLEEP}"
scenario = "ch4/octagon"
robots = [3]
ticks = 100
''')
    code, out, err = run_cli("experiment", toml, "--out", tmp_path / "o")
    assert code == 0 and "prog: 3 replicates run" in out
    assert "prog: 3 replicates to run" in err and "prog: 3/3 replicates (100%)" in err
    code, out, err = run_cli("experiment", toml, "--out", tmp_path / "o2", "--quiet")
    assert code == 0 and "replicates run" in out and err == ""
    code, _, err = run_cli("experiment", toml, "--out", tmp_path / "o3", "-q", "-v")
    assert code == 2 and "exclude each other" in err


def test_quiet_and_verbose_run():
    args = ("run", SLEEP, "--scenario", "ch4/octagon", "--robots", 3, "--ticks", 100)
    code, out, err = run_cli(*args, "--quiet")
    assert code == 0 and err == "" and "sleep_arbitration in octagon" in out
    code, out2, err = run_cli(*args, "--verbose")
    assert code == 0 and "running sleep_arbitration in octagon: 3 robots, 100 ticks" in err
    assert "replicate 0:" in err and out2 == out
    code, _, err = run_cli(*args)
    assert code == 0 and "running sleep_arbitration" not in err and "s)" in err


@pytest.mark.parametrize("command", ["run", "experiment", "reproduce", "tune", "bench"])
def test_every_long_command_has_quiet_and_verbose(command):
    code, out, _ = run_cli(command, "--help")
    assert code == 0 and "--quiet" in out and "--verbose" in out


def test_tune_json_has_the_version():
    code, out, _ = run_cli("tune", SLEEP, "--scenario", "ch4/octagon", "--param", "gamma_A=0.1..0.5",
                           "--population", 2, "--generations", 0, "--trials", 1, "--robots", 3, "--ticks", 50,
                           "--json")
    assert code == 0 and json.loads(out)["version"] == endocrine.__version__


# ---- progress and imports --------------------------------------------------------------------
def test_a_cold_kernel_compile_says_so(tmp_path):
    env = {**os.environ, "ENDOCRINE_CACHE_DIR": str(tmp_path / "cold")}
    code = f"import endocrine; endocrine.compile_model({SLEEP!r})"
    first = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, cwd=ROOT)
    assert first.returncode == 0, first.stderr
    assert "compiling sleep_arbitration (first run of this model" in first.stderr
    second = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, cwd=ROOT)
    assert second.returncode == 0 and "compiling" not in second.stderr


def test_import_endocrine_stays_light():
    code = ("import sys, endocrine; print('endocrine.sim' in sys.modules, 'pandas' in sys.modules); "
            "endocrine.run; print('endocrine.lab.api' in sys.modules, callable(endocrine.run))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["False", "False", "True", "True"]
    assert "run" in dir(endocrine) and "load_results" in endocrine.__all__
    with pytest.raises(AttributeError):
        endocrine.no_such_thing


# ---- notebook-friendly objects ---------------------------------------------------------------
def test_reprs(two, exp_db):
    ctl = endocrine.compile_model(SLEEP)
    r = repr(ctl)
    assert r.startswith("<Controller sleep_arbitration (numba)") and "hormones avoidance, hunger, sleep" in r
    assert "(initial search)" in r and "13 parameters" in r
    assert ctl.state_names == ["search", "approach", "carry", "retreat", "rest"]
    assert ctl.hormone_names == ["avoidance", "hunger", "sleep"] and ctl.initial_state == "search"
    assert ctl.input_names[:2] == ["avoiding", "delivered"] and ctl.output_names == []
    st = ctl.init(4, seed=1)
    assert repr(st) == "<State of sleep_arbitration: 4 robots, tick 0; in states: search 4>"
    assert st.state_names == ["search"] * 4 and st.state_names() == ["search"] * 4     # the old method still works
    res = endocrine.check_file(SLEEP)
    assert repr(res).startswith("<CheckResult ") and "ok (0 errors" in repr(res) and "states search" in repr(res)
    assert res.state_names == ctl.state_names and "avoidance" in res.explain()
    bad = endocrine.check_text("model m host foraging\nhormone a in 0..1 { decay 2 }\n")
    assert repr(bad).startswith("<CheckResult <string>: errors (1 error, 1 warning); model m")
    assert "error[E502]: decay of 'a' is 2" in bad.report() and len(bad.warnings) == 1
    rr = repr(two)
    assert "RunResult sleep_arbitration in octagon: 5 robots, 300 ticks, 2 replicates, seed 3" in rr
    assert "median items_delivered" in rr
    h = two._repr_html_()
    assert "<table" in h and "energy_efficiency" in h and "</table>" in h
    assert "<table" in exp_db[0]._repr_html_()


def test_model_graph_svg_and_save(tmp_path):
    g = endocrine.draw(SLEEP)
    assert repr(g).startswith("<ModelGraph sleep_arbitration:")
    svg = g._repr_svg_()
    assert "<svg" in svg and "avoidance" in svg and "hunger" in svg
    assert g.state_names == ["search", "approach", "carry", "retreat", "rest"]
    assert {"source", "target", "role"} <= set(g.edges[0])
    assert "digraph" in g.dot
    png = g.save(tmp_path / "g.png")
    assert png.read_bytes()[:4] == b"\x89PNG"
    assert endocrine.compile_model(SLEEP).draw().name == "sleep_arbitration"
    assert endocrine.check_file(SLEEP).draw().svg.count("<svg") == 1
    with pytest.raises(ValueError, match=".svg, .png or .dot"):
        g.save(tmp_path / "g.jpg")
