"""Issue 22: past the front end. Scenario and experiment files check every number (finite,
in range, bounded counts, simple polygons, places inside the arena) and name the file and the
key; results databases are endocrine's own or refused; outputs never replace a model, a
scenario or a database without --force; a full disk ends in one line and resumes."""
import json
import os
import shutil
import stat
import sqlite3
import subprocess
import sys
import textwrap

import pytest

from conftest import ROOT, run_cli
from endocrine.lab import experiment as X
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


# ---- results databases: endocrine's own or refused ---------------------------------------------
SMALL = """
name = "small"
replicates = {reps}
seed = 3
[[conditions]]
name = "hormone"
model = "{model}"
scenario = "ch4/octagon"
robots = [4]
ticks = 300
[[conditions]]
name = "other"
model = "{model}"
scenario = "ch4/octagon"
params = {{ gamma_A = 0.4 }}
robots = [4]
ticks = 300
"""


def small_experiment(folder, reps=3):
    folder.mkdir(parents=True, exist_ok=True)
    p = folder / "small.toml"
    p.write_text(SMALL.format(reps=reps, model=SLEEP))
    return p


def content(db):
    con = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
    try:
        reps = con.execute("SELECT job, condition, robots, params, replicate, seed, final FROM replicates "
                           "ORDER BY job").fetchall()
        samples = con.execute("SELECT job, sample, tick, metrics FROM samples ORDER BY job, sample").fetchall()
    finally:
        con.close()
    return reps, samples


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    """A real results database (2 conditions x 3 replicates) and its experiment file."""
    d = tmp_path_factory.mktemp("results")
    exp = small_experiment(d)
    code, out, err = run_cli("experiment", exp, "--out", d / "out", "-q")
    assert code == 0, err
    return exp, d / "out" / "results.sqlite"


def readers(db, tmp_path):
    """Every command that reads a results database, and its exit, stdout and stderr."""
    return {
        "stats": run_cli("stats", db),
        "stats --consistency": run_cli("stats", db, "--consistency"),
        "plot": run_cli("plot", db, "-o", tmp_path / "p.png"),
        "plot --over-time": run_cli("plot", db, "--over-time", "-o", tmp_path / "p.png"),
        "export": run_cli("export", db, "-o", tmp_path / "e.csv"),
        "export series": run_cli("export", db, "--table", "series", "-o", tmp_path / "s.csv"),
    }


def refused_by_every_reader(db, tmp_path, says):
    before = db.read_bytes()
    for what, (code, out, err) in readers(db, tmp_path).items():
        assert code == 1, (what, code, out, err)
        lines = [l for l in err.strip().splitlines() if l]
        assert len(lines) == 1 and "Traceback" not in err, (what, err)
        assert str(db) in lines[0] and says in lines[0], (what, lines[0])
    assert db.read_bytes() == before
    assert not (tmp_path / "p.png").exists() and not (tmp_path / "e.csv").exists()


def test_the_database_carries_endocrines_marker(results):
    _, db = results
    con = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
    assert con.execute("PRAGMA application_id").fetchone()[0] == X.APPLICATION_ID
    assert con.execute("PRAGMA user_version").fetchone()[0] == X.SCHEMA_VERSION
    con.close()
    assert not list(db.parent.glob(".results.sqlite.*"))     # the temporary file it was made as is gone


def test_readers_work_on_endocrines_database(results, tmp_path):
    _, db = results
    for what, (code, out, err) in readers(db, tmp_path).items():
        assert code == 0, (what, err)


def test_another_programs_sqlite_file_is_refused(tmp_path):
    db = tmp_path / "other.sqlite"
    con = sqlite3.connect(db)
    con.execute("CREATE TABLE contacts (name TEXT, phone TEXT)")
    con.execute("INSERT INTO contacts VALUES ('a', '1')")
    con.commit()
    con.close()
    refused_by_every_reader(db, tmp_path, "not a results database written by endocrine")


def test_right_table_names_with_other_columns_are_refused(tmp_path):
    db = tmp_path / "lookalike.sqlite"
    con = sqlite3.connect(db)
    con.executescript("CREATE TABLE meta (k TEXT, v TEXT); CREATE TABLE replicates (job TEXT, value REAL);"
                      "CREATE TABLE samples (job TEXT, t INTEGER); INSERT INTO replicates VALUES ('x', 1.0);")
    con.close()
    refused_by_every_reader(db, tmp_path, "table replicates has columns job, value")


