"""Issue 14: every hostile input gets a one-line error naming the input, exit 1 (input) or 2
(usage), no traceback, nothing overwritten, nothing half-written."""
import json
import os
import sqlite3

import numpy as np
import pytest

from endocrine import check_file, check_text

from endocrine.lang import ir
from endocrine.lang.parse import MAX_DEPTH
from conftest import ROOT, run_cli, stable_model

SLEEP = ROOT / "models" / "ch4" / "sleep.endo"
HDR = "model m host foraging\ninput avoiding: bool\ninput speed_now: float in 1..60\n"


def codes(res):
    return [d.code for d in res.diagnostics]


def one(res, code):
    found = [d for d in res.diagnostics if d.code == code]
    assert found, res.diagnostics
    return found[0]


# ---- nesting: one limit, enforced by check, that every later stage handles ---------------
NESTED = {
    "if": lambda d: "if avoiding then " * d + "1" + " else 0" * d,
    "not": lambda d: "if " + "not " * (d - 1) + "avoiding then 1 else 0",
    "neg": lambda d: "-" * d + "speed_now",
    "pow": lambda d: "1.0001 ** " * d + "speed_now",
    "sum": lambda d: " + ".join(["speed_now"] * (d + 1)),
    "call": lambda d: "min(1, " * d + "speed_now" + ")" * d,
}


@pytest.mark.parametrize("kind", sorted(NESTED))
def test_too_deep_is_refused_by_check_with_a_location(kind):
    res = check_text(HDR + f"let x = {NESTED[kind](500)}\noutput speed = x\n")
    d = one(res, "E007")
    assert codes(res) == ["E007"]
    assert d.span.line == 4 and d.span.col > 1 and "let" in d.hint


@pytest.mark.parametrize("kind", sorted(NESTED))
def test_deepest_allowed_expression_passes_every_later_stage(kind):
    from endocrine.backend.numba import generate
    from endocrine.backend.c import generate_c
    res = check_text(HDR + f"let x = {NESTED[kind](MAX_DEPTH)}\noutput speed = x\n")
    assert res.ok, res.diagnostics
    assert ir.Model.model_validate_json(res.model.model_dump_json()) == res.model
    source, _ = generate(res.model)
    compile(source, "kernel", "exec")            # Python's parser takes it
    header, _ = generate_c(res.model)
    assert "m_step" in header
    deeper = check_text(HDR + f"let x = {NESTED[kind](MAX_DEPTH + 1)}\noutput speed = x\n")
    assert codes(deeper) == ["E007"]


def test_long_let_chain_in_any_order_checks():
    """A chain of derived values, each naming the next one defined below it: no recursion."""
    n = 2000
    text = HDR + "".join(f"let l{i} = l{i + 1} + 1\n" for i in range(n)) + \
        f"let l{n} = speed_now\noutput speed = clamp(l0, 0, 50)\n"
    res = check_text(text)
    assert res.ok, res.diagnostics[:3]


# ---- parameters ---------------------------------------------------------------------------
def test_parameter_defined_by_itself():
    res = check_text("model m host foraging\nparam p = p\n")
    d = one(res, "E510")
    assert (d.span.line, d.span.col) == (2, 11) and "itself" in d.message


def test_parameters_defined_by_each_other():
    res = check_text("model m host foraging\nparam a = b + 1\nparam b = c\nparam c = a\n")
    assert "a -> b -> c -> a" in one(res, "E510").message


def test_parameters_in_any_order_get_values():
    res = check_text("model m host foraging\ninput avoiding: bool\nparam a = b + 1\nparam b = 2\n"
                     "hormone h in 0..250 { decay 0.9 stimulus a * avoiding }\noutput speed = h\n")
    assert res.ok and res.analysis.params == {"a": 3.0, "b": 2.0}


# ---- domains --------------------------------------------------------------------------------
def test_sqrt_of_an_always_negative_value_is_an_error():
    res = check_text(HDR + "let r = sqrt(0 - 1 - avoiding)\noutput speed = r\n")
    d = one(res, "E511")
    assert "-2..-1" in d.message and (d.span.line, d.span.col) == (4, 14)


def test_zero_over_zero_in_a_helper_is_an_error():
    res = check_text(HDR + "hormone h in 0..250 { decay weight_for(250, 1, 0) stimulus avoiding }\n"
                     "output speed = h\n")
    assert "max_stimulus" in one(res, "E503").message


def test_log_that_may_leave_its_domain_is_a_warning():
    res = check_text(HDR + "let r = log(avoiding)\noutput speed = clamp(r, 0, 50)\n")
    assert codes(res) == ["W607"] and res.ok
    res = check_text(HDR + "let r = log(speed_now)\noutput speed = clamp(r, 0, 50)\n")
    assert codes(res) == []


