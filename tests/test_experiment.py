"""Experiments: validation, resume after a kill, the Dask path equal to the local one."""
import json
import os
import signal
import sqlite3
import subprocess
import sys
import time

import pytest

from endocrine.lab.experiment import ExperimentError, Store, load, run_experiment, validate
from conftest import ROOT, run_cli

EXP = """
name = "small"
replicates = {reps}
seed = 3
[[conditions]]
name = "hormone"
model = "{root}/models/ch4/sleep.endo"
scenario = "ch4/octagon"
robots = [4]
ticks = {ticks}
[[sweeps]]
name = "gamma"
model = "{root}/models/ch4/sleep.endo"
scenario = "ch4/octagon"
param = "gamma_A"
values = [0.1, 0.4]
robots = [4]
ticks = {ticks}
"""



def write(tmp_path, reps=2, ticks=300, text=None):
    p = tmp_path / "exp.toml"
    p.write_text(text or EXP.format(reps=reps, root=ROOT, ticks=ticks))
    return p


def content(db):
    con = sqlite3.connect(db)
    reps = con.execute("SELECT job, condition, robots, params, replicate, seed, final FROM replicates ORDER BY job").fetchall()
    samples = con.execute("SELECT job, sample, tick, metrics FROM samples ORDER BY job, sample").fetchall()
    return reps, samples


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """The small experiment (2 replicates, 300 ticks) run once for the tests that read it."""
    tmp = tmp_path_factory.mktemp("small")
    p = write(tmp)
    res = run_experiment(p, tmp / "out")
    return p, tmp / "out", res


def test_runs_resumes_and_never_duplicates(small):
    p, out, res = small
    assert (res["jobs"], res["ran"]) == (6, 6)             # 3 conditions x 1 size x 2 replicates
    tmp_path = out.parent
    again = run_experiment(p, tmp_path / "out")
    assert (again["ran"], again["skipped"]) == (0, 6)
    reps, samples = content(tmp_path / "out" / "results.sqlite")
    assert len(reps) == 6 and len({r[0] for r in reps}) == 6
    assert len(samples) == 6 * 3                             # 300 ticks, a sample every 100
    assert {r[1] for r in reps} == {"hormone", "gamma=0.1", "gamma=0.4"}
    meta = dict(sqlite3.connect(tmp_path / "out" / "results.sqlite").execute("SELECT * FROM meta").fetchall())
    assert "endocrine" in meta and json.loads(meta["experiment"])["name"] == "small"


def test_same_numbers_as_endocrine_run(small):
    rows = Store(small[1] / "results.sqlite").finals()
    code, out, _ = run_cli("run", ROOT / "models/ch4/sleep.endo", "--scenario", "ch4/octagon", "--robots", "4", "--ticks", "300",
                           "--seed", "3", "--trials", "2", "--json")
    runs = json.loads(out)["replicates"]
    mine = [r for r in rows if r["condition"] == "hormone"]
    for r, ref in zip(mine, runs):
        assert r["energy"] == ref["final"]["energy"] and r["items_delivered"] == ref["final"]["items_delivered"]


@pytest.mark.slow
def test_resume_after_kill(tmp_path):
    p = write(tmp_path, reps=6, ticks=2000)
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    cmd = [sys.executable, "-m", "endocrine.lab.cli", "experiment", str(p), "--out", str(out)]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    db = out / "results.sqlite"
    deadline = time.time() + 240
    n = 0
    while time.time() < deadline:
        if db.exists():
            try:
                n = sqlite3.connect(db, timeout=1).execute("SELECT COUNT(*) FROM replicates").fetchone()[0]
            except sqlite3.OperationalError:
                n = 0
            if n >= 2:
                break
        time.sleep(0.2)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert 2 <= n < 18, "the experiment should have been interrupted part way"
    reps, _ = content(db)
    killed_at = len(reps)
    res = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    reps, samples = content(db)
    assert len(reps) == 18 and len({r[0] for r in reps}) == 18
    assert len(samples) == 18 * 20 and len({(s[0], s[1]) for s in samples}) == 18 * 20
    assert f"{18 - killed_at} replicates run, {killed_at} already stored" in res.stdout
    # and the resumed database equals an uninterrupted run
    run_experiment(p, tmp_path / "clean")
    assert content(tmp_path / "clean" / "results.sqlite") == (reps, samples)


@pytest.mark.slow
def test_dask_local_cluster_equals_local_run(tmp_path, small):
    distributed = pytest.importorskip("distributed")
    p, local, _ = small
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None) as cluster:
        res = run_experiment(p, tmp_path / "dask", scheduler=cluster.scheduler_address)
    assert res["ran"] == 6
    assert content(local / "results.sqlite") == content(tmp_path / "dask" / "results.sqlite")


