"""Full-factorial grids, scenario overrides (TOML, --set, run(set=...)), and plot --sweep that
facets or refuses when other axes vary (issue 25, item 1)."""
import json
import re
import sqlite3

import pytest

from conftest import ROOT, run_cli

SLEEP = ROOT / "models" / "ch4" / "sleep.endo"

GRID = f"""
name = "grid"
replicates = 2
seed = 1

[[grids]]
name = "g"
model = "{SLEEP}"
scenario = "ch4/octagon"
ticks = 200
[grids.axes]
gamma_A = [0.0, 5.0]
"robots.count" = [2, 3]
"""


def rows_of(db):
    con = sqlite3.connect(db)
    rows = con.execute("SELECT job, condition, robots, params, replicate, seed, final FROM replicates "
                       "ORDER BY job").fetchall()
    samples = con.execute("SELECT job, sample, tick, metrics FROM samples ORDER BY job, sample").fetchall()
    con.close()
    return rows, samples


@pytest.fixture(scope="module")
def grid(tmp_path_factory):
    """The 2 x 2 grid (a model parameter x a scenario key), run with 1 and with 2 workers."""
    from endocrine.lab.experiment import run_experiment
    tmp = tmp_path_factory.mktemp("grid")
    p = tmp / "grid.toml"
    p.write_text(GRID)
    one = run_experiment(p, tmp / "w1", workers=1)
    two = run_experiment(p, tmp / "w2", workers=2)
    return p, tmp, one, two


def test_a_2x2_grid_runs_4_conditions_with_their_values(grid):
    p, tmp, one, _ = grid
    assert (one["jobs"], one["ran"]) == (8, 8)                  # 4 conditions x 2 replicates
    rows, _ = rows_of(tmp / "w1" / "results.sqlite")
    by = {}
    for job, cond, robots, params, k, seed, final in rows:
        by[(cond, k)] = (robots, json.loads(params), json.loads(final))
    conds = sorted({c for c, _ in by})
    assert conds == ["g[gamma_A=0,robots.count=2]", "g[gamma_A=0,robots.count=3]",
                     "g[gamma_A=5,robots.count=2]", "g[gamma_A=5,robots.count=3]"]
    for (cond, k), (robots, params, final) in by.items():
        g, n = re.fullmatch(r"g\[gamma_A=(\d),robots.count=(\d)\]", cond).groups()
        assert params == {"gamma_A": float(g), "set.robots.count": int(n)}    # every axis's value stored
        assert robots == int(n)                                               # the swarm is that size
    # each condition's numbers are those of `endocrine run` with that parameter and --set
    import endocrine
    for g in (0.0, 5.0):
        for n in (2, 3):
            ref = endocrine.run(SLEEP, "ch4/octagon", ticks=200, trials=2, seed=1, params={"gamma_A": g},
                                set={"robots.count": n}).final
            for k in range(2):
                final = by[(f"g[gamma_A={g:g},robots.count={n}]", k)][2]
                assert final["energy"] == ref["energy"][k] and final["items_delivered"] == ref["items_delivered"][k]
    # and the axes change what happens: more robots spend more; gamma_A = 5 (avoidance makes
    # the sleep hormone rise) puts robots to rest and spends less than gamma_A = 0
    e = lambda g, n, k=0: by[(f"g[gamma_A={g},robots.count={n}]", k)][2]["energy"]
    assert e(0, 3) > e(0, 2)
    assert e(5, 2) < e(0, 2)


def test_grid_numbers_do_not_depend_on_workers_and_resume_runs_nothing(grid):
    from endocrine.lab.experiment import run_experiment
    p, tmp, one, two = grid
    assert rows_of(tmp / "w1" / "results.sqlite") == rows_of(tmp / "w2" / "results.sqlite")
    again = run_experiment(p, tmp / "w2", workers=2)
    assert (again["ran"], again["skipped"]) == (0, 8)


