"""`endocrine reproduce --quick`: the report, the figures and results.json against its schema."""
import json
import re
import sqlite3

import jsonschema
import pytest

from endocrine.lab.experiment import ExperimentError
from endocrine.lab.reproduce import GA_QUICK, RESULTS_SCHEMA, saved_tuning, tuned_timer
from conftest import run_cli



@pytest.fixture(scope="module")
def ch4_quick(tmp_path_factory):
    """`endocrine reproduce ch4 --quick`, run once for this module's tests."""
    out = tmp_path_factory.mktemp("reproduce")
    code, _, err = run_cli("reproduce", "ch4", "--quick", "--out", out)
    assert code == 0, err
    return out


@pytest.mark.slow
def test_reproduce_ch4_quick(ch4_quick):
    tmp_path = ch4_quick
    res = json.loads((tmp_path / "ch4" / "results.json").read_text())
    jsonschema.validate(res, RESULTS_SCHEMA)
    assert res["quick"] is True and res["chapter"] == "ch4"
    # every swarm size compares the hormone system with its own GA-tuned timer, in both arenas
    pairs = {(c["study"], c["a"], c["b"], c["robots"]) for c in res["comparisons"]}
    assert ("octagon", "hormone", "timer_n5", 5) in pairs and ("octagon_dynamic", "hormone", "timer_n10", 10) in pairs
    for c in res["comparisons"]:
        assert c["metric"] == "energy_efficiency" and c["n_a"] == c["n_b"] == 3
    tuned = json.loads((tmp_path / "ch4" / "tuned_timer_octagon_5.json").read_text())
    assert set(tuned["best"]) == {"Th_A", "Th_S"}
    # the GA searches the whole run (spec section 2), and the report quotes the GA that ran
    assert tuned["settings"]["bounds"] == {"Th_A": [0.0, 1500.0], "Th_S": [0.0, 1500.0]}
    # the winner was chosen on fresh seeds, and the GA's simulations count in the chapter's work
    assert tuned["reevaluation"] and tuned["best"] == tuned["reevaluation"][0]["params"]
    ga_ticks = sum(json.loads(f.read_text())["robot_ticks"] for f in (tmp_path / "ch4").glob("tuned_timer_*.json"))
    assert ga_ticks > 0 and res["robot_ticks"] > ga_ticks
    report = (tmp_path / "ch4" / "report.md").read_text()
    assert "# Reproduction of ch4 (quick)" in report and "| robots | a | b |" in report
    assert "population 4, at most 1 generation, 1 trial" in report and "population 30" not in report
    summary = report.split("## Summary", 1)[1].split("Decisions", 1)[0]
    assert summary.count("| octagon | 5 | hormone vs timer_n5 |") == 1 and "| verdict |" in summary
    assert "Consistency of energy_efficiency" in report
    for line in report.splitlines():
        if line.startswith("!["):
            assert (tmp_path / "ch4" / line.split("(", 1)[1].rstrip(")")).is_file()
    # resumable: a second run runs nothing new and gives the same comparisons
    code, _, _ = run_cli("reproduce", "ch4", "--quick", "--out", tmp_path)
    again = json.loads((tmp_path / "ch4" / "results.json").read_text())
    assert code == 0 and again["comparisons"] == res["comparisons"] and again["robot_ticks"] == 0


