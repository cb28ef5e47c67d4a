"""Issue 22: past the front end. Scenario and experiment files check every number (finite,
in range, bounded counts, simple polygons, places inside the arena) and name the file and the
key; results databases are endocrine's own or refused; outputs never replace a model, a
scenario or a database without --force; a full disk ends in one line and resumes."""
import json
import os
import shutil
import sqlite3
import subprocess
import sys
import textwrap

import pytest

from conftest import ROOT, run_cli
from endocrine.sim import experiment as X
from endocrine.sim import scenario as S

OCTAGON = (ROOT / "models" / "ch4" / "scenarios" / "octagon.toml").read_text()
SLEEP = ROOT / "models" / "ch4" / "sleep.endo"


def scenario_error(tmp_path, text, name="s.toml") -> str:
    p = tmp_path / name
    p.write_text(text)
    with pytest.raises(S.ScenarioError) as e:
        S.load(str(p))
    msg = str(e.value)
    assert str(p) in msg and "Traceback" not in msg
    assert "cannot convert" not in msg
    return msg


def octagon(**replace) -> str:
    text = OCTAGON
    for old, new in replace.items():
        assert old in text, old
        text = text.replace(old, new)
    return text


# ---- scenario files: every number ------------------------------------------------------------
@pytest.mark.parametrize("old, new, key, says", [
    ("octagon = [0.0, 0.0, 8.0]", "octagon = [0.0, 0.0, inf]", "boundary.octagon.2", "finite"),
    ("octagon = [0.0, 0.0, 8.0]", "octagon = [0.0, 0.0, nan]", "boundary.octagon.2", "finite"),
    ("octagon = [0.0, 0.0, 8.0]", "octagon = [0.0, 0.0, 0.0]", "boundary.octagon.2", "greater than 0"),
    ("count = 10 ", "count = nan ", "robots.count", "finite"),
    ("count = 10 ", "count = 100001 ", "robots.count", "100000"),
    ("radius = 0.085", "radius = -inf", "robots.radius", "finite"),
    ("forward = 8.0", "forward = nan", "energy.forward", "finite"),
    ("value = 2000.0", "value = inf", "items.value", "finite"),
    ("camera = 2.0", "camera = nan", "sensors.camera", "finite"),
    ("ticks = 15000", "ticks = 1e21", "ticks", "ticks"),
    ("ticks = 15000", "ticks = 100000000000000000000", "ticks", "10000000"),
    ("count = 100\n", "count = 10000001\n", "items.count", "1000000"),
    ("start = [-1.6, 2.15, 1.6, 3.85]", "start = [1.6, 2.15, -1.6, 3.85]", "robots.start", "x0 < x1"),
])
def test_a_bad_number_names_the_file_the_key_and_the_limit(tmp_path, old, new, key, says):
    msg = scenario_error(tmp_path, octagon(**{old: new}))
    assert f": {key}:" in msg and says in msg, msg


@pytest.mark.parametrize("wall, says", [
    ("[[0, 0], [nan, 1]]", "finite"),
    ("[[0, 0], [inf, 1]]", "finite"),
    ("[[0, 0], [1, -inf]]", "finite"),
    ("[[0, 0], [10, 1]]", "outside the arena"),
    ("[[0, 0], [0, 0]]", "same point"),
    ("[[0, 0], [1e300, 0]]", "less than or equal to 100000"),
])
def test_walls_need_finite_points_inside_the_arena(tmp_path, wall, says):
    msg = scenario_error(tmp_path, OCTAGON + f"\n[[walls]]\nname = \"w\"\npoints = {wall}\n")
    assert "walls.0" in msg and says in msg, msg
    line = int(msg.split(":")[1])
    assert (tmp_path / "s.toml").read_text().split("\n")[line - 1].startswith(("points", "[[walls]]"))


@pytest.mark.parametrize("polygon, says", [
    ("[[-4, -4], [4, 4], [4, -4], [-4, 4]]", "cross or touch"),                  # a bow tie
    ("[[0, 0], [4, 0], [4, 4], [2, -2], [0, 4]]", "cross or touch"),
    ("[[0, 0], [4, 0], [8, 0]]", "fold back"),                                   # a line
    ("[[0, 0], [4, 0], [4, 4], [4, 4], [0, 4]]", "repeats"),
    ("[[0, 0], [4, 0]]", "at least 3"),
    ("[[0, 0], [4, 0], [4, 4], [2, 0], [0, 4]]", "cross or touch"),              # a vertex on an edge
])
def test_a_self_intersecting_or_degenerate_arena_is_refused(tmp_path, polygon, says):
    msg = scenario_error(tmp_path, octagon(**{"octagon = [0.0, 0.0, 8.0]": f"polygon = {polygon}"}))
    assert "boundary" in msg and says in msg, msg