def test_an_interrupted_grid_resumes_to_the_same_database(grid, tmp_path):
    """Stopped after 3 of its 8 replicates (an exception in the write loop, as Ctrl-C raises),
    the rerun runs the 5 missing ones and the database equals the uninterrupted one."""
    from endocrine.lab.experiment import run_experiment
    p, tmp, _, _ = grid
    stored = []

    def progress(n, total):
        if total is None:
            stored.append(n)
            if len(stored) == 3:
                raise KeyboardInterrupt
    with pytest.raises(KeyboardInterrupt):
        run_experiment(p, tmp_path / "cut", progress=progress)
    assert len(rows_of(tmp_path / "cut" / "results.sqlite")[0]) == 3
    res = run_experiment(p, tmp_path / "cut")
    assert (res["ran"], res["skipped"]) == (5, 3)
    assert rows_of(tmp_path / "cut" / "results.sqlite") == rows_of(tmp / "w1" / "results.sqlite")


def test_resuming_with_other_set_values_is_refused(grid):
    """--set values are stored with the experiment: a rerun with others would mix two experiments."""
    p, tmp, _, _ = grid
    code, _, err = run_cli("experiment", p, "--out", tmp / "w1", "--set", "sensors.camera=1.5")
    assert code == 1 and "holds results of a different experiment (the file, or its --set values" in err
    assert len(rows_of(tmp / "w1" / "results.sqlite")[0]) == 8


def test_export_has_a_column_per_axis(grid):
    import endocrine
    _, tmp, _, _ = grid
    final = endocrine.load_results(tmp / "w1" / "results.sqlite").final
    assert sorted(set(final["param:gamma_A"])) == [0.0, 5.0]
    assert sorted(set(final["param:set.robots.count"])) == [2, 3]
    assert (final["robots"] == final["param:set.robots.count"]).all()


def test_plot_sweep_facets_by_the_other_axis_and_where_picks(grid, tmp_path):
    _, tmp, _, _ = grid
    db = tmp / "w1" / "results.sqlite"
    code, _, err = run_cli("plot", db, "--metric", "energy", "--sweep", "gamma_A", "-o", tmp_path / "f.svg")
    assert code == 0, err
    svg = (tmp_path / "f.svg").read_text()
    assert len(re.findall(r'<g id="axes_\d+"', svg)) == 2           # one panel per robots.count
    code, _, err = run_cli("plot", db, "--metric", "energy", "--sweep", "gamma_A", "--where", "robots.count=3",
                           "-o", tmp_path / "w.svg")
    assert code == 0, err
    assert len(re.findall(r'<g id="axes_\d+"', (tmp_path / "w.svg").read_text())) == 1
    code, _, err = run_cli("plot", db, "--metric", "energy", "--sweep", "gamma_A", "--where", "robots.count=7",
                           "-o", tmp_path / "x.svg")
    assert code == 1 and "takes 2, 3" in err


# ---- validation (no simulation) --------------------------------------------------------------
def _load(tmp_path, text):
    from endocrine.lab.experiment import load
    p = tmp_path / "e.toml"
    p.write_text(text)
    return load(p)


@pytest.mark.parametrize("axes, message", [
    ('gamma_A = { from = 0, to = 1, step = 0.001 }\n"robots.count" = { from = 1, to = 100, step = 1 }',
     r"grids\.0\.axes: the grid is 1001 x 100 = 100,100 conditions; a grid has at most 10,000"),
    ("gamma_A = [nan]", r"grids\.0\.axes\.gamma_A\.0: Input should be a finite number"),
    ("gamma_A = []", r"grids\.0\.axes\.gamma_A: List should have at least 1 item"),
    ("gamma_A = [1, 1.0000001]", r"both show as '1'"),
    ('stop = ["never", "target"]', r"a model parameter takes numbers \(got 'never'\); for the scenario key write "
                                   r"'set\.stop'"),
    ('"robots.count" = [2]\n"set.robots.count" = [3]', "are the same scenario key"),
])
def test_bad_grids_are_refused_with_file_line_and_key(tmp_path, axes, message):
    from endocrine.lab.experiment import ExperimentError
    text = GRID.split("[grids.axes]")[0] + "[grids.axes]\n" + axes + "\n"
    with pytest.raises(ExperimentError, match=message) as e:
        _load(tmp_path, text)
    assert re.match(rf"{re.escape(str(tmp_path / 'e.toml'))}:\d+: grids\.0\.axes", str(e.value))