@pytest.mark.slow
def test_plot_and_stats_of_an_existing_database(tmp_path, ch4_quick):
    db = ch4_quick / "ch4" / "octagon.sqlite"
    code, _, err = run_cli("plot", db, "--metric", "energy_efficiency", "-o", tmp_path / "box.png")
    assert code == 0 and (tmp_path / "box.png").read_bytes()[:4] == b"\x89PNG"
    code, _, err = run_cli("plot", db, "--metric", "items_delivered", "--over-time", "-o", tmp_path / "t.svg")
    assert code == 0 and "<svg" in (tmp_path / "t.svg").read_text()
    code, _, err = run_cli("plot", db, "--metric", "energy_eficiency", "-o", tmp_path / "x.png")
    assert code == 1 and "did you mean 'energy_efficiency'" in err
    code, _, err = run_cli("plot", db, "--metric", "zzz", "-o", tmp_path / "x.png")
    assert code == 1 and "metrics: " in err and "items_delivered" in err
    code, out, _ = run_cli("stats", db)
    assert code == 0 and "hormone" in out
    code, out, _ = run_cli("stats", db, "--consistency", "--json")
    rows = json.loads(out)
    assert code == 0 and {r["replicates"] for r in rows} == {3}
    assert [a["size"] for a in rows[0]["a_test_consistency"]] == [5, 50, 75, 100]


def test_comparisons_never_cross_swarm_sizes_and_degenerate_ones_are_flagged(tmp_path):
    """A comparison is only between the same swarm size; a missing partner is reported as
    missing; identical samples raise a flag and make `reproduce` exit 3."""
    import numpy as np
    from endocrine.lab.reproduce import Study, analyse, result_flags

    class FakeStore:
        def __init__(self, rows):
            self.rows = rows

        def finals(self):
            return self.rows

    rows = [{"condition": c, "robots": n, "energy_efficiency": v, "carrying_end_pct": 0.0, "blocked_pct": 1.0}
            for c, n, vals in (("hormone", 5, [1, 2, 3]), ("hormone", 10, [4, 5, 6]), ("timer_n5", 5, [1, 2, 3]))
            for v in vals]
    st = Study(name="s", title="t", exp=None, compare=[("hormone", "timer_n5", "energy_efficiency", True, 5),
                                                       ("hormone", "timer_n10", "energy_efficiency", True, 10)])
    comps = []
    analyse(st, FakeStore(rows), tmp_path, comps)
    by = {(c["robots"], c["b"]): c for c in comps}
    assert set(by) == {(5, "timer_n5"), (10, "timer_n10")}          # no hormone@10 against timer@5
    assert by[(5, "timer_n5")]["flags"] == ["identical samples"]
    assert by[(10, "timer_n10")]["better"] == "missing" and by[(10, "timer_n10")]["n_b"] == 0
    # carrying at the end counts only in runs that ran their full length (not stopped at a target)
    assert result_flags([1, 2, 3], [4, 5, 7], [{"carrying_end_pct": 40.0, "stop_tick": 90}], [], 5000, 5000) == []
    assert result_flags([1, 2, 3], [4, 5, 7], [{"carrying_end_pct": 40.0}], []) == \
        ["jam in a: median 40% of robots carrying at the end"]
    assert np.isfinite(by[(5, "timer_n5")]["median_b"])


@pytest.mark.slow
def test_reproduce_ch3_quick_compares_system1_at_its_sweep_optimum(tmp_path):
    code, _, err = run_cli("reproduce", "ch3", "--quick", "--out", tmp_path)
    assert code in (0, 3), err
    from endocrine.lab.reproduce import best_of_sweep
    best = best_of_sweep(tmp_path / "ch3" / "obstacles_th_b.sqlite", "Th_b", "mapped_points")
    con = sqlite3.connect(tmp_path / "ch3" / "obstacles.sqlite")
    params = {json.loads(p)["Th_b"] for (p,) in con.execute("SELECT params FROM replicates WHERE condition='system1'")}
    assert params == {best}
    report = (tmp_path / "ch3" / "report.md").read_text()
    assert f"optimum Th_b = {best:g}" in report
    # the scalability study has its numeric table
    assert "| condition | robots | n | median | lower quartile | upper quartile |" in report