def test_endocrines_marker_on_other_columns_is_refused(tmp_path):
    db = tmp_path / "forged.sqlite"
    con = sqlite3.connect(db)
    con.execute(f"PRAGMA application_id = {X.APPLICATION_ID}")
    con.executescript("CREATE TABLE meta (key TEXT, value TEXT); CREATE TABLE replicates (job TEXT);"
                      "CREATE TABLE samples (job TEXT);")
    con.close()
    refused_by_every_reader(db, tmp_path, "carries endocrine's marker but not its tables")


def test_a_newer_schema_is_refused(results, tmp_path):
    _, db = results
    newer = tmp_path / "newer.sqlite"
    shutil.copy(db, newer)
    con = sqlite3.connect(newer)
    con.execute(f"PRAGMA user_version = {X.SCHEMA_VERSION + 1}")
    con.close()
    refused_by_every_reader(newer, tmp_path, "written by a newer endocrine")


@pytest.mark.parametrize("content_bytes, says", [
    (b"", "empty file"),
    (b"not a database\n" * 50, "not an SQLite database"),
    (b"SQLite format 3\x00" + os.urandom(8000), "damaged"),
])
def test_empty_text_and_garbage_files_are_refused(tmp_path, content_bytes, says):
    db = tmp_path / "x.sqlite"
    db.write_bytes(content_bytes)
    refused_by_every_reader(db, tmp_path, says)


@pytest.mark.parametrize("first_page", [1, 2, -3])
def test_a_database_with_corrupt_pages_is_refused(results, tmp_path, first_page):
    """Real corruption: pages of endocrine's own database overwritten with random bytes (its
    header page kept: SQLite opens it and finds the damage)."""
    _, db = results
    bad = tmp_path / "corrupt.sqlite"
    data = bytearray(db.read_bytes())
    page = int.from_bytes(data[16:18], "big")
    pages = len(data) // page
    start = (first_page if first_page > 0 else pages + first_page) * page
    rng = __import__("random").Random(first_page)
    for k in range(start, min(len(data), start + 2 * page)):
        data[k] = rng.randrange(256)
    bad.write_bytes(bytes(data))
    refused_by_every_reader(bad, tmp_path, "damaged")


def _with_rows_changed(results, tmp_path, sql):
    _, db = results
    bad = tmp_path / "changed.sqlite"
    shutil.copy(db, bad)
    con = sqlite3.connect(bad)
    con.execute(sql)
    con.commit()
    con.close()
    return bad


@pytest.mark.parametrize("final, says", [
    ("[1, 2]", "holds list, not an object"),                       # was: AttributeError in export
    ("[" * 100_000 + "]" * 100_000, "nested too deeply"),          # was: RecursionError everywhere
    ('{"energy": "high"}', "holds str under 'energy', not a number"),
], ids=["a list", "nested 100,000 deep", "text for a number"])
def test_stored_metrics_that_endocrine_did_not_write_are_refused(results, tmp_path, final, says):
    """A database with endocrine's marker and tables, but a replicate's final metrics that are
    not a JSON object of numbers (the second batch of hostile inputs)."""
    bad = _with_rows_changed(results, tmp_path, f"UPDATE replicates SET final = '{final}'")
    refused_by_every_reader(bad, tmp_path, says)


def test_stored_samples_that_endocrine_did_not_write_are_refused(results, tmp_path):
    bad = _with_rows_changed(results, tmp_path, "UPDATE samples SET metrics = '[[[1]]]'")
    for argv in (["plot", bad, "--over-time", "-o", tmp_path / "p.png"],
                 ["export", bad, "--table", "series", "-o", tmp_path / "s.csv"]):
        code, out, err = run_cli(*argv)
        lines = [l for l in err.strip().splitlines() if l]
        assert code == 1 and len(lines) == 1 and "did not write" in err and "metrics column" in err, (argv, err)


def test_a_database_from_before_the_marker_is_still_read_and_then_marked(results, tmp_path):
    exp, db = results
    old = tmp_path / "out"
    old.mkdir()
    shutil.copy(db, old / "results.sqlite")
    con = sqlite3.connect(old / "results.sqlite")
    con.execute("PRAGMA application_id = 0")
    con.execute("PRAGMA user_version = 0")
    con.close()
    code, out, err = run_cli("stats", old / "results.sqlite")
    assert code == 0, err
    code, out, err = run_cli("experiment", exp, "--out", old, "-q")
    assert code == 0 and "0 replicates run, 6 already stored" in out, (out, err)
    con = sqlite3.connect(old / "results.sqlite")
    assert con.execute("PRAGMA application_id").fetchone()[0] == X.APPLICATION_ID
    con.close()


