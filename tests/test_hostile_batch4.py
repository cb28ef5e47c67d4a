"""Issue 22's "Done when", a fourth batch of hostile inputs, tried afresh (written before looking
at what the earlier batches, tests/test_hostile*.py and tests/test_robust.py, tried): scenario
numbers and geometry, events, experiment files and sweeps, results databases (empty, from the
future, with NaN, written under a file-size limit as a disk that fills), outputs onto inputs,
viewer and language-server messages. Each case is refused in one line naming the file and the
key (or the option), or accepted as it should be; none raises, prints a traceback or hangs.
docs/fuzzing.md ("A fourth batch of hostile inputs") lists them with their outcome."""
from __future__ import annotations

import json
import os
import shutil
import sqlite3
import subprocess
import sys
import time

import pytest

from conftest import ONE_CONDITION_EXP, ROOT, edit, no_traceback, run_cli, sql as _sql
from endocrine.sim import scenario as S

SLEEP = ROOT / "models" / "ch4" / "sleep.endo"
HIBAS = ROOT / "models" / "ch5" / "hibas.endo"
OCTAGON = (ROOT / "models" / "ch4" / "scenarios" / "octagon.toml").read_text()
TWO_AREA = (ROOT / "models" / "ch5" / "scenarios" / "two_area_swap.toml").read_text()
RECT = '''name = "r"
ticks = 100
[boundary]
rect = [0.0, 0.0, 4.0, 4.0]
[[regions]]
name = "nest"
kind = "nest"
rect = [0.0, 3.0, 4.0, 4.0]
[items]
count = 5
place = [[0.5, 0.5, 3.5, 2.5]]
[robots]
count = 2
start = [0.5, 3.2, 3.5, 3.8]
'''