def test_a_simple_notched_polygon_is_accepted(tmp_path):
    p = tmp_path / "notch.toml"
    p.write_text(octagon(**{"octagon = [0.0, 0.0, 8.0]":
                            "polygon = [[-4, -4], [4, -4], [4, 4], [0.5, 4], [0, -1], [-0.5, 4], [-4, 4]]",
                            "start = [-1.6, 2.15, 1.6, 3.85]": "start = [-3.6, 2.15, -1.6, 3.85]"}))
    assert S.load(str(p)).boundary.polygon


@pytest.mark.parametrize("start, says", [
    ("[10.0, 10.0, 12.0, 12.0]", "none of it is"),
    ("[3.0, 2.0, 5.0, 3.0]", "% of it is"),
])
def test_robots_start_inside_the_arena(tmp_path, start, says):
    msg = scenario_error(tmp_path, octagon(**{"start = [-1.6, 2.15, 1.6, 3.85]": f"start = {start}"}))
    assert "robots.start" in msg and "not inside the arena" in msg and says in msg, msg


def test_items_and_regions_outside_the_arena_are_refused(tmp_path):
    msg = scenario_error(tmp_path, octagon(**{"place = [[-4.0, -4.0, 4.0, 2.0]]": "place = [[40, 40, 50, 50]]"}))
    assert "items.place.0" in msg and "outside the arena" in msg
    msg = scenario_error(tmp_path, octagon(**{"rect = [-4.0, 2.0, 4.0, 4.0]": "rect = [40, 2, 44, 4]"}))
    assert "regions.0.rect" in msg and "outside the arena" in msg
    msg = scenario_error(tmp_path, OCTAGON + "\n[[items.groups]]\ncount = 5\npolygon = [[40, 40], [50, 40], [45, 50]]\n")
    assert "items.groups.0.polygon" in msg and "outside the arena" in msg


def test_an_arena_larger_than_the_machine_holds_is_refused(tmp_path):
    msg = scenario_error(tmp_path, octagon(**{"octagon = [0.0, 0.0, 8.0]": "octagon = [0.0, 0.0, 90000.0]"}))
    assert "boundary" in msg and "100,000,000 cells" in msg


@pytest.mark.parametrize("events, says", [
    ("[[events]]\nat = 5\nadd_robots = 50000000\n", "less than or equal to 100000"),
    ("[[events]]\nat = 5\nadd_robots = 60000\n[[events]]\nat = 6\nadd_robots = 60000\n", "at most 100,000 robots"),
    ("[[events]]\nat = nan\nadd_robots = 5\n", "finite"),
    ("[[events]]\nat = 5\nadd_robots = nan\n", "finite"),
    ("[[events]]\nat = 1e21\nremove_robots = 5\n", "events.0.at"),
])
def test_events_are_bounded(tmp_path, events, says):
    msg = scenario_error(tmp_path, OCTAGON + "\n" + events)
    assert "events.0" in msg and says in msg, msg


def test_many_events_are_refused_with_the_limit(tmp_path):
    msg = scenario_error(tmp_path, OCTAGON + "\n" + "[[events]]\nat = 5\nremove_robots = 1\n" * (S.MAX_EVENTS + 1))
    assert "events" in msg and f"{S.MAX_EVENTS}" in msg


def test_a_run_with_robots_added_past_the_limit_is_refused(tmp_path):
    p = tmp_path / "grow.toml"
    p.write_text(OCTAGON + "\n[[events]]\nat = 5\nadd_robots = 99000\n")
    S.load(str(p))                                   # 10 + 99,000 robots: allowed
    code, out, err = run_cli("run", SLEEP, "--scenario", p, "--robots", "2000", "--ticks", "2")
    assert code == 1 and "at most 100,000" in err and "Traceback" not in err


