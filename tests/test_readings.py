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
    monkeypatch.setattr(R, "of_chapter", lambda ch: rs)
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