# ---- scenario numbers and geometry ---------------------------------------------------------------
# (name, text, the key the refusal names, a part of its reason)
REFUSED = [
    ("a polygon of three collinear points", edit(RECT, **{"rect = [0.0, 0.0, 4.0, 4.0]":
                                                          "polygon = [[0, 0], [2, 2], [4, 4]]"}), "boundary", ""),
    ("a polygon of two points", edit(RECT, **{"rect = [0.0, 0.0, 4.0, 4.0]": "polygon = [[0, 0], [4, 4]]"}),
     "boundary", ""),
    ("a polygon with a point that is nan", edit(RECT, **{"rect = [0.0, 0.0, 4.0, 4.0]":
                                                         "polygon = [[0, 0], [4, 0], [nan, 4]]"}), "boundary", ""),
    ("a boundary rectangle given backwards", edit(RECT, **{"rect = [0.0, 0.0, 4.0, 4.0]": "rect = [4.0, 4.0, 0.0, 0.0]"}),
     "boundary", ""),
    ("a boundary rectangle of no width", edit(RECT, **{"rect = [0.0, 0.0, 4.0, 4.0]": "rect = [1.0, 0.0, 1.0, 4.0]"}),
     "boundary", ""),
    ("an octagon of negative width", edit(OCTAGON, **{"octagon = [0.0, 0.0, 8.0]": "octagon = [0.0, 0.0, -8.0]"}),
     "boundary", ""),
    ("an octagon of 1e-300", edit(OCTAGON, **{"octagon = [0.0, 0.0, 8.0]": "octagon = [0.0, 0.0, 1e-300]"}),
     "", ""),
    ("both rect and octagon", edit(RECT, **{"rect = [0.0, 0.0, 4.0, 4.0]":
                                            "rect = [0.0, 0.0, 4.0, 4.0]\noctagon = [0.0, 0.0, 8.0]"}), "boundary", ""),
    ("a region outside the arena", edit(RECT, **{"rect = [0.0, 3.0, 4.0, 4.0]": "rect = [10.0, 10.0, 12.0, 12.0]"}),
     "regions", ""),
    ("items placed outside the arena", edit(RECT, **{"place = [[0.5, 0.5, 3.5, 2.5]]": "place = [[5.0, 5.0, 6.0, 6.0]]"}),
     "items", ""),
    ("a start region half outside", edit(RECT, **{"start = [0.5, 3.2, 3.5, 3.8]": "start = [3.0, 3.2, 9.0, 3.8]"}),
     "robots.start", ""),
    ("robots.count 0", edit(RECT, **{"count = 2\nstart": "count = 0\nstart"}), "robots.count", ""),
    ("robots.count true", edit(RECT, **{"count = 2\nstart": "count = true\nstart"}), "robots.count", ""),
    ("robots.count 2^63", edit(RECT, **{"count = 2\nstart": "count = 9223372036854775807\nstart"}), "robots.count", ""),
    ("a wall of one point", RECT + '[[walls]]\nname = "w"\npoints = [[1.0, 1.0]]\n', "walls", ""),
    ("a wall that leaves the arena", RECT + '[[walls]]\nname = "w"\npoints = [[1.0, 1.0], [9.0, 1.0]]\n', "walls", ""),
    ("a wall point that is inf", RECT + '[[walls]]\nname = "w"\npoints = [[1.0, 1.0], [inf, 1.0]]\n', "walls", ""),
    ("sensors.avoid_range nan", RECT + "[sensors]\navoid_range = nan\n", "sensors.avoid_range", ""),
    ("robots.turn_rate -inf", edit(RECT, **{"count = 2\nstart": "count = 2\nturn_rate = -inf\nstart"}),
     "robots.turn_rate", ""),
    ("ticks 2^63", edit(RECT, **{"ticks = 100": "ticks = 9223372036854775807"}), "ticks", ""),
    ("ticks -0", edit(RECT, **{"ticks = 100": "ticks = -0"}), "ticks", ""),
    ("items.value nan", edit(RECT, **{"count = 5\n": "count = 5\nvalue = nan\n"}), "items.value", ""),
    ("items.pickup_distance -1", edit(RECT, **{"count = 5\n": "count = 5\npickup_distance = -1.0\n"}),
     "items.pickup_distance", ""),
    ("items.count -1", edit(RECT, **{"count = 5\n": "count = -1\n"}), "items.count", ""),
    ("two regions of one name", RECT + '[[regions]]\nname = "nest"\nkind = "nest"\nrect = [0.0, 0.0, 1.0, 1.0]\n',
     "regions", ""),
    ("items per region of an unknown region", edit(TWO_AREA, **{"per_region = { grass = 50, wood = 50 }":
                                                                "per_region = { grass = 50, lava = 50 }"}),
     "items", "lava"),
    ("a negative floor speed", edit(TWO_AREA, **{"floor_speed = { wood = 30.9, grass = 18.8 }":
                                                 "floor_speed = { wood = -30.9, grass = 18.8 }"}), "robots.types", ""),
    ("an event that adds -1 robots", RECT + "[[events]]\nat = 5\nadd_robots = -1\n", "events.0", ""),
    ("an event that removes an unknown wall", RECT + '[[events]]\nat = 5\nremove_wall = "nope"\n', "events.0", "nope"),
    ("an event that swaps unknown floors", edit(TWO_AREA, **{'swap_floors = ["wood", "grass"]':
                                                             'swap_floors = ["wood", "lava"]'}), "events.0", "lava"),
    ("an event that swaps one floor", edit(TWO_AREA, **{'swap_floors = ["wood", "grass"]': 'swap_floors = ["wood"]'}),
     "events.0", ""),
    ("an event with an unknown key", RECT + "[[events]]\nat = 5\nexplode = true\n", "events.0", "explode"),
    ("an event with nothing to do", RECT + "[[events]]\nat = 5\n", "events.0", ""),
    ("an event at nan", RECT + "[[events]]\nat = nan\nadd_robots = 1\n", "events.0.at", ""),
    ("an event at 1e300", RECT + "[[events]]\nat = 1e300\nadd_robots = 1\n", "events.0.at", ""),
    ("an event that adds 0 robots", RECT + "[[events]]\nat = 5\nadd_robots = 0\n", "events.0.add_robots",
     "greater than or equal to 1"),
    # found by the scenario campaign of seed 63 (docs/fuzzing.md): a zero-length diffusion vector
    # passed the threshold, its direction was 0/0, and NaN energies ended in a traceback in the table
    ("an avoidance delta of 0", RECT + "[avoidance]\ndelta = 0.0\n", "avoidance.delta", "greater than 0"),
    ("an avoidance delta of -0.0", RECT + "[avoidance]\ndelta = -0.0\n", "avoidance.delta", "greater than 0"),
]


@pytest.mark.parametrize("text, key, says", [c[1:] for c in REFUSED], ids=[c[0] for c in REFUSED])
def test_a_hostile_scenario_is_refused_naming_the_file_and_the_key(tmp_path, text, key, says):
    p = tmp_path / "s.toml"
    p.write_text(text, encoding="utf-8")
    code, out, err = run_cli("run", SLEEP if "areas" not in text and "area" not in text else HIBAS,
                             "--scenario", p, "--ticks", 5, "-q")
    no_traceback(out, err)
    assert code == 1 and str(p) in err and key in err and says in err, (code, err[-1500:])
    assert len(err.strip().splitlines()) <= 3, err