@pytest.mark.parametrize("kind", ["foreign", "lookalike", "text", "empty"])
def test_experiment_never_writes_into_a_file_it_did_not_create(results, tmp_path, kind):
    exp, _ = results
    out = tmp_path / "out"
    out.mkdir()
    db = out / "results.sqlite"
    if kind == "text":
        db.write_text("my notes\n")
    elif kind == "empty":
        db.write_bytes(b"")
    else:
        con = sqlite3.connect(db)
        con.executescript("CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);" if kind == "lookalike" else
                          "CREATE TABLE invoices (id INTEGER, total REAL); INSERT INTO invoices VALUES (1, 9.5);")
        con.close()
    before = db.read_bytes()
    code, out_text, err = run_cli("experiment", exp, "--out", out, "-q")
    assert code == 1, (out_text, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and str(db) in lines[0] and "refusing to use it" in lines[0], err
    assert db.read_bytes() == before
    assert sorted(p.name for p in out.iterdir()) == ["results.sqlite"]      # no tables, no lock, no WAL added


# ---- a full disk: one line, the stored rows intact, resumable -------------------------------------
def _limited(limit):
    import resource

    def set_limit():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return set_limit


def _assert_full_then_resumes(results, tmp_path, out, code, err):
    exp, db = results
    lines = [l for l in err.strip().splitlines() if l.startswith("Error")]
    assert code == 1 and len(lines) == 1 and "Traceback" not in err, err
    assert "stored so far are intact" in lines[0] and "run the same command again" in lines[0], lines[0]
    stored = out / "results.sqlite"
    con = sqlite3.connect(f"file:{stored}?mode=ro", uri=True)
    assert con.execute("PRAGMA quick_check").fetchone()[0] == "ok"
    kept = con.execute("SELECT count(*) FROM replicates").fetchone()[0]
    con.close()
    assert 0 < kept < 6, kept          # it stopped part way, with whole replicates stored
    return kept


def test_a_file_size_limit_ends_in_one_line_and_the_run_resumes(results, tmp_path):
    """RLIMIT_FSIZE (ulimit -f) in a subprocess: SQLite's writes fail for real (EFBIG)."""
    exp, db = results
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    r = subprocess.run([sys.executable, "-m", "endocrine", "experiment", str(exp), "--out", str(out), "-q"],
                       preexec_fn=_limited(40_000), capture_output=True, text=True, env=env, timeout=600)
    _assert_full_then_resumes(results, tmp_path, out, r.returncode, r.stderr)
    assert "file-size limit" in r.stderr
    code, text, err = run_cli("experiment", exp, "--out", out, "-q")
    assert code == 0, err
    assert content(out / "results.sqlite") == content(db)       # nothing lost, nothing twice


def _tmpfs(path, size):
    path.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)], capture_output=True)
    return r.returncode == 0


@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() != 0, reason="mounting a small tmpfs needs root")
def test_a_full_disk_ends_in_one_line_and_the_run_resumes(results, tmp_path):
    """A 100 KiB tmpfs: the disk really fills (ENOSPC) part way through the experiment."""
    exp, db = results
    mnt = tmp_path / "small-disk"
    if not _tmpfs(mnt, "100k"):
        pytest.skip("cannot mount a tmpfs here")
    try:
        out = mnt / "out"
        code, text, err = run_cli("experiment", exp, "--out", out, "-q")
        _assert_full_then_resumes(results, tmp_path, out, code, err)
        assert "the disk is full" in err
        code, text, err = run_cli("experiment", exp, "--out", out, "-q")      # still full: the same one line
        assert code == 1 and len(err.strip().splitlines()) == 1, err
        subprocess.run(["mount", "-o", "remount,size=20m", str(mnt)], check=True)
        code, text, err = run_cli("experiment", exp, "--out", out, "-q")
        assert code == 0, err
        assert content(out / "results.sqlite") == content(db)
    finally:
        if subprocess.run(["umount", str(mnt)], capture_output=True).returncode != 0:
            subprocess.run(["umount", "-l", str(mnt)], capture_output=True)
            pytest.fail("the small disk was still in use after the runs (a file left open)")


