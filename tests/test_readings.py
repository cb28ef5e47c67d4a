"""Readings of the thesis' open points (models/CH/readings.toml, endocrine.lab.readings) and
`reproduce --readings`."""
from pathlib import Path

import pytest

import endocrine
from endocrine.lab import readings as R
from endocrine.lab.experiment import Condition, Experiment, Store, run_study
from endocrine.lab.reproduce import Study, analyse, run_readings
from conftest import ROOT

CHAPTERS = [p.parent.name for p in sorted((ROOT / "models").glob("ch*/readings.toml"))]


def test_there_are_readings_files():
    assert "ch3" in CHAPTERS


@pytest.mark.parametrize("ch", CHAPTERS)
def test_every_reading_changes_something_its_chapter_has(ch):
    """A reading naming a parameter no model of its chapter declares, or a scenario key no
    scenario has, would run as the default and look like a finding."""
    rs = R.of_chapter(ch)
    assert sum(r.default for r in rs) == 1
    params = set()
    for m in (ROOT / "models" / ch).glob("*.endo"):
        res = endocrine.check_file(m)
        assert res.ok, m
        params |= {p.name for p in res.model.params}
    scen = [R._scenario_data(f"{ch}/{p.stem}") for p in (ROOT / "models" / ch / "scenarios").glob("*.toml")]
    for r in rs:
        if r.default:
            continue
        assert r.params or r.set, f"{ch}: reading {r.name} changes nothing"
        for k in r.params:
            assert k in params, f"{ch}: reading {r.name}: no model declares '{k}'"
        for k in r.set:
            assert any(R._has_key(d, k) for d in scen), f"{ch}: reading {r.name}: no scenario has '{k}'"
        assert r.text.strip() and r.why.strip()
        for name in r.scenarios:
            assert (ROOT / "models" / name.split("/")[0] / "scenarios" / f"{name.split('/')[1]}.toml").is_file(), name


BASE = """
[[reading]]
name = "default"
default = true
about = "a"
text = "t"
why = "w"
"""


@pytest.mark.parametrize("body, needle", [
    ("", "exactly one reading must have default = true (found 0)"),
    (BASE + BASE.replace('"default"', '"other"'), "exactly one reading must have default = true (found 2)"),
    (BASE + '\n[[reading]]\nname = "x"\nabout = "a"\ntext = "t"\nwhy = "w"\nparams = { D = nan }\n', "finite"),
    (BASE + '\n[[reading]]\nname = "x"\nabout = "a"\ntext = "t"\nwhy = "w"\nparam = { D = 1 }\n', "reading.1.param"),
    (BASE.replace("about", "params = { D = 1 }\nabout"), "must change nothing"),
    ("[[reading]\n", "not valid TOML"),
])
def test_a_bad_readings_file_is_refused_with_its_path_and_key(tmp_path, body, needle):
    p = tmp_path / "readings.toml"
    p.write_text(body if body else 'reading = [{name = "a", about = "a", text = "t", why = "w"}]')
    with pytest.raises(R.ReadingsError) as e:
        R.load(p)
    assert str(p) in str(e.value) and needle in str(e.value)


def exp(**cond):
    return Experiment(name="e", replicates=2, seed=1, conditions=[
        Condition(name="s1", model=str(ROOT / "models/ch3/system1.endo"), scenario="ch3/obstacles", ticks=300, **cond),
        Condition(name="rnd", model=str(ROOT / "models/ch3/random_baseline.endo"), scenario="ch3/obstacles", ticks=300)])


def reading(**kw):
    return R.Reading(name="r", about="a", text="t", why="w", **kw)


def test_a_reading_goes_only_where_it_means_something():
    e = R.applied(exp(), reading(params={"diameter": 50.0, "nonexistent": 1.0}, set={"robots.speed": 20.0}))
    s1, rnd = e.conditions
    assert s1.params == {"diameter": 50.0} and rnd.params == {}       # the baseline has no diameter
    assert s1.set == {"robots.speed": 20.0} == rnd.set
    # the protocol's own value wins over the reading's
    assert R.applied(exp(params={"diameter": 17.0}), reading(params={"diameter": 50.0})) is None
    assert R.applied(exp(), reading(params={"nonexistent": 1.0}, set={"no.such": 1})) is None
    # a reading limited to other scenarios changes nothing here
    assert R.applied(exp(), reading(params={"diameter": 50.0}, scenarios=["ch3/maze"])) is None
    assert R.applied(exp(), reading(params={"diameter": 50.0}, scenarios=["ch3/obstacles"])) is not None