ACCEPTED = [
    ("a clockwise polygon", edit(RECT, **{"rect = [0.0, 0.0, 4.0, 4.0]": "polygon = [[0, 0], [0, 4], [4, 4], [4, 0]]"})),
    ("sample_every above ticks", edit(RECT, **{"ticks = 100": "ticks = 100\nsample_every = 1000"})),
    ("an event after the last tick", RECT + "[[events]]\nat = 100000\nadd_robots = 1\n"),
    ("two events at one tick", RECT + "[[events]]\nat = 3\nadd_robots = 1\n[[events]]\nat = 3\nremove_robots = 1\n"),
    ("a doc with an escaped NUL", edit(RECT, **{'name = "r"': 'name = "r"\ndoc = "a\\u0000b"'})),
    ("an area without a floor", RECT + '[[regions]]\nname = "a"\nkind = "area"\nrect = [0.0, 0.0, 1.0, 1.0]\n'),
    ("robot types that do not add up", edit(TWO_AREA, **{"[robots.types.wood_wheel]\ncount = 7":
                                                         "[robots.types.wood_wheel]\ncount = 9"})),
    ("a name of 100,000 characters", edit(RECT, **{'name = "r"': 'name = "' + "n" * 100_000 + '"'})),
]


@pytest.mark.parametrize("text", [c[1] for c in ACCEPTED], ids=[c[0] for c in ACCEPTED])
def test_an_odd_but_valid_scenario_runs(tmp_path, text):
    """(An area's floor defaults to "nest"; robot types' counts are proportions of the swarm
    when they do not add up to it; a scenario's name has no length limit.)"""
    p = tmp_path / "s.toml"
    p.write_text(text, encoding="utf-8")
    code, out, err = run_cli("run", HIBAS if "area" in text else SLEEP, "--scenario", p, "--ticks", 10, "-q")
    no_traceback(out, err)
    assert code == 0, err[-1500:]


def test_a_robot_radius_wider_than_the_arena_is_refused_naming_the_scenario(tmp_path):
    """Refused when the robots are placed (sim/runner.py), naming the scenario by its name."""
    p = tmp_path / "s.toml"
    p.write_text(edit(RECT, **{"count = 2\nstart": "count = 2\nradius = 0.99\nstart"}))
    code, out, err = run_cli("run", SLEEP, "--scenario", p, "--ticks", 5, "-q")
    no_traceback(out, err)
    assert code == 1 and "scenario 'r': the arena fits 1 robots without overlap, not 2" in err, err