def test_best_of_sweep_and_sweep_alarms(tmp_path):
    """best_of_sweep takes the highest median (the smaller value on a tie); a sweep whose every
    point gives its baseline's samples, and a metric that never moves, are flagged."""
    from endocrine.lab.reproduce import Study, analyse

    class FakeStore:
        def __init__(self, rows, series):
            self.rows, self.ser = rows, series

        def finals(self):
            return self.rows

        def series(self):
            return self.ser
    rows = [{"condition": f"D={v}", "robots": 10, "replicate": k, "mapped_points": 5.0} for v in (0, 300, 600)
            for k in range(3)]
    series = {(f"D={v}", 10): [[{"tick": 100, "mapped_points": 5.0}]] for v in (0, 300, 600)}
    st = Study(name="d", title="t", exp=None, boxes=["mapped_points"], sweep=("D", "D", 300, "mapped_points"))
    flags: list = []
    analyse(st, FakeStore(rows, series), tmp_path, [], flags)
    assert "d: every D of the sweep gives the same samples as D = 300" in flags
    assert "d: mapped_points never leaves 5 in any replicate" in flags


def test_flags_are_explained_only_where_a_known_cause_matches():
    from endocrine.lab.reproduce import explain_flag
    f = "speed_square: speed=40 vs static=40 (food_per_energy, 20 robots): identical samples"
    assert "D (Eq. 6.2) is negative" in explain_flag("ch6", f, False)
    assert explain_flag("ch5", f, False) is None                 # another chapter: not this cause
    jam = "octagon: hormone vs timer_n5 (energy_efficiency, 5 robots): jam in b: median 60% of robots carrying at the end"
    assert explain_flag("ch4", jam, True) and explain_flag("ch4", jam, False) is None
    # the cause found for one GA tuning of the old Chapter 4 model was dropped with that model
    # (issue 24): the same flag now is unexplained until a trace explains it again
    luck = ("octagon: the timer tuned for 20 robots scored 0.136 in the GA's trials, -0.0283 (median) on 10 fresh "
            "seeds and 0.0313 (median) in the experiment: the tuning does not hold beyond its trials")
    assert explain_flag("ch4", luck, False) is None


def test_a_tuned_timer_that_does_not_hold_beyond_its_trials_is_flagged(tmp_path):
    from endocrine.lab.reproduce import chapter4
    studies, _ = chapter4(True, None, tmp_path, 1)
    octagon = studies[0]
    for n, fit in ((5, 0.4), (10, 0.3)):         # what tuned_timer saves, with the winner's GA fitness
        (tmp_path / f"tuned_timer_octagon_{n}.json").write_text(json.dumps(
            {"settings": {}, "best": {"Th_A": 100.0, "Th_S": 200.0}, "generations": 1, "fitness": fit}))
    rows = [{"condition": "timer_n5", "energy_efficiency": v} for v in (0.39, 0.41, 0.40)] + \
           [{"condition": "timer_n10", "energy_efficiency": v} for v in (0.01, 0.02, 0.0)]
    flags = octagon.checks(tmp_path, rows)
    assert len(flags) == 1 and "tuned for 10 robots scored 0.3" in flags[0]


def test_report_only_runs_nothing_and_names_what_is_missing(tmp_path):
    code, out, err = run_cli("reproduce", "ch5", "--quick", "--report-only", "--out", tmp_path)
    assert code == 0, err
    report = (tmp_path / "ch5" / "report.md").read_text()
    assert report.startswith("# Reproduction of ch5 (quick) (partial)")
    assert "no results yet: two_area, two_area_swap, three_area" in report
    res = json.loads((tmp_path / "ch5" / "results.json").read_text())
    assert res["robot_ticks"] == 0 and res["comparisons"] == [] and "two_area" in res["not_run"]
    assert not list((tmp_path / "ch5").glob("*.sqlite"))        # nothing was run or created


@pytest.mark.slow
def test_report_only_reads_an_existing_reproduction(tmp_path, ch4_quick):
    before = json.loads((ch4_quick / "ch4" / "results.json").read_text())
    code, _, err = run_cli("reproduce", "ch4", "--quick", "--report-only", "--out", ch4_quick)
    after = json.loads((ch4_quick / "ch4" / "results.json").read_text())
    assert code == 0, err
    assert after["comparisons"] == before["comparisons"] and after["not_run"] == [] and after["robot_ticks"] == 0