def test_readings_run_beside_the_default_and_fill_the_table(tmp_path, monkeypatch):
    st = Study("obst", "t", exp(), compare=[("s1", "rnd", "mapped_points", True)], readings=True)
    run_study(st.exp, Path("."), tmp_path, 1, db_name="obst.sqlite")
    cmps = []
    analyse(st, Store(tmp_path / "obst.sqlite"), tmp_path, cmps)
    rs = [R.Reading(name="default", default=True, about="a", text="t", why="w"),
          R.Reading(name="ties_literal", about="ties", text="t", why="w", params={"ties_stimulate": 0.0}),
          R.Reading(name="nothing_here", about="x", text="t", why="w", params={"nonexistent": 1.0})]
    # a fresh list of fresh objects at every call, as reading the file gives (the plan and the table
    # must match readings by name: by identity no reading ever ran)
    monkeypatch.setattr(R, "of_chapter", lambda ch: [r.model_copy() for r in rs])
    flags: list = []
    rt, secs, lines, dbs, res = run_readings("ch3", [st], cmps, tmp_path, 1, None, None, None, False, flags)
    assert rt > 0 and [d.name for d in dbs] == ["obst@ties_literal.sqlite"]
    text = "\n".join(lines)
    assert "| obst | s1 vs rnd | mapped_points | 10 | **default** |" in text
    assert "| obst | s1 vs rnd | mapped_points | 10 | ties_literal |" in text
    assert "| obst | s1 vs rnd | mapped_points | 10 | nothing_here | - | - | - | - | not run |" in text
    stored = Store(tmp_path / "readings" / "obst@ties_literal.sqlite").finals()
    assert {r["condition"] for r in stored} == {"s1", "rnd"} and len(stored) == 4
    # read literally, System 1's robots never steer: a different run from the default's
    default = [r for r in Store(tmp_path / "obst.sqlite").finals() if r["condition"] == "s1"]
    literal = [r for r in stored if r["condition"] == "s1"]
    assert sorted(r["energy"] for r in default) != sorted(r["energy"] for r in literal)
    # the baseline declares no ties_stimulate: under the reading it is the default's run
    assert sorted(r["energy"] for r in stored if r["condition"] == "rnd") == \
        sorted(r["energy"] for r in Store(tmp_path / "obst.sqlite").finals() if r["condition"] == "rnd")
    assert not flags


# ---- where the readings run: the readings file's [run] table ------------------------------------
def test_ch6_readings_run_at_the_declared_targets_and_the_full_sweep_stays_available():
    """Chapter 6's key studies sweep the item target 10..150; its readings run at the targets
    models/ch6/readings.toml's [run] table names, and at all fifteen with full_sweep."""
    from endocrine.lab.reproduce import READING_REPLICATES, chapter6, reading_plan
    studies = chapter6(False, None)[0]
    declared = R.run_at("ch6").points["set.demand.target_items"]
    plan = reading_plan("ch6", studies)
    assert plan and {st.name for st, _, _ in plan} == {"speed_square", "sleep_square", "combinations_two_terrain"}
    for st, r, e in plan:
        assert not r.default and e.replicates == min(st.exp.replicates, READING_REPLICATES)
        for sw in e.sweeps:
            assert sw.param == "set.demand.target_items" and sw.points() == [float(v) for v in declared]
    # the default reading's own run (the protocol) keeps every target
    assert all(sw.points() == list(range(10, 151, 10)) for st, _, _ in plan for sw in st.exp.sweeps)
    full = reading_plan("ch6", studies, full_sweep=True)
    assert [(st.name, r.name) for st, r, _ in full] == [(st.name, r.name) for st, r, _ in plan]
    assert all(sw.points() == list(range(10, 151, 10)) for _, _, e in full for sw in e.sweeps)


@pytest.mark.parametrize("run, needle", [
    ("[run]\npoints = {}\nwhy = 'w'\n", "run.points"),
    ("[run]\npoints = { 'set.demand.target_items' = [] }\nwhy = 'w'\n", "lists no point"),
    ("[run]\npoints = { 'set.demand.target_items' = [50] }\n", "run.why"),
    ("[run]\npoint = { 'x' = [1] }\nwhy = 'w'\n", "run.point"),
])
def test_a_bad_run_table_is_refused_with_its_path_and_key(tmp_path, run, needle):
    p = tmp_path / "readings.toml"
    p.write_text(BASE + "\n" + run)
    with pytest.raises(R.ReadingsError) as e:
        R.load(p)
    assert str(p) in str(e.value) and needle in str(e.value)