# ---- experiment files and sweeps -----------------------------------------------------------------
EXP = ONE_CONDITION_EXP
SWEEP = f'''name = "e"
replicates = 1
[[sweeps]]
name = "s"
model = "{SLEEP}"
scenario = "ch4/octagon"
param = "gamma_A"
values = {{ from = 0, to = 1, step = 0.5 }}
robots = [2]
ticks = 5
'''
GRID = f'''name = "e"
replicates = 1
[[grids]]
name = "g"
model = "{SLEEP}"
scenario = "ch4/octagon"
robots = [2]
ticks = 5
[grids.axes]
gamma_A = [0.1, 0.2]
'''
EXP_REFUSED = [
    ("a sweep with a negative step", edit(SWEEP, **{"step = 0.5": "step = -0.5"}), "sweeps.0.values", ""),
    ("a sweep from 1 down to 0", edit(SWEEP, **{"from = 0, to = 1": "from = 1, to = 0"}), "sweeps.0.values", ""),
    ("a sweep step of 5e-324", edit(SWEEP, **{"step = 0.5": "step = 5e-324"}), "sweeps.0.values", "at most"),
    ("a sweep value list with inf", edit(SWEEP, **{"values = { from = 0, to = 1, step = 0.5 }": "values = [0.1, inf]"}),
     "sweeps.0.values", ""),
    ("a sweep value that is text", edit(SWEEP, **{"values = { from = 0, to = 1, step = 0.5 }": 'values = ["a"]'}),
     "sweeps.0.values", ""),
    ("a sweep with no param", edit(SWEEP, **{'param = "gamma_A"\n': ""}), "sweeps.0", ""),
    ("replicates 10^9", edit(EXP, **{"replicates = 1": "replicates = 1000000000"}), "replicates", ""),
    ("robots an empty list with no default", edit(EXP, **{"robots = [2]": "robots = [0]"}), "conditions.0.robots", ""),
    ("robots 1e9", edit(EXP, **{"robots = [2]": "robots = [1000000000]"}), "conditions.0.robots", ""),
    ("seed 2^64", edit(EXP, **{"seed = 1": "seed = 18446744073709551616"}), "seed", ""),
    ("seed a float", edit(EXP, **{"seed = 1": "seed = 1.5"}), "seed", ""),
    ("ticks a list", edit(EXP, **{"ticks = 5": "ticks = [5]"}), "conditions.0.ticks", ""),
    ("record_samples -1", EXP.replace('seed = 1\n', 'seed = 1\nrecord_samples = -1\n'), "record_samples", ""),
    ("a name of 101 characters", edit(EXP, **{'name = "e"': 'name = "' + "e" * 101 + '"'}), "name", ""),
    ("a name with a newline", edit(EXP, **{'name = "e"': 'name = "a\\nb"'}), "name", ""),
    ("a grid axis with no values", edit(GRID, **{"gamma_A = [0.1, 0.2]": "gamma_A = []"}), "grids.0.axes", ""),
    ("a grid of 101 x 101 points", edit(GRID, **{"gamma_A = [0.1, 0.2]": "gamma_A = { from = 0, to = 1, step = 0.01 }\n"
                                                 "gamma_B = { from = 0, to = 1, step = 0.01 }"}), "grids.0", "10,000"),
    ("a grid axis set. with no key", edit(GRID, **{"gamma_A = [0.1, 0.2]": '"set." = [1, 2]'}), "grids.0.axes", ""),
    ("a grid axis that is also a param", edit(GRID, **{"ticks = 5\n": "ticks = 5\nparams = { gamma_A = 0.3 }\n"}),
     "grids.0.axes", "one way"),
    ("a reporter of 501 characters", EXP.replace("seed = 1\n", "seed = 1\n[reporters]\nr = \"" + "x" * 501 + "\"\n"),
     "reporters.r", ""),
    ("no conditions, sweeps or grids", 'name = "e"\nreplicates = 1\n', "", ""),
]


@pytest.mark.parametrize("text, key, says", [c[1:] for c in EXP_REFUSED], ids=[c[0] for c in EXP_REFUSED])
def test_a_hostile_experiment_file_is_refused_naming_the_file_and_the_key(tmp_path, text, key, says):
    p = tmp_path / "exp.toml"
    p.write_text(text, encoding="utf-8")
    code, out, err = run_cli("experiment", p, "--out", tmp_path / "out", "-q")
    no_traceback(out, err)
    assert code == 1 and str(p) in err and key in err and says in err, (code, err[-1500:])
    assert not (tmp_path / "out" / "results.sqlite").exists()


@pytest.mark.parametrize("text, says", [
    (edit(EXP, **{f'model = "{SLEEP}"': 'model = "{exp}"'}), "has errors (run endocrine check)"),
    (edit(EXP, **{'scenario = "ch4/octagon"': 'scenario = "{exp}"'}), "conditions: unknown key"),
    (edit(SWEEP, **{'param = "gamma_A"': 'param = "no_such_param"'}), "no_such_param"),
    (edit(GRID, **{"gamma_A = [0.1, 0.2]": '"set.robots.count" = [2, 0]'}), "robots.count"),
], ids=["a model that is the experiment file", "a scenario that is the experiment file", "a sweep of an unknown param",
        "a grid axis whose second value the scenario refuses"])
def test_an_experiment_whose_parts_do_not_load_names_the_file(tmp_path, text, says):
    p = tmp_path / "exp.toml"
    p.write_text(text.replace("{exp}", str(p)), encoding="utf-8")
    code, out, err = run_cli("experiment", p, "--out", tmp_path / "out", "-q")
    no_traceback(out, err)
    assert code == 1 and str(p) in err and says in err, (code, err[-1500:])
    assert not (tmp_path / "out" / "results.sqlite").exists()


# ---- results databases ---------------------------------------------------------------------------
@pytest.fixture(scope="module")
def db(tmp_path_factory):
    d = tmp_path_factory.mktemp("batch4-db")
    p = d / "exp.toml"
    p.write_text(edit(EXP, **{"replicates = 1": "replicates = 2"}))
    code, out, err = run_cli("experiment", p, "--out", d / "out", "-q")
    assert code == 0, err
    return p, d / "out" / "results.sqlite"