# ---- outputs: never an empty path, never a model, TOML or database file without --force ---------
EMPTY_OUTPUTS = [
    ["graph", SLEEP, "-o", ""],
    ["compile", SLEEP, "-o", ""],
    ["compile", SLEEP, "--target", "c", "-o", ""],
    ["schema", "-o", ""],
    ["schema", "-o", "  "],
    ["run", SLEEP, "--scenario", "ch4/octagon", "--ticks", "5", "--trace", ""],
    ["run", SLEEP, "--scenario", "ch4/octagon", "--ticks", "5", "--render", ""],
    ["run", SLEEP, "--scenario", "ch4/octagon", "--ticks", "5", "--csv", ""],
    ["tune", SLEEP, "--scenario", "ch4/octagon", "--param", "gamma_A=0..1", "-o", ""],
    ["plot", "{db}", "-o", ""],
    ["export", "{db}", "-o", ""],
    ["plot-trace", "{trace}", "-o", ""],
    ["experiment", "{exp}", "--out", ""],
    ["reproduce", "ch3", "--out", ""],
]


@pytest.mark.parametrize("argv", EMPTY_OUTPUTS, ids=lambda a: f"{a[0]}-{a[-2]}")
def test_an_empty_output_path_is_a_usage_error(results, tmp_path, argv):
    exp, db = results
    trace = tmp_path / "t.csv"
    trace.write_text("tick,robot,h,state\n0,0,1.0,s\n")
    argv = [str(a).format(db=db, trace=trace, exp=exp) if isinstance(a, str) else a for a in argv]
    code, out, err = run_cli(*argv)
    assert code == 2 and "empty path" in err and out == "", (argv, code, out, err)


def _precious_files(tmp_path, db):
    files = {"model": tmp_path / "other.endo", "toml": tmp_path / "other.toml",
             "database": tmp_path / "other.sqlite", "sqlite by its bytes": tmp_path / "looks.csv"}
    files["model"].write_text(SLEEP.read_text())
    files["toml"].write_text(OCTAGON)
    shutil.copy(db, files["database"])
    shutil.copy(db, files["sqlite by its bytes"])
    return files


OUTPUT_COMMANDS = {
    "graph": lambda out: ["graph", SLEEP, "--format", "dot", "-o", out],
    "compile": lambda out: ["compile", SLEEP, "-o", out],
    "compile c": lambda out: ["compile", SLEEP, "--target", "c", "-o", out],
    "schema": lambda out: ["schema", "-o", out],
    "run --trace": lambda out: ["run", SLEEP, "--scenario", "ch4/octagon", "--robots", "2", "--ticks", "5", "--trace", out],
    "run --csv": lambda out: ["run", SLEEP, "--scenario", "ch4/octagon", "--robots", "2", "--ticks", "5", "--csv", out],
    "run --render": lambda out: ["run", SLEEP, "--scenario", "ch4/octagon", "--robots", "2", "--ticks", "5",
                                 "--render", out],
    "export": lambda out: ["export", "{db}", "--format", "csv", "-o", out],
    "plot": lambda out: ["plot", "{db}", "-o", out],
}


@pytest.mark.parametrize("command", sorted(OUTPUT_COMMANDS))
def test_no_output_replaces_a_model_toml_or_database_without_force(results, tmp_path, command):
    exp, db = results
    for what, target in _precious_files(tmp_path, db).items():
        if command in ("run --render", "plot") and target.suffix not in (".png", ".svg", ".gif", ".pdf"):
            target = target.with_suffix(".png")          # the format is checked first: same rule, own suffix
            shutil.copy(db, target)
        before = target.read_bytes()
        argv = [str(a).format(db=db) for a in OUTPUT_COMMANDS[command](target)]
        code, out, err = run_cli(*argv)
        assert code == 2 and "refusing to replace it (--force replaces it)" in err, (command, what, err)
        assert target.read_bytes() == before
    # --force replaces a file that is not one of the command's inputs
    target = tmp_path / ("forced.png" if command in ("run --render", "plot") else "forced.toml")
    shutil.copy(db, target)
    code, out, err = run_cli(*[str(a).format(db=db) for a in OUTPUT_COMMANDS[command](target)], "--force")
    assert code == 0, (command, err)
    assert target.read_bytes() != db.read_bytes()