def sweep_exp():
    from endocrine.lab.experiment import Sweep
    return Experiment(name="sw", replicates=1, seed=2, sweeps=[
        Sweep(name=n, model=str(ROOT / f"models/ch6/{m}.endo"), scenario="ch6/square",
              param="set.demand.target_items", values=[10, 20, 30], ticks=150)
        for n, m in (("speed", "speed"), ("static", "static_speed"))])


def test_at_points_cuts_only_the_named_sweeps_and_refuses_an_empty_cut():
    e = sweep_exp()
    run = R.RunAt(points={"set.demand.target_items": [20, 150]}, why="w")
    cut = R.at_points(e, run, "f.toml")
    assert [sw.points() for sw in cut.sweeps] == [[20.0], [20.0]]
    assert [sw.points() for sw in e.sweeps] == [[10.0, 20.0, 30.0]] * 2          # the protocol untouched
    assert R.at_points(e, None) is e
    assert R.at_points(e, R.RunAt(points={"robots.count": [5]}, why="w")) is e    # no sweep over it
    with pytest.raises(R.ReadingsError) as err:
        R.at_points(e, R.RunAt(points={"set.demand.target_items": [40]}, why="w"), "models/ch6/readings.toml")
    msg = str(err.value)
    assert "models/ch6/readings.toml" in msg and "run.points.set.demand.target_items" in msg and \
        "--readings-full-sweep" in msg and "10, 20, 30" in msg


def test_readings_run_only_at_the_declared_points_unless_full_sweep(tmp_path, monkeypatch):
    """run_readings honours [run]: the reading's database holds only the declared point's
    replicates and the Readings table only its comparisons; full_sweep runs every point."""
    st = Study("spd", "t", sweep_exp(), compare=[(f"speed={k}", f"static={k}", "food_per_energy", True)
                                                 for k in (10, 20, 30)], readings=True)
    run_study(st.exp, Path("."), tmp_path, 1, db_name="spd.sqlite")
    cmps: list = []
    analyse(st, Store(tmp_path / "spd.sqlite"), tmp_path, cmps)
    rs = [R.Reading(name="default", default=True, about="a", text="t", why="w"),
          R.Reading(name="seconds", about="t units", text="t", why="w", set={"demand.time_unit": "s"})]
    monkeypatch.setattr(R, "of_chapter", lambda ch: rs)
    monkeypatch.setattr(R, "run_at", lambda ch: R.RunAt(points={"set.demand.target_items": [20]}, why="the why"))
    out = tmp_path / "at"
    rt, _, lines, dbs, res = run_readings("ch6", [st], cmps, out, 1, None, None, None, False, [])
    assert [d.name for d in dbs] == ["spd@seconds.sqlite"] and rt > 0
    stored = Store(out / "readings" / "spd@seconds.sqlite").finals()
    assert {r["condition"] for r in stored} == {"speed=20", "static=20"}
    text = "\n".join(lines)
    assert "set.demand.target_items = 20" in text and "the why" in text
    assert "| spd | speed=20 vs static=20 | food_per_energy | 20 | seconds |" in text
    assert "speed=10 vs static=10 | food_per_energy | 20 | seconds" not in text
    assert [(c["a"], c["b"]) for c in res["seconds"]] == [("speed=20", "static=20")]
    full = tmp_path / "full"
    _, _, lines, _, res = run_readings("ch6", [st], cmps, full, 1, None, None, None, False, [], full_sweep=True)
    stored = Store(full / "readings" / "spd@seconds.sqlite").finals()
    assert {r["condition"] for r in stored} == {f"{n}={k}" for n in ("speed", "static") for k in (10, 20, 30)}
    assert len(res["seconds"]) == 3 and "--readings-full-sweep" in "\n".join(lines)


def test_full_sweep_without_readings_is_a_usage_error(tmp_path):
    from conftest import run_cli
    code, out, err = run_cli("reproduce", "ch6", "--readings-full-sweep", "--report-only", "--out", tmp_path / "o")
    assert code == 2 and "--readings-full-sweep goes with --readings" in err


def test_a_run_table_naming_no_point_of_a_key_study_stops_reproduce_before_anything_runs(tmp_path, monkeypatch):
    from endocrine.lab.api import EndocrineError
    monkeypatch.setattr(R, "run_at", lambda ch: R.RunAt(points={"set.demand.target_items": [7]}, why="w"))
    with pytest.raises(EndocrineError) as e:
        endocrine.reproduce("ch6", out=tmp_path, quick=True, readings=True)
    assert "run.points.set.demand.target_items = [7]" in str(e.value) and "--readings-full-sweep" in str(e.value)
    assert not list(tmp_path.rglob("*.sqlite"))          # no study ran