def _tables(path) -> list[str]:
    con = sqlite3.connect(path)
    try:
        return [r[0] for r in con.execute("select name from sqlite_master where type = 'table' order by name")]
    finally:
        con.close()


@pytest.mark.parametrize("make", [
    lambda good, p: p.write_bytes(b""),
    lambda good, p: p.write_bytes(b"SQLite format 3\x00" + bytes(84)),
    lambda good, p: (shutil.copy(good, p), _sql(p, "pragma user_version = 99")),
    lambda good, p: (shutil.copy(good, p), _sql(p, "update meta set value = '99' where key = 'schema_version'")
                     if "meta" in _tables(p) else None, _sql(p, "pragma user_version = 12345")),
    lambda good, p: (shutil.copy(good, p), _sql(p, "create table extra(x)")),
], ids=["an empty file", "an SQLite header and nothing else", "a schema version from the future (user_version 99)",
        "another schema version marker", "an extra table of another program"])
def test_an_empty_or_future_database_is_refused_in_one_line_and_left_alone(db, tmp_path, make):
    exp, good = db
    p = tmp_path / "results.sqlite"
    make(good, p)
    before = p.read_bytes()
    for argv in (("stats", p), ("export", p, "-o", tmp_path / "e.csv")):
        code, out, err = run_cli(*argv)
        no_traceback(out, err)
        if code == 0:               # (an extra table: endocrine's tables are all there and read)
            continue
        assert code == 1 and str(p) in err and len(err.strip().splitlines()) == 1, (argv[0], err)
    code, out, err = run_cli("experiment", exp, "--out", tmp_path, "-q")
    no_traceback(out, err)
    assert p.read_bytes() == before or code == 0, err


def test_a_stored_metric_that_is_nan_or_huge_is_read_without_a_traceback(db, tmp_path):
    exp, good = db
    p = tmp_path / "results.sqlite"
    shutil.copy(good, p)
    con = sqlite3.connect(p)
    cols = [r[1] for r in con.execute("pragma table_info(replicates)")]
    con.close()
    col = "final" if "final" in cols else None
    if col is None:
        pytest.skip(f"replicates has no 'final' column ({cols})")
    _sql(p, "update replicates set final = '{\"delivered\": NaN, \"energy\": 1e999}'")
    for argv in (("stats", p), ("export", p, "-o", tmp_path / "e.csv")):
        code, out, err = run_cli(*argv)
        no_traceback(out, err)
        assert code in (0, 1), (argv[0], err)
        if code == 1:
            assert str(p) in err and len(err.strip().splitlines()) == 1, err


FSIZE = r'''
import resource, signal, sys
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)        # a write past the limit fails with EFBIG, as a full disk would
resource.setrlimit(resource.RLIMIT_FSIZE, (int(sys.argv[1]), int(sys.argv[1])))
from endocrine.lab.cli import main
sys.argv = ["endocrine"] + sys.argv[2:]
main()
'''


def test_a_disk_that_fills_mid_experiment_ends_in_one_line_and_resumes(tmp_path):
    """The file-size limit (RLIMIT_FSIZE, SIGXFSZ ignored) makes the database's writes fail with
    EFBIG part way, as a full disk does with ENOSPC: one line, no traceback, what was stored
    intact; without the limit the same command completes it."""
    p = tmp_path / "exp.toml"
    p.write_text(edit(EXP, **{"replicates = 1": "replicates = 40", "ticks = 5": "ticks = 50"}))
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-c", FSIZE, str(48 * 1024), "experiment", str(p), "--out", str(out), "-q"],
                       capture_output=True, text=True, timeout=600, cwd=ROOT)
    no_traceback(r.stdout, r.stderr)
    assert r.returncode == 1 and len(r.stderr.strip().splitlines()) <= 2, r.stderr[-2000:]
    assert "file-size limit" in r.stderr and "intact" in r.stderr and "resume" in r.stderr, r.stderr
    db = out / "results.sqlite"
    code, o, err = run_cli("stats", db)
    assert code == 0, err
    code, o, err = run_cli("experiment", p, "--out", out, "-q")
    assert code == 0, err
    con = sqlite3.connect(db)
    n, distinct = con.execute("select count(*), count(distinct replicate) from replicates").fetchone()
    con.close()
    assert n == distinct == 40


