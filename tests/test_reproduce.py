"""`endocrine reproduce --quick`: the report, the figures and results.json against its schema."""
import json

import jsonschema
import pytest

from endocrine.sim.reproduce import RESULTS_SCHEMA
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
    assert set(tuned) == {"Th_A", "Th_S"}
    report = (tmp_path / "ch4" / "report.md").read_text()
    assert "# Reproduction of ch4 (quick)" in report and "| robots | a | b |" in report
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
    from endocrine.sim.reproduce import Study, analyse, result_flags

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
    assert result_flags([1, 2, 3], [4, 5, 7], [{"carrying_end_pct": 40.0}], []) == \
        ["jam in a: median 40% of robots carrying at the end"]
    assert np.isfinite(by[(5, "timer_n5")]["median_b"])