def test_fractional_power_of_a_negative_base():
    res = check_text(HDR + "let r = (0 - speed_now) ** 0.5\noutput speed = r\n")
    assert "E511" in codes(res)
    res = check_text(HDR + "let r = (0 - speed_now) ** 2\noutput speed = clamp(r, 0, 50)\n")
    assert codes(res) == []


def test_relevance_with_a_zero_window():
    res = check_text(HDR + "hormone h in 0..250 { decay relevance(0, sat=250) stimulus avoiding }\n"
                     "output speed = h\n")
    assert "window" in one(res, "E503").message


# ---- imports --------------------------------------------------------------------------------
def test_import_of_a_file_that_is_not_a_module_is_never_read_or_echoed(tmp_path):
    secret = tmp_path / "secret.txt"
    secret.write_text("root:x:0:0:root:/root:/bin/bash\n")
    m = tmp_path / "m.endo"
    for target in ["/etc/passwd", "secret.txt", str(secret)]:
        m.write_text(f'model m host foraging\nimport "{target}"\n')
        code, out, err = run_cli("check", m)
        assert code == 1 and "E301" in err and "root:" not in err + out and "Traceback" not in err
        assert "only .endo files" in err


def test_import_by_absolute_path_or_link_is_refused(tmp_path):
    (tmp_path / "evil.endo").symlink_to("/etc/passwd")
    res = check_text('model m host foraging\nimport "evil.endo"\nimport "/etc/x.endo"\n', base_dir=tmp_path)
    assert codes(res) == ["E301", "E301"]
    assert "not a .endo file" in res.diagnostics[0].message and "relative" in res.diagnostics[1].message


def test_proc_self_mem(tmp_path):
    res = check_text('model m host foraging\nimport "/proc/self/mem"\n')
    assert codes(res) == ["E301"] and res.diagnostics[0].span.line == 2
    res = check_file("/proc/self/mem")
    assert codes(res) == ["E004"] and res.diagnostics[0].span is not None


def test_a_pipe_is_not_read(tmp_path):
    fifo = tmp_path / "fifo.endo"
    os.mkfifo(fifo)
    assert codes(check_file(fifo)) == ["E004"]
    assert codes(check_text('model m host foraging\nimport "fifo.endo"\n', base_dir=tmp_path)) == ["E301"]


def test_a_long_import_chain_is_not_called_a_cycle(tmp_path):
    n = 1500
    for i in range(n):
        nxt = f'import "c{i + 1}.endo"\n' if i < n - 1 else ""
        (tmp_path / f"c{i}.endo").write_text(f"model c{i} host foraging\n{nxt}")
    res = check_file(tmp_path / "c0.endo")
    assert codes(res) == ["E307"] and "cycle" not in res.diagnostics[0].message


def test_300_character_names():
    res = check_text('model m host foraging\nimport "' + "a" * 300 + '.endo"\n')
    assert codes(res) == ["E301"] and "too long" in res.diagnostics[0].message
    res = check_text("model m host " + "h" * 300 + "\n")
    assert codes(res) == ["E401"]


def test_search_path_from_option_and_environment(tmp_path, monkeypatch):
    lib = tmp_path / "lib"
    lib.mkdir()
    (lib / "mod.endo").write_text("model mod host foraging\ninput avoiding: bool\n")
    m = tmp_path / "m.endo"
    m.write_text('model m host foraging\nimport "mod.endo"\n'
                 'hormone h in 0..250 { decay 0.9 stimulus avoiding }\noutput speed = h\n')
    assert codes(check_file(m)) == ["E301", "E104"]
    assert check_file(m, search_path=[lib]).ok
    code, _, err = run_cli("check", "--path", lib, m)
    assert code == 0, err
    monkeypatch.setenv("ENDO_PATH", str(lib))
    assert check_file(m).ok


# ---- outputs: never onto an input, never into nowhere, never half-written -----------------
def test_compile_onto_its_own_model_is_refused(tmp_path):
    m = tmp_path / "m.endo"
    m.write_text(SLEEP.read_text())
    before = m.read_text()
    for target in ("c", "ir"):
        code, _, err = run_cli("compile", m, "--target", target, "-o", m)
        assert code == 2 and "input of this command" in err and "Traceback" not in err
    assert m.read_text() == before


def test_compile_onto_an_imported_module_is_refused(tmp_path):
    code, _, err = run_cli("compile", ROOT / "models/ch6/speed_sleep.endo", "-o", ROOT / "models/ch6/speed.endo")
    assert code == 2 and "refusing to replace it" in err          # a model: not without --force (issue 22)
    code, _, err = run_cli("compile", ROOT / "models/ch6/speed_sleep.endo", "-o", ROOT / "models/ch6/speed.endo",
                           "--force")
    assert code == 2 and "input of this command" in err           # and an input: not even with it