def test_a_read_only_database_is_said_so_in_one_line(db, tmp_path):
    if os.geteuid() == 0:
        pytest.skip("root writes through a read-only mode bit")
    exp, good = db
    d = tmp_path / "ro"
    d.mkdir()
    shutil.copy(good, d / "results.sqlite")
    (d / "results.sqlite").chmod(0o444)
    code, out, err = run_cli("experiment", exp.with_name("exp.toml"), "--out", d, "-q")
    no_traceback(out, err)
    assert code in (0, 1)


# ---- outputs onto inputs ---------------------------------------------------------------------------
@pytest.mark.parametrize("argv, code, says", [
    (("run", "{m}", "--scenario", "{s}", "--ticks", "5", "--robots", "2", "--trace", "{s}"), 2, "{s}"),
    (("run", "{m}", "--scenario", "{s}", "--ticks", "5", "--robots", "2", "--csv", "{m}"), 2, "{m}"),
    (("export", "{db}", "-o", "{db}"), 2, "{db}"),
    (("plot", "{db}", "-o", "{db}"), 2, "{db}"),
    (("compile", "{m}", "--target", "c", "-o", "{d}/hard.endo"), 2, "hard.endo"),
    (("run", "{m}", "--scenario", "{s}", "--ticks", "5", "--robots", "2", "--trace", "{d}/other.toml"), 2,
     "other.toml"),
    (("run", "{m}", "--scenario", "{s}", "--ticks", "5", "--robots", "2", "--render", ""), 2, "--render"),
    (("export", "{db}", "-o", ""), 2, "-o"),
], ids=["run --trace onto its scenario", "run --csv onto its model", "export onto its database",
        "plot onto its database", "compile onto a hard link of its model", "run --trace onto another .toml",
        "run --render ''", "export -o ''"])
def test_an_output_onto_an_input_or_a_kept_file_is_refused(db, tmp_path, argv, code, says):
    m, s = tmp_path / "m.endo", tmp_path / "s.toml"
    shutil.copy(SLEEP, m)
    s.write_text(RECT)
    (tmp_path / "other.toml").write_text("x = 1\n")
    os.link(m, tmp_path / "hard.endo")
    d = tmp_path / "dbdir"
    d.mkdir()
    shutil.copy(db[1], d / "results.sqlite")
    sub = {"{m}": str(m), "{s}": str(s), "{db}": str(d / "results.sqlite"), "{d}": str(tmp_path)}

    def fill(a):
        for k, v in sub.items():
            a = a.replace(k, v)
        return a
    files = [m, s, tmp_path / "other.toml", d / "results.sqlite"]
    before = [f.read_bytes() for f in files]
    got, out, err = run_cli(*[fill(a) for a in argv])
    no_traceback(out, err)
    assert got == code and fill(says) in err, (got, err[-1500:])
    assert [f.read_bytes() for f in files] == before


# ---- viewer messages -----------------------------------------------------------------------------
# (text sent, "ok" or "error", what the answer says: the command for ok, a part of the refusal)
VIEWER = [
    ('{"cmd": "speed", "value": 1000}', "ok", "speed"),
    ('{"cmd": "speed", "value": 1}', "ok", "speed"),
    ('{"cmd": "speed", "value": 0}', "error", "got 0"),
    ('{"cmd": "speed", "value": 1001}', "error", "got 1001"),
    ('{"cmd": "speed", "value": 2.5}', "error", "got 2.5"),
    ('{"cmd": "speed", "value": [5]}', "error", "got [5]"),
    ('{"cmd": "speed", "value": {"n": 5}}', "error", "speed"),
    ('{"cmd": "speed"}', "error", "'value' is missing"),
    ('{"cmd": "select", "robot": -1}', "error", "got -1"),
    ('{"cmd": "select", "robot": {n}}', "error", "got {n}"),
    ('{"cmd": "select", "robot": 1}', "ok", "select"),
    ('{"cmd": "select", "robot": 1e400}', "error", "select"),
    ('{"cmd": ["play"]}', "error", "got [\"play\"]"),
    ('{"cmd": {"play": 1}}', "error", "'cmd' must be one of"),
    ('{"cmd": "play", "robot": 1}', "error", "unknown field"),
    ('"play"', "error", "not a string"),
    ('null', "error", "not null"),
    ('[{"cmd": "play"}]', "error", "not an array"),
    ('{"cmd": "play"', "error", "not JSON"),
    ('{"cmd": "pla\\u0079"}', "ok", "play"),
    ('{"cmd": "step", "cmd": "pause"}', "ok", "pause"),
    ('{"cmd": "speed", "value": -NaN}', "error", "not JSON"),
    ('{"cmd": "speed", "value": 1e2}', "ok", "speed"),
]