def test_every_shipped_scenario_still_validates():
    for name, path in S.available().items():
        S.load(str(path))


# ---- experiment files --------------------------------------------------------------------------
EXP_HEAD = 'name = "e"\nreplicates = 2\nseed = 1\n'


def sweep(values: str) -> str:
    return EXP_HEAD + (f'[[sweeps]]\nname = "g"\nmodel = "{SLEEP}"\nscenario = "ch4/octagon"\n'
                       f'param = "gamma_A"\n{values}\n')


def condition(extra: str = "", head: str = EXP_HEAD) -> str:
    return head + f'[[conditions]]\nname = "c"\nmodel = "{SLEEP}"\nscenario = "ch4/octagon"\n{extra}\n'


def experiment_error(tmp_path, text) -> str:
    p = tmp_path / "exp.toml"
    p.write_text(text)
    with pytest.raises(X.ExperimentError) as e:
        X.load(p)
    msg = str(e.value)
    assert msg.startswith(str(p)) and "cannot convert" not in msg and "Traceback" not in msg
    return msg


@pytest.mark.parametrize("text, key, says", [
    (sweep("values = { from = 0, to = inf, step = 1 }"), "sweeps.0.values.to", "finite"),
    (sweep("values = { from = 0, to = 1e21, step = 1 }"), "sweeps.0.values", "at most 10,000"),
    (sweep("values = { from = 0, to = 1, step = 1e-300 }"), "sweeps.0.values", "at most 10,000"),
    (sweep("values = { from = nan, to = 1, step = 0.1 }"), "sweeps.0.values.from", "finite"),
    (sweep("values = { from = 0, to = 1, step = nan }"), "sweeps.0.values.step", "finite"),
    (sweep("values = { from = 0, to = 1, step = 0 }"), "sweeps.0.values.step", "greater than 0"),
    (sweep("values = { from = 5, to = 1, step = 1 }"), "sweeps.0.values", "below from"),
    (sweep("values = []"), "sweeps.0.values", "at least 1"),
    (sweep("values = [nan]"), "sweeps.0.values.0", "finite"),
    (sweep("values = [0.1, 0.1]"), "sweeps.0.values", "6 significant digits"),
    (sweep("values = [1.0000001, 1.0000002]"), "sweeps.0.values", "6 significant digits"),
    (condition(head=EXP_HEAD.replace("replicates = 2", "replicates = nan")), "replicates", "finite"),
    (condition(head=EXP_HEAD.replace("seed = 1", "seed = 100000000000000000000")), "seed", "9223372036854775807"),
    (condition("params = { gamma_A = nan }"), "conditions.0.params.gamma_A", "finite"),
    (condition('set = { "robots.count" = nan }'), "conditions.0.set.robots.count", "finite"),
    (condition("robots = [nan]"), "conditions.0.robots.0", "finite"),
    (condition("robots = [0]"), "conditions.0.robots.0", "greater than or equal to 1"),
    (condition("ticks = inf"), "conditions.0.ticks", "finite"),
    (condition(head=EXP_HEAD.replace('name = "e"', 'name = "../../elsewhere"')), "name", "folder name"),
    (EXP_HEAD.replace("replicates = 2", "replicates = 100000") + sweep("values = { from = 0, to = 99, step = 1 }")
     .split(EXP_HEAD)[1], "replicates", "at most 1,000,000"),
])
def test_experiment_numbers_name_the_file_and_key(tmp_path, text, key, says):
    msg = experiment_error(tmp_path, text)
    assert f": {key}:" in msg and says in msg, msg
    assert len(msg.splitlines()) == 1, msg       # one branch of a union, not every branch


def test_empty_sweep_is_a_clean_exit_1(tmp_path):
    p = tmp_path / "exp.toml"
    p.write_text(sweep("values = []"))
    code, out, err = run_cli("experiment", p, "--out", tmp_path / "out")
    assert code == 1 and "sweeps.0.values" in err and "at least 1" in err
    assert not (tmp_path / "out").exists()


def test_a_set_value_the_scenario_refuses_names_the_key(tmp_path):
    p = tmp_path / "exp.toml"
    p.write_text(condition('set = { "robots.count" = 50000000 }'))
    exp, base = X.load(p)
    problems = X.validate(exp, base)
    assert problems and "robots.count" in problems[0] and "100000" in problems[0], problems