@pytest.mark.parametrize("args", [
    ["compile", SLEEP, "--target", "c", "-o", "{tmp}/no/such/dir/m.h"],
    ["compile", SLEEP, "-o", "{tmp}"],
    ["graph", SLEEP, "-o", "{tmp}/no/such/dir/g.dot"],
    ["graph", SLEEP, "--format", "dot", "-o", "{tmp}"],
    ["schema", "-o", "{tmp}/no/such/dir/s.json"],
    ["schema", "-o", "{tmp}"],
    ["compile", SLEEP, "-o", "{tmp}/" + "x" * 300 + ".json"],
])
def test_bad_output_paths_are_usage_errors(tmp_path, args):
    code, out, err = run_cli(*[str(a).replace("{tmp}", str(tmp_path)) for a in args])
    assert code == 2 and "Traceback" not in err and err.count("\n") <= 4, err
    assert sorted(p.name for p in tmp_path.iterdir()) == []      # nothing left behind


def test_outputs_are_written_atomically(tmp_path):
    from endocrine.outputs import atomic_output
    target = tmp_path / "out.txt"
    target.write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_output(target) as tmp:
            tmp.write_text("half")
            raise RuntimeError("killed while writing")
    assert target.read_text() == "old" and [p.name for p in tmp_path.iterdir()] == ["out.txt"]
    code, _, _ = run_cli("schema", "-o", target)
    assert code == 0 and json.loads(target.read_text())["title"] and oct(target.stat().st_mode)[-3:] != "600"


def test_run_refuses_to_write_a_trace_onto_its_model(tmp_path):
    m = tmp_path / "m.endo"
    m.write_text(SLEEP.read_text())
    before = m.read_text()
    code, _, err = run_cli("run", m, "--scenario", "ch4/octagon", "--ticks", "10", "--trace", m)
    assert code == 2 and "--trace" in err and "input of this command" in err
    code, _, err = run_cli("run", m, "--scenario", "ch4/octagon", "--ticks", "10", "--render", tmp_path)
    assert code == 2 and "--render" in err and "folder" in err
    code, _, err = run_cli("run", m, "--scenario", "ch4/octagon", "--ticks", "10", "--trace", tmp_path / "no/t.csv")
    assert code == 2 and "does not exist" in err
    assert m.read_text() == before and sorted(p.name for p in tmp_path.iterdir()) == ["m.endo"]


def test_negative_seed_is_a_usage_error():
    for cmd in (["run", SLEEP, "--scenario", "ch4/octagon"], ["verify", SLEEP],
                ["tune", SLEEP, "--scenario", "ch4/octagon", "--param", "gamma_A=0..1"]):
        code, _, err = run_cli(*cmd, "--seed", "-1")
        assert code == 2 and "--seed" in err and "Traceback" not in err


# ---- results databases ------------------------------------------------------------------------
@pytest.mark.parametrize("content", [b"this is not a database\n" * 10, b"", "sqlite-other"])
def test_stats_and_plot_on_a_file_that_is_not_a_results_database(tmp_path, content):
    db = tmp_path / "x.sqlite"
    if content == "sqlite-other":
        con = sqlite3.connect(db)
        con.execute("CREATE TABLE t (x)")
        con.commit()
        con.close()
    else:
        db.write_bytes(content)
    before = db.read_bytes()
    for cmd in (["stats", db], ["stats", db, "--consistency"], ["plot", db, "-o", tmp_path / "p.png"]):
        code, out, err = run_cli(*cmd)
        assert code == 1 and str(db) in err and "Traceback" not in err, (cmd, err)
        assert err.strip().count("\n") == 0
    assert db.read_bytes() == before and not (tmp_path / "p.png").exists()


EXP = """
name = "hostile"
replicates = 1
[[conditions]]
name = "c"
model = "{model}"
scenario = "ch4/octagon"
robots = {robots}
ticks = 20
"""


def test_experiment_with_zero_robots_is_refused(tmp_path):
    p = tmp_path / "exp.toml"
    p.write_text(EXP.format(model=SLEEP, robots="[0]"))
    code, _, err = run_cli("experiment", p, "--out", tmp_path / "out")
    assert code == 1 and "exp.toml:8" in err and "robots" in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_experiment_out_onto_a_file_is_refused(tmp_path):
    p = tmp_path / "exp.toml"
    p.write_text(EXP.format(model=SLEEP, robots="[2]"))
    code, _, err = run_cli("experiment", p, "--out", p)
    assert code == 2 and "--out" in err