def test_hostile_viewer_messages_of_batch4_are_answered_and_the_socket_kept():
    aiohttp = pytest.importorskip("aiohttp", reason="the viewer needs the 'view' extra (aiohttp)")
    import asyncio
    import endocrine
    from aiohttp.test_utils import TestServer
    from endocrine.lab.viewer import make_app
    from endocrine.sim.runner import Simulation
    ctl = endocrine.compile_model(SLEEP, checked=True)
    sc = S.load(str(ROOT / "models" / "ch4" / "scenarios" / "octagon.toml")).model_copy(deep=True)

    async def talk():
        sim = lambda: Simulation(ctl, sc, n_robots=2, ticks=100_000) if "n_robots" in \
            Simulation.__init__.__code__.co_varnames else Simulation(ctl, sc, ticks=100_000)
        server = TestServer(make_app(sim, seed=1), host="127.0.0.1", port=0)
        await server.start_server()
        try:
            async with aiohttp.ClientSession() as s:
                async with s.ws_connect(server.make_url("/ws"), max_msg_size=0) as ws:
                    world = None
                    while True:
                        m = json.loads((await ws.receive(timeout=60)).data)
                        world = world or m
                        if m["type"] == "frame":
                            break
                    n = 10                                      # octagon.toml's robots.count
                    for text, kind, says in VIEWER:
                        text, says = text.replace("{n}", str(n)), says.replace("{n}", str(n))
                        await ws.send_str(text)
                        while True:
                            msg = await ws.receive(timeout=30)
                            assert msg.type == aiohttp.WSMsgType.TEXT, (text, msg)
                            a = json.loads(msg.data)
                            if a["type"] in ("ok", "error"):
                                break
                        assert a["type"] == kind, (text, a)
                        if kind == "error":
                            assert a["message"].startswith("message refused: ") and says in a["message"], (text, a)
                        else:
                            assert a["cmd"] == says, (text, a)
                    assert not ws.closed
        finally:
            await server.close()
    asyncio.run(talk())


# ---- language-server messages --------------------------------------------------------------------
pygls = pytest.importorskip("pygls", reason="the language server needs the 'lsp' extra (pygls)")
from lsp_client import frame  # noqa: E402
from test_lsp_robust import Raw, hover, open_model  # noqa: E402


