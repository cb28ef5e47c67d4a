"""Issue 22's "Done when": a fresh batch of hostile inputs of the issue's kinds, tried on the tree
after the package move (issue 23): scenario and experiment files, results databases, outputs,
command-line arguments, language-server and viewer messages. Each case ends in a clear message
that names the file and the key (or the option), or is accepted as it should be; none raises,
prints a traceback or hangs. docs/fuzzing.md ("A third batch of hostile inputs") lists them
with their outcome."""
from __future__ import annotations

import json
import os
import shutil
import sqlite3
import time

import pytest

from conftest import ONE_CONDITION_EXP, ROOT, edit, no_traceback, run_cli, sql as _sql
from endocrine.lab import experiment as X
from endocrine.sim import scenario as S

SLEEP = ROOT / "models" / "ch4" / "sleep.endo"
OCTAGON = (ROOT / "models" / "ch4" / "scenarios" / "octagon.toml").read_text()


def octagon(**replace) -> str:
    return edit(OCTAGON, **replace)


# ---- scenario files ------------------------------------------------------------------------------
SCENARIOS = [
    ("count -1", octagon(**{"count = 10 ": "count = -1 "}), "robots.count", "greater than or equal to 1"),
    ("count 2.5", octagon(**{"count = 10 ": "count = 2.5 "}), "robots.count", "fractional part"),
    ("radius 1e308", octagon(**{"radius = 0.085": "radius = 1e308"}), "robots.radius", "less than or equal to 1"),
    ("radius 0", octagon(**{"radius = 0.085": "radius = 0.0"}), "robots.radius", "greater than 0"),
    ("speed -10", octagon(**{"speed = 10.0": "speed = -10.0"}), "robots.speed", "greater than 0"),
    ("speed inf", octagon(**{"speed = 10.0": "speed = inf"}), "robots.speed", "finite"),
    ("boundary a string", octagon(**{"[boundary]\noctagon = [0.0, 0.0, 8.0]\n": "",
                                     'stop = "all_items"': 'stop = "all_items"\nboundary = "octagon"'}),
     "boundary", "text is not a value"),
    ("[[robots]] for [robots]", octagon(**{"[robots]": "[[robots]]"}), "robots", "valid dictionary"),
    ("start a table", octagon(**{"start = [-1.6, 2.15, 1.6, 3.85]": "start = { x = 1 }"}), "robots.start",
     "valid tuple"),
    ("start nested lists", octagon(**{"start = [-1.6, 2.15, 1.6, 3.85]": "start = [[-1.6, 2.15], [1.6, 3.85]]"}),
     "robots.start.0", "valid number"),
    ("a unicode table name", OCTAGON + '\n["rôbots"]\ncount = 3\n', "rôbots", "unknown key"),
    ("a non-ASCII bare key", octagon(**{"[robots]": "[robots]\nrädius = 0.1"}), "line 24", "Expected '='"),
    ("[robots] twice", OCTAGON + "\n[robots]\ncount = 3\n", "line 42", "twice"),
    ("ticks -5", octagon(**{"ticks = 15000": "ticks = -5"}), "ticks", "greater than or equal to 1"),
    ("ticks a string", octagon(**{"ticks = 15000": 'ticks = "100"'}), "ticks", "text is not a value"),
    ("ticks a table", octagon(**{"ticks = 15000": "ticks = { n = 1 }"}), "ticks", "valid integer"),
    ("sample_every 0", octagon(**{"sample_every = 100": "sample_every = 0"}), "sample_every",
     "greater than or equal to 1"),
    ("sample_every inf", octagon(**{"sample_every = 100": "sample_every = inf"}), "sample_every", "finite"),
    ("items.count 1e10", octagon(**{"count = 100\n": "count = 1e10\n"}), "items.count", "1000000"),
    ("a wall point that is text", OCTAGON + '\n[[walls]]\nname = "w"\npoints = [[0, 0], [1, "a"]]\n',
     "walls.0.points.1.1", "valid number"),
    ("a wall point of 3 numbers", OCTAGON + '\n[[walls]]\nname = "w"\npoints = [[0, 0, 0], [1, 1, 1]]\n',
     "walls.0.points.1", "at most 2 items"),
    ("an empty region rectangle", octagon(**{"rect = [-4.0, 2.0, 4.0, 4.0]": "rect = []"}), "regions.0.rect",
     "Field required"),
    ("an unknown region kind", octagon(**{'kind = "nest"': 'kind = "lava"'}), "regions.0.kind", "'nest' or 'area'"),
    ("camera -2", octagon(**{"camera = 2.0": "camera = -2.0"}), "sensors.camera", "greater than or equal to 0"),
    ("an unknown energy model", octagon(**{'model = "table"': 'model = "nuclear"'}), "energy.model",
     "'table' or 'polynomial'"),
    ("an event at -1", OCTAGON + "\n[[events]]\nat = -1\nadd_robots = 2\n", "events.0.at", "greater than or equal"),
    ("an event at 2.5", OCTAGON + "\n[[events]]\nat = 2.5\nadd_robots = 2\n", "events.0.at", "fractional part"),
    ("an empty file", "", "robots", "Field required"),
    ("a byte-order mark", "\ufeff" + OCTAGON, "line 1", "Invalid statement"),
]