def test_second_experiment_on_one_out_refuses(tmp_path):
    from endocrine.lab.experiment import ExperimentError, _claim
    out = tmp_path / "out"
    out.mkdir()
    held = _claim(out / "results.sqlite.lock")            # as if another run were going on
    try:
        with pytest.raises(ExperimentError, match="another experiment run"):
            _claim(out / "results.sqlite.lock")
        p = tmp_path / "exp.toml"
        p.write_text(EXP.format(model=SLEEP, robots="[2]"))
        code, _, err = run_cli("experiment", p, "--out", out)
        assert code == 1 and "another experiment run" in err and "--out" in err
        assert not (out / "results.sqlite").exists()
    finally:
        held.close()
    _claim(out / "results.sqlite.lock").close()           # released: the next run may go


# ---- runs: short, too big, NaN --------------------------------------------------------------
def test_run_shorter_than_one_sample_interval():
    code, out, err = run_cli("run", SLEEP, "--scenario", "ch4/octagon", "--ticks", "50", "--robots", "4",
                             "--json")
    assert code == 0, err
    rep = json.loads(out)["replicates"][0]
    assert rep["final"]["stop_tick"] == 50 and rep["series"]["tick"] == [50.0]


def test_swarm_too_big_for_the_start_region():
    code, _, err = run_cli("run", SLEEP, "--scenario", "ch4/octagon", "--robots", "100000", "--ticks", "10")
    assert code == 1 and "fits" in err and "not 100000" in err and "Traceback" not in err


NAN_MODEL = ('model nan host foraging\nmemory k: float = 5 { every: k - 1 }\n'
             'let r = sqrt(k)\noutput speed = clamp(r, 0, 50)\nstates { s: random_walk }\ninitial s\n')


def test_nan_while_running_is_an_error_with_its_location(tmp_path):
    p = stable_model(NAN_MODEL, "nan.endo")
    assert check_file(p).ok
    code, _, err = run_cli("run", p, "--scenario", "ch4/octagon", "--ticks", "50", "--robots", "3")
    assert code == 1 and "nan.endo:3" in err and "NaN" in err and "tick" in err and "robot" in err, err
    assert "Traceback" not in err
    exp = tmp_path / "exp.toml"
    exp.write_text(EXP.format(model=p, robots="[3]"))
    code, _, err = run_cli("experiment", exp, "--out", tmp_path / "out")
    assert code == 1 and "nan.endo:3" in err and "NaN" in err


def test_verify_reports_nan():
    from endocrine.backend.verify import _diff, verify
    assert _diff(np.array([np.nan, 1.0]), np.array([1.0, 1.0])) == np.inf
    assert _diff(np.array([np.nan, 1.0]), np.array([np.nan, 1.0])) == 0.0
    res = check_text(NAN_MODEL)
    rep = verify(res.model, "reference", robots=2, ticks=10)
    assert not rep.ok and "not a number" in rep.table() and "tick 6" in rep.table()


# ---- the suite itself ------------------------------------------------------------------------
def test_a_missing_golden_file_fails_and_is_not_written(tmp_path, monkeypatch):
    import conftest
    monkeypatch.setattr(conftest, "ROOT", tmp_path)
    missing = tmp_path / "golden" / "x.txt"
    with pytest.raises(pytest.fail.Exception, match="missing"):
        conftest.check_golden(missing, "text", update=False)
    assert not missing.exists()


def test_one_kernel_cache_for_the_session(kernel_cache):
    assert os.environ["ENDOCRINE_CACHE_DIR"] == str(kernel_cache) and kernel_cache.is_dir()


def test_output_to_a_device_is_written_not_replaced():
    code, _, err = run_cli("schema", "-o", "/dev/null")
    assert code == 0, err
    import stat
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)


def test_parameter_default_that_overflows():
    """Found by the fuzz campaign: such a default passed check and broke the C generator."""
    res = check_text("model m host foraging\nparam big = " + "2 ** (" * 12 + "5" + ")" * 12 +
                     "\nparam inf = 1e308 * 10\nparam ok = big + 1\n")
    assert [d.code for d in res.errors] == ["E512", "E512"]
    assert "'big'" in res.errors[0].message and "'inf'" in res.errors[1].message


def test_interval_of_a_division_by_an_undefined_range():
    """Found by the fuzz campaign: inf - inf in a divisor's range made check raise."""
    res = check_text("model m host foraging\ninput demand: float\n"
                     "let d = (demand * 1e308 * 10) - (demand * 1e308 * 10)\n"
                     "hormone h in 0..250 { decay 0.9 stimulus 1 / max(d, 1) }\noutput speed = h\n")
    assert "E999" not in codes(res)


def test_index_memory_starting_past_its_family():
    """Found by the fuzz campaign: a huge first member passed check and overflowed at init."""
    res = check_text("model m host foraging\nfamily area = { a, b }\n"
                     "memory t: area = 99999999999999999999999\nmemory u: area = 1\n")
    assert [d.code for d in res.errors] == ["E203"] and "2 members" in res.errors[0].message