def test_over_time_reports_the_first_significant_sample_and_the_peak(tmp_path):
    """Study.over_time (Chapter 5, issue 24 item 4): a and b are compared per sample with the
    end comparison's rank-sum test; here a pulls ahead from the third sample on."""
    from endocrine.lab.reproduce import Study, over_time_lines
    ser = {("a", 14): [[{"tick": 100 * (i + 1), "m": k + (10 * i if i >= 2 else 0)} for i in range(5)]
                       for k in range(10)],
           ("b", 14): [[{"tick": 100 * (i + 1), "m": k} for i in range(5)] for k in range(10)]}
    st = Study("s", "S", None, compare=[("a", "b", "m", True)], over_time=True)
    text = "\n".join(over_time_lines(st, ser, tmp_path))
    assert "a is significantly better first at 30 s" in text and "at 3 of 5 samples (b better at 0)" in text
    assert "Peak of a: median 44.5 at 50 s" in text
    assert (tmp_path / "s_m_a_vs_b_n14_over_time.png").is_file()


def test_over_time_states_the_ticks_asked_for():
    """Study.at_ticks (Chapter 3's mapping near the start, Figure 3.9: tick 1000)."""
    from endocrine.lab.reproduce import Study, over_time_lines
    ser = {("a", 10): [[{"tick": 100 * (i + 1), "m": k + (10 * i if i >= 2 else 0)} for i in range(5)]
                       for k in range(10)],
           ("b", 10): [[{"tick": 100 * (i + 1), "m": k} for i in range(5)] for k in range(10)]}
    st = Study("s", "S", None, compare=[("a", "b", "m", True)], over_time=True, at_ticks=(100, 400, 700))
    text = "\n".join(over_time_lines(st, ser))
    assert "m at tick 100, a vs b: median 4.5 against 4.5, p = 1, A = 0.50, better: neither." in text
    assert "m at tick 400, a vs b: median 34.5 against 4.5" in text and "better: a." in text
    assert "m at tick 700, a vs b: not sampled." in text


@pytest.mark.parametrize("text, why", [
    ('{"best": ', "JSONDecodeError"),
    ("[1, 2]", "a JSON list, not an object"),
    ('{"best": {"Th_A": "x", "Th_S": 1}, "settings": {}, "generations": 1}', "finite Th_A and Th_S"),
    ('{"best": {"Th_A": NaN, "Th_S": 1}, "settings": {}, "generations": 1}', "finite Th_A and Th_S"),
    ('{"best": {"Th_A": 1, "Th_S": 1}, "generations": 1}', "no 'settings' object"),
    ('{"best": {"Th_A": 1, "Th_S": 1}, "settings": {}, "generations": -1}', "'generations'"),
    ('{"best": {"Th_A": 1, "Th_S": 1}, "settings": {}, "generations": 1, "ga_fitness": "high"}', "'ga_fitness'"),
    ('{"best": {"Th_A": 1, "Th_S": 1}, "settings": {}, "generations": 1, "reevaluation": [{}]}', "'reevaluation'"),
])
def test_a_saved_ga_tuning_that_is_not_one_is_refused_naming_the_file_and_left_alone(tmp_path, text, why):
    """A reproduction folder's tuned_timer_*.json (cut short by a full disk, or edited) stops
    the chapter with one line naming the file, before any GA runs, and is not overwritten."""
    f = tmp_path / "tuned_timer_octagon_5.json"
    f.write_text(text)
    with pytest.raises(ExperimentError, match=f"tuned_timer_octagon_5.json: not a GA tuning .*{re.escape(why)}"):
        tuned_timer(tmp_path, "octagon", 5, 100, GA_QUICK, 1)
    assert f.read_text() == text
    assert saved_tuning(tmp_path / "absent.json") is None