@pytest.mark.parametrize("text, key, says", [c[1:] for c in SCENARIOS], ids=[c[0] for c in SCENARIOS])
def test_a_hostile_scenario_names_the_file_and_the_key(tmp_path, text, key, says):
    p = tmp_path / "s.toml"
    p.write_text(text, encoding="utf-8")
    with pytest.raises(S.ScenarioError) as e:
        S.load(str(p))
    msg = str(e.value)
    assert msg.startswith(str(p)) and key in msg and says in msg, msg
    no_traceback(msg)


@pytest.mark.parametrize("what, make", [
    ("a folder", lambda p: p.mkdir()),
    ("random bytes", lambda p: p.write_bytes(bytes(range(256)) * 2)),
])
def test_a_scenario_that_is_not_a_toml_file_is_refused_in_one_line(tmp_path, what, make):
    p = tmp_path / "s.toml"
    make(p)
    code, out, err = run_cli("run", SLEEP, "--scenario", p, "--ticks", 5, "--robots", 2)
    assert code == 1 and str(p) in err and len(err.strip().splitlines()) == 1, err
    no_traceback(out, err)


@pytest.mark.parametrize("text", [
    octagon(**{"forward = 8.0": "forward = -8.0"}),              # a rate may be negative (Rate: -1e9 to 1e9)
    octagon(**{'stop = "all_items"': 'stop = "never"'}),
    octagon(**{"value = 2000.0": "value = -0.0"}),
    OCTAGON + "\n[[events]]\nat = 2\nremove_robots = 50\n",      # more than there are: all of them go
], ids=["a negative energy rate", "stop never", "an item value of -0.0", "remove more robots than run"])
def test_odd_but_valid_scenarios_run(tmp_path, text):
    p = tmp_path / "s.toml"
    p.write_text(text)
    code, out, err = run_cli("run", SLEEP, "--scenario", p, "--ticks", 5, "--robots", 2, "-q")
    assert code == 0, err
    no_traceback(out, err)


# ---- experiment files ----------------------------------------------------------------------------
EXP = ONE_CONDITION_EXP
SWEEP = f'''name = "e"
replicates = 1
[[sweeps]]
name = "s"
model = "{SLEEP}"
scenario = "ch4/octagon"
param = "gamma_A"
values = {{ from = 0, to = 1 }}
robots = [2]
ticks = 5
'''
EXPERIMENTS = [
    ("replicates -1", EXP.replace("replicates = 1", "replicates = -1"), "replicates", "greater than or equal to 1"),
    ("replicates 1.5", EXP.replace("replicates = 1", "replicates = 1.5"), "replicates", "fractional part"),
    ("conditions a string", 'name = "e"\nreplicates = 1\nconditions = "x"\n', "conditions", "text is not a value"),
    ("robots nested", EXP.replace("robots = [2]", "robots = [[2]]"), "conditions.0.robots.0", "valid integer"),
    ("a parameter that is a table", EXP + "params = { gamma_A = { x = 1 } }\n", "conditions.0.params.gamma_A",
     "valid number"),
    ("ticks 0", EXP.replace("ticks = 5", "ticks = 0"), "conditions.0.ticks", "greater than or equal to 1"),
    ("ticks 1e300", EXP.replace("ticks = 5", "ticks = 1e300"), "conditions.0.ticks", "integer"),
    ("a range without a step", SWEEP, "sweeps.0.values.step", "Field required"),
    ("two conditions named c", EXP + EXP.split("\n", 3)[3], "conditions.1.name", "share the name"),
    ("seed -1", EXP.replace("seed = 1", "seed = -1"), "seed", "greater than or equal to 0"),
    ("an empty name", EXP.replace('name = "e"', 'name = ""'), "name", "at least 1 character"),
    ("record_samples nan", EXP.replace("seed = 1", "seed = 1\nrecord_samples = nan"), "record_samples",
     "valid boolean"),
    ("a non-ASCII bare key", EXP + "rëplicates = 3\n", "line 10", "Expected '='"),
    ("set a nested table", EXP + "set = { robots = { count = 3 } }\n", "conditions.0.set.robots", "valid string"),
    ("a key given twice", EXP.replace("seed = 1", "seed = 1\nseed = 2"), "line 4", "Cannot overwrite"),
    ("stop_when_consistent text", EXP.replace("seed = 1", 'seed = 1\nstop_when_consistent = "yes"'),
     "stop_when_consistent", "text is not a value"),
    ("a scenario that is a table", EXP.replace('scenario = "ch4/octagon"', 'scenario = { name = "x" }'),
     "conditions.0.scenario", "valid string"),
]