def test_a_sweep_is_still_a_one_axis_condition_family(tmp_path):
    from endocrine.lab.experiment import jobs_of
    exp, base = _load(tmp_path, GRID + f"""
[[sweeps]]
name = "s"
model = "{SLEEP}"
scenario = "ch4/octagon"
param = "robots.count"               # a dotted name is a scenario key, as on a grid's axis
values = [2, 4]
""")
    assert exp.sweeps[0].param == "set.robots.count"
    names = sorted({j.condition for j in jobs_of(exp, base)})
    assert names == ["g[gamma_A=0,robots.count=2]", "g[gamma_A=0,robots.count=3]", "g[gamma_A=5,robots.count=2]",
                     "g[gamma_A=5,robots.count=3]", "s=2", "s=4"]


def test_grid_values_are_checked_against_the_scenario_and_the_model(tmp_path):
    from endocrine.lab.experiment import validate
    exp, base = _load(tmp_path, GRID.replace('"robots.count" = [2, 3]', '"sensors.contact_range" = [0.1, -1]'))
    problems = validate(exp, base)
    assert problems == ["g[sensors.contact_range=-1]: scenario 'octagon': sensors.contact_range = -1: "
                        "Input should be greater than 0"]
    exp, base = _load(tmp_path, GRID.replace('gamma_A = [0.0, 5.0]', 'gama_A = [0.0, 5.0]'))
    assert any("no parameter 'gama_A'; did you mean 'gamma_A'?" in p for p in validate(exp, base))
    exp, base = _load(tmp_path, GRID.replace('"robots.count"', '"robots.cont"'))
    assert any("has no key 'robots.cont'; did you mean 'robots.count'?" in p for p in validate(exp, base))


def test_top_level_set_and_cli_set_apply_to_every_condition(tmp_path):
    from endocrine.lab.experiment import ExperimentError, jobs_of, with_overrides
    exp, base = _load(tmp_path, 'set = { "sensors.camera" = 1.5, "items.count" = 7 }\n' + GRID)
    jobs = jobs_of(exp, base)
    assert all(dict(j.set)["sensors.camera"] == 1.5 and dict(j.set)["items.count"] == 7 for j in jobs)
    cli = with_overrides(exp, {"items.count": 9})
    assert all(dict(j.set)["items.count"] == 9 for j in jobs_of(cli, base))          # --set wins over the file
    with pytest.raises(ExperimentError, match=r"--set robots.count: the grid 'g' varies this key"):
        with_overrides(exp, {"robots.count": 4})


def test_experiment_cli_set_errors_name_the_key(tmp_path):
    p = tmp_path / "e.toml"
    p.write_text(GRID)
    code, _, err = run_cli("experiment", p, "--out", tmp_path / "o", "--set", "robots.count=4")
    assert code == 1 and "--set robots.count: the grid 'g' varies this key" in err
    code, _, err = run_cli("experiment", p, "--out", tmp_path / "o", "--set", "sensors.contact_range=-1")
    assert code == 1 and "sensors.contact_range = -1: Input should be greater than 0" in err
    assert not (tmp_path / "o" / "results.sqlite").exists()


# ---- --set and run(set=...) ------------------------------------------------------------------
@pytest.mark.parametrize("pair, message", [
    ("sensors.contact_range=-1", "--set: scenario 'octagon': sensors.contact_range = -1: Input should be greater than 0"),
    ("sensors.contact_rang=0.2", "--set: scenario 'octagon' has no key 'sensors.contact_rang'; did you mean "
                                 "'sensors.contact_range'?"),
    ("sensors=1", "'sensors' is a table, not a value; set one of its keys (sensors.avoid_range"),
    ("robots.count=2.5", "robots.count = 2.5: Input should be a valid integer"),
    ("robots.count=abc", "robots.count = 'abc': text is not a value for this key"),
    ("sensors.camera=nan", "sensors.camera = nan: Input should be a finite number"),
])
def test_run_set_errors_name_the_key(pair, message):
    code, out, err = run_cli("run", SLEEP, "--scenario", "ch4/octagon", "--ticks", "5", "--set", pair)
    assert code == 1 and message in err and "Traceback" not in err and out == ""