@pytest.mark.parametrize("option", ["--trace", "--csv"])
def test_run_never_overwrites_its_own_inputs_even_with_force(tmp_path, option):
    model = tmp_path / "m.endo"
    model.write_text(SLEEP.read_text())
    sc = tmp_path / "sc.toml"
    sc.write_text(OCTAGON)
    shipped = ROOT / "models" / "ch4" / "scenarios" / "octagon.toml"
    for scenario, target in ((sc, sc), (sc, model), ("ch4/octagon", shipped)):
        before = target.read_bytes()
        code, out, err = run_cli("run", model, "--scenario", scenario, "--robots", "2", "--ticks", "5", option, target,
                                 "--force")
        assert code == 2 and "is an input of this command" in err, (target, err)
        assert target.read_bytes() == before


def test_tune_output_does_not_replace_a_toml_file_without_force(tmp_path):
    best = tmp_path / "best.toml"
    best.write_text("[params]\ngamma_A = 0.5\n")
    code, out, err = run_cli("tune", SLEEP, "--scenario", "ch4/octagon", "--param", "gamma_A=0..1", "--population",
                             "2", "--generations", "0", "--trials", "1", "--ticks", "10", "--robots", "2", "-o", best)
    assert code == 2 and "refusing to replace it" in err
    assert best.read_text() == "[params]\ngamma_A = 0.5\n"


# ---- a real Dask cluster: a scheduler and two workers, processes of their own ---------------------
CLUSTER_EXP = """
name = "cluster"
replicates = {reps}
seed = 11
[[conditions]]
name = "hormone"
model = "{model}"
scenario = "ch4/octagon"
robots = [4]
ticks = {ticks}
[[sweeps]]
name = "gamma"
model = "{model}"
scenario = "ch4/octagon"
param = "gamma_A"
values = [0.1, 0.4]
robots = [4]
ticks = {ticks}
"""


class Cluster:
    """``dask scheduler`` and ``dask worker`` processes on 127.0.0.1 (ports chosen by the system,
    the address read from the scheduler file); workers without a nanny, so that killing one
    loses it for good."""

    def __init__(self, folder, workers=2):
        import time
        self.folder = folder
        self.env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
        dask = shutil.which("dask") or str(__import__("pathlib").Path(sys.executable).parent / "dask")
        self.file = folder / "scheduler.json"
        self.procs = []
        self.scheduler = subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", "0",
                                           "--no-dashboard", "--scheduler-file", str(self.file)],
                                          env=self.env, stdout=subprocess.DEVNULL, stderr=open(folder / "s.log", "w"))
        t0 = time.monotonic()
        while not self.file.exists() or not self.file.read_text().strip():
            assert self.scheduler.poll() is None, (folder / "s.log").read_text()
            assert time.monotonic() - t0 < 120, "the scheduler did not start"
            time.sleep(0.2)
        time.sleep(0.2)
        self.address = json.loads(self.file.read_text())["address"]
        assert self.address.startswith("tcp://127.0.0.1:")
        self.workers = [subprocess.Popen([dask, "worker", "--scheduler-file", str(self.file), "--host", "127.0.0.1",
                                          "--nthreads", "1", "--no-nanny", "--no-dashboard", "--name", f"w{k}"],
                                         env=self.env, stdout=subprocess.DEVNULL,
                                         stderr=open(folder / f"w{k}.log", "w")) for k in range(workers)]
        from distributed import Client
        with Client(self.address, timeout=120) as c:
            c.wait_for_workers(workers, timeout=180)

    def close(self):
        for p in self.workers + [self.scheduler]:
            if p.poll() is None:
                p.terminate()
        for p in self.workers + [self.scheduler]:
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


@pytest.fixture
def cluster(tmp_path):
    c = Cluster(tmp_path)
    yield c
    c.close()


@pytest.mark.slow
def test_a_real_cluster_gives_exactly_the_numbers_of_two_local_workers(tmp_path, cluster):
    exp = tmp_path / "exp.toml"
    exp.write_text(CLUSTER_EXP.format(reps=3, ticks=200, model=SLEEP))
    code, out, err = run_cli("experiment", exp, "--out", tmp_path / "local", "--workers", "2", "-q")
    assert code == 0, err
    code, out, err = run_cli("experiment", exp, "--out", tmp_path / "dask", "--scheduler", cluster.address, "-q")
    assert code == 0 and "9 replicates run" in out, (out, err)
    local, dask = content(tmp_path / "local" / "results.sqlite"), content(tmp_path / "dask" / "results.sqlite")
    assert len(local[0]) == 9 and len(local[1]) > 9
    assert dask == local