@pytest.mark.parametrize("text, key, says", [c[1:] for c in EXPERIMENTS], ids=[c[0] for c in EXPERIMENTS])
def test_a_hostile_experiment_file_names_the_file_and_the_key(tmp_path, text, key, says):
    p = tmp_path / "exp.toml"
    p.write_text(text, encoding="utf-8")
    with pytest.raises(X.ExperimentError) as e:
        X.load(p)
    msg = str(e.value)
    assert msg.startswith(str(p)) and key in msg and says in msg, msg
    no_traceback(msg)


@pytest.mark.parametrize("text, says", [
    (EXP.replace(str(SLEEP), str(ROOT / "models")), "c: no model file"),
    (EXP + 'set = { "robots.colour" = 3 }\n', "has no key 'robots.colour'; did you mean 'robots.count'?"),
], ids=["a model that is a folder", "an unknown scenario key"])
def test_an_experiment_that_cannot_run_names_its_file(tmp_path, text, says):
    """Found by this batch: these problems (found when the models and scenarios are loaded) named
    the condition but not the experiment file."""
    p = tmp_path / "exp.toml"
    p.write_text(text)
    code, out, err = run_cli("experiment", p, "--out", tmp_path / "out", "-q")
    assert code == 1 and err.startswith(f"Error: {p}: the experiment cannot run") and says in err, err
    no_traceback(out, err)
    assert not (tmp_path / "out" / "results.sqlite").exists()


def test_a_condition_name_that_looks_like_a_path_stays_a_name(tmp_path):
    p = tmp_path / "exp.toml"
    p.write_text(EXP.replace('name = "c"', 'name = "ü/../x"'))
    code, out, err = run_cli("experiment", p, "--out", tmp_path / "out", "-q")
    assert code == 0, err
    assert sorted(q.name for q in tmp_path.iterdir()) == ["exp.toml", "out"]
    assert sorted(q.name for q in (tmp_path / "out").iterdir() if not q.name.endswith(".lock")) == ["results.sqlite"]
    code, out, err = run_cli("export", tmp_path / "out" / "results.sqlite", "-o", tmp_path / "e.csv")
    assert code == 0 and "ü/../x" in (tmp_path / "e.csv").read_text(encoding="utf-8"), (out, err)


# ---- results databases ---------------------------------------------------------------------------
@pytest.fixture(scope="module")
def db(tmp_path_factory):
    d = tmp_path_factory.mktemp("fresh-db")
    p = d / "exp.toml"
    p.write_text(EXP.replace("replicates = 1", "replicates = 2").replace("ticks = 5", "ticks = 20"))
    code, out, err = run_cli("experiment", p, "--out", d / "out", "-q")
    assert code == 0, err
    return p, d / "out" / "results.sqlite"