def test_set_without_a_value_is_a_usage_error():
    code, _, err = run_cli("run", SLEEP, "--scenario", "ch4/octagon", "--set", "robots.count")
    assert code == 2 and "--set wants KEY=VALUE" in err


def test_run_set_changes_the_scenario():
    import endocrine
    res = endocrine.run(SLEEP, "ch4/octagon", ticks=20, set={"robots.count": 3, "sensors.contact_range": 0.2})
    assert res.config["robots"] == 3 and res.sim.scenario.robots.count == 3
    assert res.sim.scenario.sensors.contact_range == 0.2
    plain = endocrine.run(SLEEP, "ch4/octagon", ticks=20)
    assert plain.sim.scenario.robots.count == 10 and plain.sim.scenario.sensors.contact_range == 0.1
    code, out, _ = run_cli("run", SLEEP, "--scenario", "ch4/octagon", "--ticks", "20", "--set", "robots.count=3",
                           "--json")
    config = json.loads(out)["config"]
    assert code == 0 and config["robots"] == 3 and config["set"] == {"robots.count": 3}
    assert res.config["set"] == {"robots.count": 3, "sensors.contact_range": 0.2} and "set" not in plain.config


def test_run_set_is_validated_by_the_schema():
    import endocrine
    with pytest.raises(endocrine.EndocrineError, match=r"sensors\.contact_range = -1: Input should be greater than 0"):
        endocrine.run(SLEEP, "ch4/octagon", ticks=5, set={"sensors.contact_range": -1})
    with pytest.raises(endocrine.EndocrineError, match=r"no key 'robots\.conut'; did you mean 'robots\.count'"):
        endocrine.run(SLEEP, "ch4/octagon", ticks=5, set={"robots.conut": 3})
    with pytest.raises(endocrine.EndocrineError, match="set must be a dict"):
        endocrine.run(SLEEP, "ch4/octagon", ticks=5, set=[("robots.count", 3)])
    # a cross-key rule of the schema holds too (no_turn <= soft_turn <= hard_turn)
    with pytest.raises(endocrine.EndocrineError, match="no_turn <= soft_turn <= hard_turn"):
        endocrine.run(SLEEP, "ch4/octagon", ticks=5, set={"avoidance.no_turn": 100})


def test_view_takes_set_and_refuses_a_bad_value():
    code, _, err = run_cli("view", SLEEP, "--scenario", "ch4/octagon", "--set", "sensors.contact_range=-1",
                           "--no-browser")
    assert code == 1 and "--set: scenario 'octagon': sensors.contact_range = -1" in err


@pytest.mark.parametrize("command", ["run", "experiment", "view", "tune", "bench"])
def test_every_scenario_command_documents_set(command):
    code, out, _ = run_cli(command, "--help")
    assert code == 0 and "--set KEY=VALUE" in out


# ---- plot --sweep with other axes (a database written directly, no simulation) -------------------
def _database(path, cells, replicates=3):
    """cells: (condition, {param: value}, robots); the metric depends on every value."""
    from endocrine.lab.experiment import Job, Store
    store = Store(path)
    for name, params, n in cells:
        for k in range(replicates):
            value = sum(params.values()) + k + n / 100
            job = Job(json.dumps([name, n, k]), name, "m.endo", "ch4/octagon", n, None,
                      tuple(sorted(params.items())), k, 0)
            store.write(job, {"robots": n, "final": {"items_delivered": value}, "seconds": 0.0, "robot_ticks": 0},
                        samples=False)
    store.db.close()
    return path