@pytest.mark.slow
def test_killing_a_worker_mid_experiment_loses_and_duplicates_nothing(tmp_path, cluster):
    import signal
    import time
    exp = tmp_path / "exp.toml"
    exp.write_text(CLUSTER_EXP.format(reps=8, ticks=1500, model=SLEEP))
    db = tmp_path / "dask" / "results.sqlite"
    run = subprocess.Popen([sys.executable, "-m", "endocrine", "experiment", str(exp), "--out", str(tmp_path / "dask"),
                            "--scheduler", cluster.address, "-q"], env=cluster.env, stdout=subprocess.PIPE,
                           stderr=subprocess.PIPE, text=True)
    from distributed import Client
    stored, busy = 0, []
    t0 = time.monotonic()
    with Client(cluster.address, timeout=60) as watch:
        names = {w["name"]: a for a, w in watch.scheduler_info()["workers"].items()}
        # some replicates stored, and the worker to be killed in the middle of a batch: kill it
        while stored < 2 or not busy:
            assert run.poll() is None, run.communicate()
            assert time.monotonic() - t0 < 600, "no replicate was stored"
            time.sleep(0.2)
            busy = watch.processing(workers=[names["w0"]]).get(names["w0"], [])
            if db.exists():
                try:
                    con = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
                    stored = con.execute("SELECT count(*) FROM replicates").fetchone()[0]
                    con.close()
                except sqlite3.Error:
                    pass
        victim = cluster.workers[0]
        victim.send_signal(signal.SIGKILL)
        victim.wait(timeout=30)
    out, err = run.communicate(timeout=900)
    assert run.returncode == 0, (out, err)
    assert stored < 24, "the experiment had finished before the worker was killed"
    code, text, err2 = run_cli("experiment", exp, "--out", tmp_path / "local", "--workers", "2", "-q")
    assert code == 0, err2
    got, want = content(db), content(tmp_path / "local" / "results.sqlite")
    assert len(got[0]) == 24 and len({r[0] for r in got[0]}) == 24          # every replicate, once
    assert got == want                                                      # and the same numbers


# ---- found by a fresh batch of hostile inputs (issue 22's last step) --------------------------------
def test_every_value_of_a_scenario_key_sweep_is_validated_before_anything_runs(tmp_path):
    """Only the first value used to be checked: the second made a scenario with 10^6 robots in
    the middle of the run, and a traceback."""
    p = tmp_path / "exp.toml"
    p.write_text(EXP_HEAD + f'[[sweeps]]\nname = "n"\nmodel = "{SLEEP}"\nscenario = "ch4/octagon"\n'
                 'param = "set.robots.count"\nvalues = [2, 1000000]\nticks = 3\n')
    code, out, err = run_cli("experiment", p, "--out", tmp_path / "out")
    assert code == 1 and "n=1e+06" in err and "robots.count" in err and "100000" in err, err
    assert "Traceback" not in err and not (tmp_path / "out" / "results.sqlite").exists()


@pytest.mark.parametrize("kind", ["scenario", "experiment", "params"])
def test_toml_nested_thousands_deep_is_refused_in_one_line(tmp_path, kind):
    """Python's TOML reader recurses: [[[[...]]]] 5,000 deep raised RecursionError."""
    p = tmp_path / "deep.toml"
    p.write_text("a = " + "[" * 5000 + "]" * 5000 + "\n")
    if kind == "scenario":
        code, out, err = run_cli("run", SLEEP, "--scenario", p, "--ticks", "5")
    elif kind == "experiment":
        code, out, err = run_cli("experiment", p, "--out", tmp_path / "out")
    else:
        code, out, err = run_cli("run", SLEEP, "--scenario", "ch4/octagon", "--ticks", "5", "--params-file", p)
    assert code == 1 and "nested too deeply" in err and str(p) in err and "Traceback" not in err, err


@pytest.mark.parametrize("old, new, key, says", [
    ("count = 10 ", "count = true ", "robots.count", "true or false"),
    ("count = 10 ", 'count = "10" ', "robots.count", "text"),
    ("start = [-1.6, 2.15, 1.6, 3.85]", "start = [true, 2.15, 1.6, 3.85]", "robots.start.0", "true or false"),
    ("respawn = false", 'respawn = "yes"', "items.respawn", "text"),
])
def test_a_number_is_a_number_not_true_or_text(tmp_path, old, new, key, says):
    text = OCTAGON if old in OCTAGON else OCTAGON.replace("[items]\n", "[items]\nrespawn = false\n")
    msg = scenario_error(tmp_path, text.replace(old, new))
    assert f": {key}:" in msg and says in msg, msg