def test_validation_names_the_problem(tmp_path):
    text = EXP.format(reps=2, root=ROOT, ticks=100).replace('param = "gamma_A"', 'param = "gama_A"')
    exp, base = load(write(tmp_path, text=text))
    problems = validate(exp, base)
    assert any("no parameter 'gama_A'; did you mean 'gamma_A'?" in x for x in problems)
    text = EXP.format(reps=2, root=ROOT, ticks=100).replace('scenario = "ch4/octagon"', 'scenario = "ch4/octogon"', 1)
    exp, base = load(write(tmp_path, text=text))
    assert any("unknown scenario 'ch4/octogon'" in x for x in validate(exp, base))
    with pytest.raises(ExperimentError, match="replicates"):
        load(write(tmp_path, text='name = "x"\nreplicates = 0\n[[conditions]]\nname="a"\nmodel="m"\nscenario="s"\n'))
    code, _, err = run_cli("experiment", write(tmp_path, text=EXP.format(reps=1, root=ROOT, ticks=10)
                                                .replace('"gamma_A"', '"gama_A"')), "--out", tmp_path / "o")
    assert code == 1 and "did you mean 'gamma_A'" in err


def test_stats_command(small):
    db = small[1] / "results.sqlite"
    code, out, _ = run_cli("stats", db, "--metric", "energy", "--json")
    rows = json.loads(out)
    assert code == 0 and len(rows) == 3 and {r["n_a"] for r in rows} == {2}
    code, _, err = run_cli("stats", db, "--metric", "enrgy")
    assert code == 1 and "did you mean 'energy'" in err


STOPPING = """
name = "stopping"
replicates = 12
seed = 3
[stop_when_consistent]
metric = "{metric}"
min_replicates = 4
block = 4
threshold = {threshold}
[[conditions]]
name = "hormone"
model = "{root}/models/ch4/sleep.endo"
scenario = "ch4/octagon"
robots = [4]
ticks = 400
"""


@pytest.mark.slow   # 35 s: the largest test of the default suite
def test_stopping_when_consistent_runs_fewer_replicates_and_is_deterministic(tmp_path):
    """With a loose threshold (30% of the mean) energy is consistent early; with 5% the item
    count of these short runs is not and runs to the maximum; workers never change which
    replicates ran."""
    from endocrine.lab.experiment import consistent
    runs = {}
    thresholds = {"energy": 0.3, "items_delivered": 0.05}
    for metric in ("energy", "items_delivered"):
        for workers in (1, 2):
            p = tmp_path / f"{metric}{workers}.toml"
            p.write_text(STOPPING.format(metric=metric, root=ROOT, threshold=thresholds[metric]))
            res = run_experiment(p, tmp_path / f"out_{metric}_{workers}", workers=workers)
            rows = Store(tmp_path / f"out_{metric}_{workers}" / "results.sqlite", readonly=True).finals()
            runs[(metric, workers)] = (res["replicates"], [(r["replicate"], r[metric]) for r in rows])
        assert runs[(metric, 1)] == runs[(metric, 2)]
    (reps_e, rows_e), (reps_i, rows_i) = runs[("energy", 1)], runs[("items_delivered", 1)]
    # what ran is exactly what the rule says: stop at the first block whose values are consistent
    for reps, rows, thr in ((reps_e, rows_e, 0.3), (reps_i, rows_i, 0.05)):
        n = reps["hormone@4"]
        vals = [v for _, v in sorted(rows)]
        assert len(vals) == n and n in (4, 8, 12)
        assert consistent(vals[:n], thr) or n == 12
        for m in range(4, n, 4):
            assert not consistent(vals[:m], thr)
    assert reps_e["hormone@4"] < 12 and reps_i["hormone@4"] == 12
    # a condition without explicit swarm sizes (the scenario's count) stops the same way
    p = tmp_path / "default_size.toml"
    p.write_text(STOPPING.format(metric="energy", root=ROOT, threshold=0.2).replace("robots = [4]\n", ""))
    res = run_experiment(p, tmp_path / "out_default", workers=1)
    assert res["replicates"]["hormone@None"] < 12


def test_stopping_metric_is_validated(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text(STOPPING.format(metric="energy_eficiency", root=ROOT, threshold=0.05))
    exp, base = load(p)
    assert any("did you mean 'energy_efficiency'" in m for m in validate(exp, base))


@pytest.mark.parametrize("path", sorted((ROOT / "examples" / "experiments").glob("*.toml")), ids=lambda p: p.name)
def test_example_experiments_load_and_validate(path):
    """The experiment files under examples/ name models, scenarios and parameters that exist."""
    exp, base = load(path)
    assert validate(exp, base) == []