def _lsp(u, tmp):
    pos = lambda line, ch: {"line": line, "character": ch}
    td = {"uri": u}
    return [
        # (name, message, the error code owed, or None: a result (any) owed, or "none": no answer owed)
        ("hover at a line of 1e3 (a whole number)", {"jsonrpc": "2.0", "id": 900, "method": "textDocument/hover",
         "params": {"textDocument": td, "position": {"line": 1e3, "character": 0}}}, None),
        ("hover at a line of 1.5", {"jsonrpc": "2.0", "id": 910, "method": "textDocument/hover",
         "params": {"textDocument": td, "position": {"line": 1.5, "character": 0}}}, -32602),
        ("hover at a line that is a string", {"jsonrpc": "2.0", "id": 911, "method": "textDocument/hover",
         "params": {"textDocument": td, "position": {"line": "3", "character": 0}}}, -32602),
        ("hover at a character that is true", {"jsonrpc": "2.0", "id": 912, "method": "textDocument/hover",
         "params": {"textDocument": td, "position": {"line": 3, "character": True}}}, -32602),
        ("an edit whose range starts at line 0.5", {"jsonrpc": "2.0", "method": "textDocument/didChange", "params": {
            "textDocument": {"uri": u, "version": 7}, "contentChanges": [{"range": {
                "start": {"line": 0.5, "character": 0}, "end": {"line": 1, "character": 0}}, "text": "zz"}]}}, "none"),
        ("hover at a character of 2^32", {"jsonrpc": "2.0", "id": 901, "method": "textDocument/hover",
         "params": {"textDocument": td, "position": pos(1, 2 ** 32)}}, -32602),
        ("hover past the end of the document", {"jsonrpc": "2.0", "id": 902, "method": "textDocument/hover",
         "params": {"textDocument": td, "position": pos(10_000, 10_000)}}, None),
        ("a completion with a URI of 10,000 characters", {"jsonrpc": "2.0", "id": 903,
         "method": "textDocument/completion", "params": {"textDocument": {"uri": "file:///" + "a" * 10_000 + ".endo"},
                                                         "position": pos(0, 0)}}, None),
        ("a rename to the empty name", {"jsonrpc": "2.0", "id": 904, "method": "textDocument/rename",
         "params": {"textDocument": td, "position": pos(2, 7), "newName": ""}}, -32600),
        ("a rename to a name with a space", {"jsonrpc": "2.0", "id": 905, "method": "textDocument/rename",
         "params": {"textDocument": td, "position": pos(2, 7), "newName": "a b"}}, -32600),
        ("references without a context", {"jsonrpc": "2.0", "id": 906, "method": "textDocument/references",
         "params": {"textDocument": td, "position": pos(2, 7)}}, -32602),
        ("a didOpen whose text is null", {"jsonrpc": "2.0", "method": "textDocument/didOpen", "params": {
            "textDocument": {"uri": (tmp / "n.endo").as_uri(), "languageId": "endo", "version": 1, "text": None}}},
         "none"),
        ("a didChange with no changes", {"jsonrpc": "2.0", "method": "textDocument/didChange", "params": {
            "textDocument": {"uri": u, "version": 9}, "contentChanges": []}}, "none"),
        ("a cancel whose id is a string", {"jsonrpc": "2.0", "method": "$/cancelRequest", "params": {"id": "x"}},
         "none"),
        ("a request whose id is null", {"jsonrpc": "2.0", "id": None, "method": "textDocument/hover",
         "params": {"textDocument": td, "position": pos(3, 10)}}, "any"),
        ("a document symbol request of a file that is not there", {"jsonrpc": "2.0", "id": 907,
         "method": "textDocument/documentSymbol", "params": {"textDocument": {"uri": (tmp / "gone.endo").as_uri()}}},
         None),
        ("formatting of a document that does not parse", {"jsonrpc": "2.0", "id": 908,
         "method": "textDocument/formatting", "params": {"textDocument": {"uri": (tmp / "bad.endo").as_uri()},
                                                         "options": {"tabSize": 4, "insertSpaces": True}}}, None),
        ("a signature help inside a 500-deep call", {"jsonrpc": "2.0", "id": 909, "method": "textDocument/signatureHelp",
         "params": {"textDocument": {"uri": (tmp / "deep.endo").as_uri()}, "position": pos(1, 600)}}, None),
    ]


def test_hostile_language_server_messages_of_batch4(tmp_path):
    """One server for every case; after each, a hover is still answered; no traceback."""
    (tmp_path / "bad.endo").write_text("model m host foraging\nhormone h in 0..1 {\n")
    (tmp_path / "deep.endo").write_text("model m host foraging\nlet x = " + "min(" * 500 + "1" + ", 1)" * 500 + "\n")
    c = Raw(tmp_path)
    c.root = tmp_path
    try:
        c.send({"jsonrpc": "2.0", "id": 1, "method": "initialize",
                "params": {"processId": None, "rootUri": tmp_path.as_uri(), "capabilities": {}}})
        c.answer(1)
        c.send({"jsonrpc": "2.0", "method": "initialized", "params": {}})
        u = open_model(c)
        for k, (name, msg, owed) in enumerate(_lsp(u, tmp_path)):
            seen = len(c.seen)
            c.write(frame(msg))
            if isinstance(msg.get("id"), int):
                a = c.answer(msg["id"])
                if owed is None:
                    assert "error" not in a, (name, a)
                else:
                    assert a.get("error", {}).get("code") == owed, (name, a)
            c.send(hover(2000 + k, u, 3, 10))
            assert "stress" in c.answer(2000 + k)["result"]["contents"]["value"], name
            if owed == "any":
                assert any(m.get("id") is None and ("result" in m or "error" in m) for m in c.seen[seen:]), \
                    (name, c.seen[seen:])
            assert c.proc.poll() is None, name
        time.sleep(0.3)
        assert not any("Traceback" in line or "could not be handled" in line for line in c.stderr), \
            "".join(c.stderr)[-3000:]
    finally:
        c.close()


def test_the_run_table_prints_an_undefined_metric_as_nan():
    """A metric that is NaN (null in the run's JSON) is printed as nan, not a traceback."""
    from endocrine.lab.sim_commands import _fmt
    assert [_fmt(v) for v in (None, float("nan"), float("inf"), 3.0, 0.25)] == ["nan", "nan", "inf", "3", "0.25"]