@pytest.mark.parametrize("extra, key", [
    ("robots = [true]", "conditions.0.robots.0"),
    ('ticks = "5"', "conditions.0.ticks"),
])
def test_experiment_counts_are_not_true_or_text(tmp_path, extra, key):
    msg = experiment_error(tmp_path, condition(extra))
    assert f": {key}:" in msg, msg
    msg = experiment_error(tmp_path, condition(head=EXP_HEAD.replace("replicates = 2", "replicates = true")))
    assert ": replicates:" in msg and "true or false" in msg


def test_a_tiny_start_region_inside_the_arena_is_accepted(tmp_path):
    p = tmp_path / "tiny.toml"
    p.write_text(octagon(**{"start = [-1.6, 2.15, 1.6, 3.85]": "start = [0, 3, 1e-300, 3.0000000001]"}))
    assert S.load(str(p)).robots.start[2] == 1e-300


def test_a_range_near_the_largest_float_does_not_overflow(tmp_path):
    p = tmp_path / "exp.toml"
    p.write_text(sweep("values = { from = -1e308, to = 1e308, step = 1e308 }"))
    exp, _ = X.load(p)
    assert exp.sweeps[0].points() == [-1e308, 0.0, 1e308]


def test_control_characters_in_a_key_are_shown_escaped(tmp_path):
    msg = scenario_error(tmp_path, OCTAGON + '\n"\u202eevil" = 1\n')
    assert "\\u202e" in msg and "\u202e" not in msg


# ---- outputs onto a named pipe, a socket, /dev/stdout: never a wait forever --------------------
def _cli(*argv, timeout=300, **kw):
    """The command in a process of its own: a blocking open would hang it, and the timeout (a
    hang guard, far above the seconds these take) kills it instead of the test run."""
    kw.setdefault("stdout", subprocess.PIPE)
    kw.setdefault("stderr", subprocess.PIPE)
    return subprocess.run([sys.executable, "-m", "endocrine", *[str(a) for a in argv]], text=True, timeout=timeout,
                          **kw)


FIFO_OUTPUTS = {       # (each is a process of its own: the default suite keeps one, the rest are slow)
    "compile -o": lambda out: ["compile", SLEEP, "--target", "c", "-o", out],
}
FIFO_OUTPUTS_SLOW = {
    "run --trace": lambda out: ["run", SLEEP, "--scenario", "ch4/octagon", "--robots", "2", "--ticks", "5",
                                "--trace", out],
    "export -o": lambda out: ["export", "{db}", "--format", "csv", "-o", out],
    "schema -o": lambda out: ["schema", "-o", out],
    "graph -o": lambda out: ["graph", SLEEP, "--format", "dot", "-o", out],
    "run --csv": lambda out: ["run", SLEEP, "--scenario", "ch4/octagon", "--robots", "2", "--ticks", "5",
                              "--csv", out],
    "plot-trace -o": lambda out: ["plot-trace", "{trace}", "-o", out],
}


def _fifo_argv(command, results, tmp_path, out):
    exp, db = results
    trace = tmp_path / "t.csv"
    trace.write_text("tick,robot,h,state\n0,0,1.0,s\n1,0,2.0,s\n")
    table = {**FIFO_OUTPUTS, **FIFO_OUTPUTS_SLOW}
    return [str(a).format(db=db, trace=trace) for a in table[command](out)]


def _refused_without_a_reader(command, results, tmp_path):
    pipe = tmp_path / ("pipe.png" if command.startswith("plot") else "pipe.out")    # (a figure's name says its format)
    os.mkfifo(pipe)
    res = _cli(*_fifo_argv(command, results, tmp_path, pipe))
    assert res.returncode == 2 and "named pipe that no process is reading" in res.stderr, (command, res.stderr)
    assert str(pipe) in res.stderr and "Traceback" not in res.stderr
    assert stat.S_ISFIFO(os.stat(pipe).st_mode)                     # the pipe is left as it was


@pytest.mark.parametrize("command", sorted(FIFO_OUTPUTS))
def test_an_output_onto_a_pipe_nobody_reads_is_refused_not_waited_for(results, tmp_path, command):
    _refused_without_a_reader(command, results, tmp_path)