DAMAGED = {
    "truncated to half": (lambda good, p: p.write_bytes(good.read_bytes()[:len(good.read_bytes()) // 2]), "damaged"),
    "truncated to 50 bytes": (lambda good, p: p.write_bytes(good.read_bytes()[:50]), "damaged"),
    "the first page zeroed": (lambda good, p: p.write_bytes(good.read_bytes()[:100] + bytes(3996)
                                                             + good.read_bytes()[4096:]), "damaged"),
    "another program's tables": (lambda good, p: _sql(p, "create table people(name text)"), "another program's"),
    "a table dropped": (lambda good, p: (shutil.copy(good, p), _sql(p, "drop table samples")), "not its tables"),
    "another application id": (lambda good, p: (shutil.copy(good, p), _sql(p, "pragma application_id = 12345")),
                               "did not mark"),
    "gzip-compressed": (lambda good, p: p.write_bytes(__import__("gzip").compress(good.read_bytes())),
                        "not an SQLite database"),
}


@pytest.mark.parametrize("make, says", DAMAGED.values(), ids=DAMAGED.keys())
def test_a_damaged_or_foreign_database_is_refused_by_every_reader_and_by_experiment(db, tmp_path, make, says):
    exp, good = db
    p = tmp_path / "results.sqlite"
    make(good, p)
    before = p.read_bytes()
    for argv in (("stats", p), ("export", p, "-o", tmp_path / "e.csv"), ("plot", p, "-o", tmp_path / "p.png")):
        code, out, err = run_cli(*argv)
        lines = err.strip().splitlines()
        assert code == 1 and len(lines) == 1 and str(p) in lines[0] and says in lines[0], (argv[0], err)
        no_traceback(out, err)
    code, out, err = run_cli("experiment", exp, "--out", tmp_path, "-q")      # onto the folder that holds it
    assert code == 1 and str(p) in err and says in err, err
    no_traceback(out, err)
    assert p.read_bytes() == before
    assert not (tmp_path / "e.csv").exists() and not (tmp_path / "p.png").exists()


@pytest.mark.parametrize("make", [
    lambda tmp, good: (tmp / "results.sqlite").mkdir(),
    lambda tmp, good: os.symlink(tmp, tmp / "results.sqlite"),
    lambda tmp, good: os.symlink(tmp / "nowhere", tmp / "results.sqlite"),
], ids=["a folder", "a link to a folder", "a dangling link"])
def test_a_database_argument_that_is_no_file_is_a_usage_error(db, tmp_path, make):
    make(tmp_path, db[1])
    for argv in (("stats",), ("export", "-o", tmp_path / "e.csv")):
        code, out, err = run_cli(argv[0], tmp_path / "results.sqlite", *argv[1:])
        assert code == 2 and str(tmp_path / "results.sqlite") in err, err
        no_traceback(out, err)


def test_a_database_in_wal_mode_is_still_endocrines(db, tmp_path):
    exp, good = db
    p = tmp_path / "results.sqlite"
    shutil.copy(good, p)
    con = sqlite3.connect(p)
    con.execute("pragma journal_mode=wal")
    con.close()
    code, out, err = run_cli("stats", p)
    assert code == 0 and "c" in out, err
    code, out, err = run_cli("experiment", exp, "--out", tmp_path, "-q")      # complete: nothing runs again
    assert code == 0 and "0 replicates run, 2 already stored" in out + err, (out, err)


# ---- outputs -------------------------------------------------------------------------------------
@pytest.mark.parametrize("argv, code, says", [
    (("compile", "{m}", "--target", "c", "-o", "{m}"), 2, "is an input of this command"),
    (("compile", "{m}", "--target", "c", "-o", "{d}/link.h"), 2, "is an input of this command"),
    (("compile", "{m}", "--target", "c", "-o", "{d}"), 2, "is a folder"),
    (("compile", "{m}", "--target", "c", "-o", "/sys/kernel/notes"), 1, "-o: cannot write '/sys/kernel/notes'"),
    (("compile", "{m}", "--target", "c", "-o", "/proc/self/status"), 1, "-o: cannot write '/proc/self/status'"),
    (("graph", "{m}", "-o", "{m}"), 2, "cannot tell the format"),
    (("run", "{m}", "--scenario", "ch4/octagon", "--ticks", "5", "--robots", "2", "--csv", "{d}"), 2, "is a folder"),
    (("run", "{m}", "--scenario", "ch4/octagon", "--ticks", "5", "--robots", "2", "--render", "{d}/x.bmp"), 2,
     ".png, .svg or .gif"),
    (("check", "{d}/empty"), 2, "no .endo files found in"),
], ids=["compile onto its model", "compile onto a link to its model", "compile onto a folder",
        "compile onto /sys (no temporary file can be made there)", "compile onto /proc", "graph onto its model",
        "run --csv onto a folder", "run --render .bmp", "check of a folder without models"])
def test_an_output_that_cannot_be_written_is_one_line_naming_it(tmp_path, argv, code, says):
    m = tmp_path / "m.endo"
    shutil.copy(SLEEP, m)
    os.symlink(m, tmp_path / "link.h")
    (tmp_path / "empty").mkdir()
    before = m.read_bytes()
    argv = [a.format(m=m, d=tmp_path) for a in argv]
    if argv[-1].startswith("/sys/") and (os.geteuid() != 0 or not os.path.isdir("/sys/kernel")):
        pytest.skip("needs /sys/kernel, where even root cannot make a file")
    got, out, err = run_cli(*argv)
    lines = [l for l in err.strip().splitlines() if l.startswith("Error:")]     # (a usage error adds its usage)
    assert got == code and len(lines) == 1 and says in lines[0], (got, err)
    no_traceback(out, err)
    assert m.read_bytes() == before
    assert not [q for q in tmp_path.iterdir() if q.name.startswith(".")]       # no temporary file left


def test_a_trace_onto_dev_null_is_written_in_place(tmp_path):
    code, out, err = run_cli("run", SLEEP, "--scenario", "ch4/octagon", "--ticks", 5, "--robots", 2,
                             "--trace", "/dev/null", "-q")
    assert code == 0, err
    assert os.path.exists("/dev/null") and not os.path.isfile("/dev/null")


# ---- command-line arguments ----------------------------------------------------------------------
RUN = ("run", SLEEP, "--scenario", "ch4/octagon", "--ticks", 5, "--robots", 2)


@pytest.mark.parametrize("extra, code, says", [
    (("--set", "robots.count=abc"), 1, "robots.count = 'abc': text is not a value"),
    (("--set", "=5"), 2, "--set wants KEY=VALUE"),
    (("--set", "robots.count"), 2, "--set wants KEY=VALUE"),
    (("--set", "ticks=1e30"), 1, "ticks = 1e+30"),
    (("--set", "robots.count=nan"), 1, "robots.count = nan: Input should be a finite number"),
    (("--set", "robots={count=3}"), 1, "robots.start: Field required"),
    (("--set", "robots..count=3"), 1, "has no key 'robots..count'"),
    (("--set", "röbots.count=3"), 1, "has no key 'röbots.count'"),
    (("--ticks", "100000000000"), 2, "'--ticks': 100000000000 is not in the range"),
    (("--seed", "1e3"), 2, "'--seed': '1e3' is not a valid integer"),
    (("--workers", "0"), 2, "'--workers': 0 is not in the range"),
    (("--param", "gamma_A=inf"), 1, "parameter 'gamma_A' must be finite"),
    (("--param", "=1"), 2, "--param wants NAME=VALUE"),
    (("--trace-robots", "99999999999999999999", "--trace", "{tmp}/t.csv"), 2, "robot 99999999999999999999 is not in"),
], ids=lambda v: v if isinstance(v, int) else None)
def test_a_hostile_run_argument_names_the_option(tmp_path, extra, code, says):
    got, out, err = run_cli(*RUN, *[str(a).replace("{tmp}", str(tmp_path)) for a in extra])
    assert got == code and says in err, (got, err)
    no_traceback(out, err)
    assert not (tmp_path / "t.csv").exists()


@pytest.mark.parametrize("extra, code, says", [
    (("--workers", "0"), 2, "'--workers': 0 is not in the range"),
    (("--workers", "-3"), 2, "'--workers': -3 is not in the range"),
    (("--set", "robots.count=-4"), 1, "robots.count = -4: Input should be greater than or equal to 1"),
    (("--out", str(SLEEP)), 2, "is a file"),
])
def test_a_hostile_experiment_argument_names_the_option(tmp_path, extra, code, says):
    p = tmp_path / "exp.toml"
    p.write_text(EXP)
    argv = ["experiment", p, *extra] + ([] if "--out" in extra else ["--out", tmp_path / "out"]) + ["-q"]
    got, out, err = run_cli(*argv)
    assert got == code and says in err, (got, err)
    no_traceback(out, err)
    assert not (tmp_path / "out").exists()


# ---- the language server, over stdio -------------------------------------------------------------
pygls = pytest.importorskip("pygls", reason="the language server needs the 'lsp' extra (pygls)")
from lsp_client import frame  # noqa: E402
from test_lsp_robust import MODEL, Raw, hover, open_model  # noqa: E402


def _lsp_cases(tmp):
    u = (tmp / "m.endo").as_uri()
    return [
        ("a Content-Length that is not a number", b"Content-Length: abc\r\n\r\n{}", None),
        ("no Content-Length", b'Content-Type: application/json\r\n\r\n{"jsonrpc": "2.0", "id": 7, "method": "x"}',
         None),
        ("a Content-Length of 10^11", b'Content-Length: 99999999999\r\n\r\n'
                                      b'{"jsonrpc": "2.0", "method": "initialized", "params": {}}', None),
        ("a body that is an array", frame(b"[]"), -32600),
        ("a body that is a number", frame(b"5"), -32600),
        ("a body that is null", frame(b"null"), -32600),
        ("a body that is not UTF-8", frame(b'{"jsonrpc": "2.0", "id": 56, "method": "x\xff\xfe"}'), -32700),
        ("a header line of a million bytes", b"X-Junk: " + b"a" * 1_000_000 + b"\r\n", None),
        ("an id that is an object", frame({"jsonrpc": "2.0", "id": {"a": 1}, "method": "textDocument/hover",
                                           "params": {}}), -32600),
        ("a method that is a number", frame({"jsonrpc": "2.0", "id": 55, "method": 5}), -32600),
        ("a cancel of an unknown request", frame({"jsonrpc": "2.0", "method": "$/cancelRequest",
                                                  "params": {"id": 424242}}), None),
        ("a document of two million '('", frame({"jsonrpc": "2.0", "method": "textDocument/didOpen", "params": {
            "textDocument": {"uri": (tmp / "deep.endo").as_uri(), "languageId": "endo", "version": 1,
                             "text": "model m host foraging\nlet x = " + "(" * 2_000_000}}}), None),
        ("a document at file:///dev/zero", frame({"jsonrpc": "2.0", "method": "textDocument/didOpen", "params": {
            "textDocument": {"uri": "file:///dev/zero", "languageId": "endo", "version": 1, "text": MODEL}}}), None),
        ("an edit whose range ends before it starts", frame({"jsonrpc": "2.0", "method": "textDocument/didChange",
         "params": {"textDocument": {"uri": u, "version": 5}, "contentChanges": [{"range": {
             "start": {"line": 5, "character": 3}, "end": {"line": 1, "character": 0}}, "text": "zz"}]}}), None),
        ("an unknown command", frame({"jsonrpc": "2.0", "id": 58, "method": "workspace/executeCommand",
                                      "params": {"command": "rm -rf /", "arguments": []}}), -32602),
        ("formatting with a tab size of -4", frame({"jsonrpc": "2.0", "id": 60, "method": "textDocument/formatting",
         "params": {"textDocument": {"uri": u}, "options": {"tabSize": -4, "insertSpaces": "yes"}}}), -32602),
        ("a rename to a keyword", frame({"jsonrpc": "2.0", "id": 61, "method": "textDocument/rename", "params": {
            "textDocument": {"uri": u}, "position": {"line": 2, "character": 7}, "newName": "hormone"}}), -32600),
        ("initialize again with wrong types", frame({"jsonrpc": "2.0", "id": 62, "method": "initialize", "params": {
            "processId": "x", "rootUri": 5, "capabilities": []}}), -32602),
    ]


def test_hostile_language_server_messages_are_answered_or_skipped_and_the_server_goes_on(tmp_path):
    """One server for every case: after each, a hover is still answered; a request among the
    cases gets the error code given (None: a notification or framing junk, skipped with a log
    line, no answer owed); the server never prints a traceback and never dies."""
    c = Raw(tmp_path)
    c.root = tmp_path
    try:
        c.send({"jsonrpc": "2.0", "id": 1, "method": "initialize",
                "params": {"processId": None, "rootUri": tmp_path.as_uri(), "capabilities": {}}})
        c.answer(1)
        c.send({"jsonrpc": "2.0", "method": "initialized", "params": {}})
        u = open_model(c)
        for k, (name, data, code) in enumerate(_lsp_cases(tmp_path)):
            seen = len(c.seen)
            c.write(data)
            c.send(hover(1000 + k, u, 3, 10))
            a = c.answer(1000 + k)
            assert "stress" in a["result"]["contents"]["value"], (name, a)
            if code is not None:
                errors = [m for m in c.seen[seen:] if "error" in m]
                assert errors and errors[0]["error"]["code"] == code, (name, c.seen[seen:])
            assert c.proc.poll() is None, name
        time.sleep(0.3)
        assert not any("Traceback" in line for line in c.stderr), "".join(c.stderr)[-3000:]
    finally:
        c.close()


# Malformed JSON-RPC envelopes (found by this batch: `{}` was logged as "could not be handled:
# AttributeError" and not answered). Each gets what the JSON-RPC 2.0 specification gives: -32700
# for text that is not JSON, -32600 (with a null id where the id itself is missing or wrong) for
# what is not a request, -32602 for params that are neither an object nor an array; the server
# answers the next request.
ENVELOPES = [
    ("an empty object", b"{}", -32600, None),
    ("an object with only jsonrpc", b'{"jsonrpc": "2.0"}', -32600, None),
    ("a request without a method", b'{"jsonrpc": "2.0", "id": 70}', -32600, 70),
    ("a request without jsonrpc", b'{"id": 71, "method": "shutdown"}', -32600, 71),
    ("a request with jsonrpc 1.0", b'{"jsonrpc": "1.0", "id": 72, "method": "shutdown"}', -32600, 72),
    ("a request with a numeric jsonrpc", b'{"jsonrpc": 2.0, "id": 73, "method": "shutdown"}', -32600, 73),
    ("a method that is null", b'{"jsonrpc": "2.0", "id": 74, "method": null}', -32600, 74),
    ("a method that is a list", b'{"jsonrpc": "2.0", "id": 75, "method": ["shutdown"]}', -32600, 75),
    ("an id that is a list", b'{"jsonrpc": "2.0", "id": [1], "method": "shutdown"}', -32600, None),
    ("an id that is true", b'{"jsonrpc": "2.0", "id": true, "method": "shutdown"}', -32600, None),
    ("an id that is a float", b'{"jsonrpc": "2.0", "id": 1.5, "method": "shutdown"}', -32600, None),
    ("an id beyond 32 bits", b'{"jsonrpc": "2.0", "id": 4294967296, "method": "shutdown"}', -32600, None),
    ("a non-object: a string", b'"hello"', -32600, None),
    ("a non-object: true", b"true", -32600, None),
    ("a non-object: null", b"null", -32600, None),
    ("a non-object: a number", b"5", -32600, None),
    ("an empty batch", b"[]", -32600, None),
    ("a batch of two requests", b'[{"jsonrpc": "2.0", "id": 76, "method": "shutdown"}, '
                                b'{"jsonrpc": "2.0", "id": 77, "method": "shutdown"}]', -32600, None),
    ("params that are a string", b'{"jsonrpc": "2.0", "id": 78, "method": "textDocument/hover", "params": "x"}',
     -32602, 78),
    ("params that are a number", b'{"jsonrpc": "2.0", "id": 79, "method": "shutdown", "params": 5}', -32602, 79),
    ("params that are a list", b'{"jsonrpc": "2.0", "id": 80, "method": "textDocument/hover", "params": [1, 2]}',
     -32602, 80),
    ("not JSON: a missing colon", b'{"jsonrpc" "2.0", "id": 81}', -32700, None),
    ("JSON with a trailing comma", b'{"jsonrpc": "2.0", "id": 82, "method": "shutdown",}', -32700, None),
]


def test_a_malformed_envelope_gets_its_json_rpc_error_and_the_server_goes_on(tmp_path):
    """One server for every case (a server start costs seconds): each envelope is answered with
    its code and id, then a request is answered normally; no traceback, the server alive."""
    c = Raw(tmp_path)
    c.root = tmp_path
    try:
        c.send({"jsonrpc": "2.0", "id": 1, "method": "initialize",
                "params": {"processId": None, "rootUri": tmp_path.as_uri(), "capabilities": {}}})
        c.answer(1)
        c.send({"jsonrpc": "2.0", "method": "initialized", "params": {}})
        u = open_model(c)
        for k, (name, body, code, rid) in enumerate(ENVELOPES):
            c.write(frame(body))
            err = c.wait(lambda m: "error" in m and "method" not in m)
            assert err["error"]["code"] == code and err.get("id") == rid and err["error"]["message"], (name, err)
            c.send(hover(500 + k, u, 3, 10))
            assert "stress" in c.answer(500 + k)["result"]["contents"]["value"], name
            assert c.proc.poll() is None, name
        # params that are null are taken as none (editors send them with shutdown and exit)
        c.write(frame(b'{"jsonrpc": "2.0", "id": 83, "method": "shutdown", "params": null}'))
        assert "error" not in c.answer(83)
        c.write(frame(b'{"jsonrpc": "2.0", "method": "exit", "params": null}'))
        c.proc.wait(timeout=30)
        time.sleep(0.2)
        assert not any("could not be handled" in line or "Traceback" in line for line in c.stderr), "".join(c.stderr)
    finally:
        c.close()


def test_a_notification_with_bad_params_is_not_answered_but_logged(tmp_path):
    """A notification (no id) is never answered, also when invalid (JSON-RPC 2.0, section 4.1)."""
    c = Raw(tmp_path)
    try:
        c.send({"jsonrpc": "2.0", "id": 1, "method": "initialize",
                "params": {"processId": None, "rootUri": tmp_path.as_uri(), "capabilities": {}}})
        c.answer(1)
        c.write(frame(b'{"jsonrpc": "2.0", "method": "textDocument/didOpen", "params": "x"}'))
        c.send({"jsonrpc": "2.0", "id": 2, "method": "shutdown"})
        c.answer(2)
        assert not [m for m in c.seen if "error" in m]
        time.sleep(0.2)
        assert any("ignored" in line for line in c.stderr), "".join(c.stderr)
    finally:
        c.close()


# ---- the viewer's WebSocket ----------------------------------------------------------------------
VIEWER = [
    ('{"cmd": "speed", "value": 1e-300}', "error", "from 1 to 1000; got 1e-300"),
    ('{"cmd": "speed", "value": -0.0}', "error", "got -0.0"),
    ('{"cmd": "speed", "value": -Infinity}', "error", "-Infinity is not a JSON number"),
    ('{"cmd": "speed", "value": 1000.0000000001}', "error", "from 1 to 1000"),
    ('{"cmd": "speed", "value": 12345678901234567890123}', "error", "from 1 to 1000"),
    ('{"cmd": "speed", "value": "10"}', "error", 'got "10"'),
    ('{"cmd": "speed", "value": 10, "value": Infinity}', "error", "Infinity is not a JSON number"),
    ('{"cmd": "speed", "value": 1E2}', "ok", "speed"),
    ('{"cmd": "select", "robot": 1e30}', "error", "got 1e+30"),
    ('{"cmd": "select", "robot": 9007199254740993}', "error", "got 9007199254740993"),
    ('{"cmd": "select", "robot": 1, "robot": "x"}', "error", 'got "x"'),
    ('{"cmd": "select", "robot": 2.0}', "ok", "select"),
    ('{"cmd": "select", "robot": -0}', "ok", "select"),
    ('{"cmd": "select", "robot": null}', "ok", "select"),
    ('{"cmd": "play", "cmd": "jump"}', "error", 'got "jump"'),
    ('{"cmd": "\\u0000"}', "error", 'got "\\u0000"'),
    ('{"cmd": "\\ud800"}', "error", 'got "\\ud800"'),
    ('{"cmd": "Play"}', "error", 'got "Play"'),
    ('{"CMD": "play"}', "error", "got null"),
    ('{"cmd": "step", "n": 1000000000}', "error", 'unknown field "n"'),
    ('{"cmd": "pause", "x": {"y": [[[]]]}}', "error", 'unknown field "x"'),
    ('{"cmd": "play"}\n{"cmd": "pause"}', "error", "not JSON: Extra data"),
    ('\ufeff{"cmd": "play"}', "error", "not JSON"),
    ("", "error", "not JSON"),
    (" ", "error", "not JSON"),
]


def test_hostile_viewer_messages_are_answered_and_the_socket_kept():
    aiohttp = pytest.importorskip("aiohttp", reason="the viewer needs the 'view' extra (aiohttp)")
    import asyncio
    import logging
    from aiohttp.test_utils import TestServer
    import endocrine
    from endocrine.sim.runner import Simulation
    from endocrine.lab.viewer import make_app
    logged = []

    class Watch(logging.Handler):
        def emit(self, record):
            if record.exc_info or record.levelno >= logging.ERROR:
                logged.append(self.format(record))
    watch = Watch()
    logging.getLogger().addHandler(watch)
    ctl = endocrine.compile_model(SLEEP, checked=True)
    sc = S.load("ch4/octagon")

    async def talk():
        server = TestServer(make_app(lambda: Simulation(ctl, sc, ticks=100_000), seed=1), host="127.0.0.1", port=0)
        await server.start_server()
        try:
            async with aiohttp.ClientSession() as s:
                async with s.ws_connect(server.make_url("/ws"), max_msg_size=0) as ws:
                    while json.loads((await ws.receive(timeout=60)).data)["type"] != "frame":
                        pass
                    for text, kind, says in VIEWER:
                        await ws.send_str(text)
                        while True:
                            msg = await ws.receive(timeout=30)
                            assert msg.type == aiohttp.WSMsgType.TEXT, (text, msg)
                            m = json.loads(msg.data)
                            if m["type"] in ("ok", "error"):
                                break
                        assert m["type"] == kind, (text, m)
                        if kind == "error":
                            assert m["message"].startswith("message refused: ") and says in m["message"], (text, m)
                        else:
                            assert m["cmd"] == says, (text, m)
                    assert not ws.closed
        finally:
            await server.close()
    try:
        asyncio.run(talk())
    finally:
        logging.getLogger().removeHandler(watch)
    assert not logged, logged