def test_sweep_facets_one_labelled_panel_per_other_value(tmp_path, figures):
    cells = [(f"g[a={a},b={b}]", {"a": a, "b": b}, 10) for a in (1, 2, 3) for b in (10, 20)]
    db = _database(tmp_path / "r.sqlite", cells)
    code, _, err = run_cli("plot", db, "--metric", "items_delivered", "--sweep", "a", "-o", tmp_path / "s.png")
    assert code == 0, err
    axes = figures[0].axes
    assert len(axes) == 2 and [ax.get_title() for ax in axes] == ["b=10", "b=20"]
    for ax, b in zip(axes, (10, 20)):
        xs, ys = ax.get_lines()[0].get_data()
        assert list(xs) == [1, 2, 3] and list(ys) == [a + b + 1 + 0.1 for a in (1, 2, 3)]   # median of k = 0..2
    assert "one panel per b" in figures[0]._suptitle.get_text()


def test_sweep_refuses_when_the_panels_would_be_too_many(tmp_path):
    cells = [(f"g[a={a},b={b},c={c}]", {"a": a, "b": b, "c": c}, 10) for a in (1, 2) for b in range(5)
             for c in range(4)]
    db = _database(tmp_path / "r.sqlite", cells, replicates=1)
    code, _, err = run_cli("plot", db, "--metric", "items_delivered", "--sweep", "a", "-o", tmp_path / "s.png")
    assert code == 1 and not (tmp_path / "s.png").exists()
    assert "other axes vary in the data (b (5 values: 0, 1, 2, 3, 4); c (4 values: 0, 1, 2, 3)): 20 panels" in err
    assert "--where AXIS=VALUE" in err and "--where b=0" in err
    code, _, err = run_cli("plot", db, "--metric", "items_delivered", "--sweep", "a", "--where", "b=1",
                           "--where", "c=2", "-o", tmp_path / "s.png")
    assert code == 0, err


def test_two_sweeps_of_one_parameter_are_not_pooled(tmp_path, figures):
    """The same parameter swept for two models: the two sweeps are two panels (axis 'group')."""
    cells = [(f"{m}={v}", {"speed": v}, 10) for m in ("hormone", "timer") for v in (5, 20)]
    db = _database(tmp_path / "r.sqlite", cells)
    code, _, err = run_cli("plot", db, "--metric", "items_delivered", "--sweep", "speed", "-o", tmp_path / "s.png")
    assert code == 0, err
    assert [ax.get_title() for ax in figures[0].axes] == ["group=hormone", "group=timer"]
    code, _, err = run_cli("plot", db, "--metric", "items_delivered", "--sweep", "speed", "--where", "group=timer",
                           "-o", tmp_path / "t.png")
    assert code == 0 and len(figures[1].axes) == 1


def test_heatmap_refuses_when_a_third_axis_varies(tmp_path):
    cells = [(f"g[a={a},b={b},c={c}]", {"a": a, "b": b, "c": c}, 10) for a in (1, 2) for b in (1, 2) for c in (7, 8)]
    db = _database(tmp_path / "r.sqlite", cells)
    code, _, err = run_cli("plot", db, "--metric", "items_delivered", "--sweep", "a", "--sweep", "b",
                           "-o", tmp_path / "h.png")
    assert code == 1 and "other axes vary in the data (c (2 values: 7, 8))" in err and "--where c=7" in err
    code, _, err = run_cli("plot", db, "--metric", "items_delivered", "--sweep", "a", "--sweep", "b",
                           "--where", "c=8", "-o", tmp_path / "h.png")
    assert code == 0, err


def test_a_plain_sweep_with_swarm_sizes_stays_one_panel(tmp_path, figures):
    cells = [(f"speed={v}", {"speed": v}, n) for v in (5, 20) for n in (5, 10)]
    db = _database(tmp_path / "r.sqlite", cells)
    code, _, err = run_cli("plot", db, "--metric", "items_delivered", "--sweep", "speed", "-o", tmp_path / "s.png")
    assert code == 0, err
    ax, = figures[0].axes
    assert [line.get_label() for line in ax.get_lines()] == ["5 robots", "10 robots"]


def test_the_experiment_modules_examples_run():
    """The docstring examples of endocrine/lab/experiment.py (axis names, scenario_with's messages)."""
    import doctest

    import endocrine.lab.experiment
    res = doctest.testmod(endocrine.lab.experiment)
    assert res.attempted >= 5 and res.failed == 0