@pytest.mark.slow
@pytest.mark.parametrize("command", sorted(FIFO_OUTPUTS_SLOW))
def test_every_other_output_onto_a_pipe_nobody_reads_is_refused(results, tmp_path, command):
    _refused_without_a_reader(command, results, tmp_path)


def test_an_output_onto_a_pipe_with_a_reader_is_written_through_it(tmp_path):
    """A reader that is there gets the whole output (the check that the pipe has a reader holds
    it open, so the reader does not stop at an end of file before the real write)."""
    pipe = tmp_path / "pipe.h"
    os.mkfifo(pipe)
    reader = subprocess.Popen(["cat", str(pipe)], stdout=subprocess.PIPE)
    try:
        res = _cli("compile", SLEEP, "--target", "c", "-o", pipe)
        got, _ = reader.communicate(timeout=300)
    finally:
        reader.kill()
    assert res.returncode == 0, res.stderr
    want = _cli("compile", SLEEP, "--target", "c").stdout
    assert got.decode() == want and "#ifndef" in want


def test_an_output_onto_a_socket_is_refused(tmp_path):
    import socket
    path = tmp_path / "s.sock"
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        sock.bind(str(path))
        res = _cli("compile", SLEEP, "--target", "c", "-o", path)
    finally:
        sock.close()
    assert res.returncode == 2 and "is a socket" in res.stderr and "Traceback" not in res.stderr, res.stderr


def test_dev_stdout_redirected_to_a_file_is_written_in_place_not_replaced(tmp_path):
    """``-o /dev/stdout`` with stdout sent to a file: the output goes to that file. Before, the
    file behind the link was regular, so a temporary file was renamed onto the name: the link
    (here one of our own, in tmp_path, pointing to /proc/self/fd/1 as /dev/stdout does) was
    replaced by a file and the shell's file got nothing."""
    link = tmp_path / "stdout"
    link.symlink_to("/proc/self/fd/1")
    got = tmp_path / "got.h"
    with open(got, "w") as fh:
        res = _cli("compile", SLEEP, "--target", "c", "-o", link, stdout=fh, stderr=subprocess.PIPE)
    assert res.returncode == 0, res.stderr
    assert link.is_symlink() and os.readlink(link) == "/proc/self/fd/1"
    assert "#ifndef" in got.read_text()


# ---- inputs that are not files: a named pipe nobody writes to, /dev/zero (the second batch) ----
@pytest.mark.parametrize("argv", [
    lambda f: ["plot-trace", f, "-o", "{tmp}/t.png"],
    lambda f: ["run", SLEEP, "--scenario", "ch4/octagon", "--ticks", "5", "--params-file", f],
    lambda f: ["stats", f],
    lambda f: ["experiment", f, "--out", "{tmp}/out"],
], ids=["plot-trace", "run --params-file", "stats", "experiment"])
@pytest.mark.parametrize("kind", ["pipe", pytest.param("/dev/zero", marks=pytest.mark.slow)])
def test_an_input_that_is_a_pipe_or_a_device_is_refused_not_read_forever(tmp_path, argv, kind):
    """``plot-trace PIPE`` and ``run --params-file PIPE`` waited forever for a writer, and
    ``/dev/zero`` was read until memory ran out."""
    if kind == "pipe":
        f = tmp_path / "in.csv"
        os.mkfifo(f)
    else:
        f = "/dev/zero"
    res = _cli(*[str(a).format(tmp=tmp_path) for a in argv(f)], timeout=240)
    assert res.returncode == 2 and "is not a regular file (a device, pipe or socket)" in res.stderr, res.stderr
    assert str(f) in res.stderr and "Traceback" not in res.stderr


def test_an_empty_item_group_with_no_place_runs(tmp_path):
    """``groups = [{ count = 0 }]`` is valid (a group needs a place only for items to put
    there), but the run asked for the corners of its empty polygon: "min() arg is an empty
    sequence", naming nothing (found by the scenario fuzz campaign, seed 25)."""
    p = tmp_path / "s.toml"
    p.write_text(OCTAGON.replace("[items]\n", "[items]\ngroups = [{ count = 0 }, { count = 0 }]\n"))
    code, out, err = run_cli("run", SLEEP, "--scenario", p, "--robots", "2", "--ticks", "5")
    assert code == 0, err
