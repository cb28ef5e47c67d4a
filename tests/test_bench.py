"""`endocrine bench --workload` and the Mesa version of the Chapter 4 task (benchmarks/mesa_ch4.py).
The speed figures themselves are measured by the benchmarks (docs/performance.md), not here."""
import math
import sys

import pytest

from conftest import ROOT, run_cli

sys.path.insert(0, str(ROOT / "benchmarks"))


def test_bench_refuses_an_unknown_workload():
    code, _, err = run_cli("bench", "--workload", "ch9-busy", "--robots", 3, "--ticks", 10)
    assert code == 2
    assert "'ch9-busy' is not one of 'default', 'ch4-active', 'hibas'" in err


def test_bench_workload_fixes_its_own_model():
    code, _, err = run_cli("bench", "--workload", "hibas", "--model", "models/ch4/sleep.endo", "--robots", 3)
    assert code == 2 and "--workload hibas runs ch5/hibas.endo in ch5/two_area" in err


@pytest.mark.parametrize("workload", ["ch4-active", "hibas"])
def test_bench_runs_an_active_workload(workload):
    code, out, err = run_cli("bench", "--workload", workload, "--robots", 4, "--robots", 6, "--ticks", 30)
    assert code == 0, err
    rows = [line.split() for line in out.splitlines() if "robot-ticks/s" in line]
    assert [r[0] for r in rows] == ["4", "6"] and all(r[2] == "30" for r in rows)     # never stopped early
    assert all(float(r[4]) > 0 for r in rows)
    assert "peak RSS" in out and "B/robot" in out and "scaling exponent" in out
    assert f"workload {workload}:" in err


def test_the_active_workloads():
    """ch4-active: the timer model with Th_A at its maximum (no retreat, so no rest, within
    100,000 ticks), items replaced, no early stop, the 8 m octagon taken for 20 robots."""
    from endocrine.lab.sim_commands import workload
    ctl, sc = workload("ch4-active")
    assert ctl.model.name == "sleep_timer" and ctl.params["Th_A"] == 100000
    assert sc.stop == "never" and sc.items.respawn and sc.robots.count == 20 and sc.boundary.octagon[2] == 8.0
    ctl, sc = workload("hibas")
    assert ctl.layout.E and sc.stop == "never" and sc.items.respawn and sc.robots.count == 20


def test_the_active_ch4_swarm_does_not_rest():
    from endocrine.lab.sim_commands import workload
    from endocrine.sim.runner import Simulation
    ctl, sc = workload("ch4-active")
    r = Simulation(ctl, sc, robots=20, ticks=3000).run_replicate(0, 3)
    assert r.stop_tick == 3000 and r.jam["time:rest"] == 0.0 and r.jam["time:retreat"] == 0.0
    assert r.delivered > 0


def test_mesa_version_does_the_task():
    pytest.importorskip("mesa", reason="mesa is in the optional 'bench' extra (pip install -e '.[bench]')")
    import mesa_ch4
    m = mesa_ch4.build_model_class()(robots=20, seed=1)
    start = [r.pos for r in m.robots]
    for _ in range(300):
        m.step()
    pos = [r.pos for r in m.robots]
    assert sum(math.dist(a, b) > 0.3 for a, b in zip(start, pos)) >= 10          # the swarm moves
    assert all(mesa_ch4.in_octagon(x, y, mesa_ch4.RADIUS - 1e-9) for x, y in pos)  # inside, off the walls
    gaps = [math.dist(p, q) for i, p in enumerate(pos) for q in pos[i + 1:]]
    assert min(gaps) >= 2 * mesa_ch4.RADIUS - 1e-9                                # bodies never overlap
    assert {r.state for r in m.robots} <= {"search", "approach", "carry"}          # Th_A: no retreat, no rest
    assert any(r.state != "search" for r in m.robots) or m.delivered > 0
    assert sum(r.energy for r in m.robots) > 0


def test_bench_ch3_runs_whole_sweep_point_replicates():
    # the Chapter 3 workload: the maze's Th_b sweep point at its 10 robots, 10 replicates
    code, out, err = run_cli("bench", "--workload", "ch3", "--ticks", 20)
    assert code == 0, err
    rows = [line.split() for line in out.splitlines() if "robot-ticks/s" in line]
    assert len(rows) == 1 and rows[0][0] == "10" and rows[0][2] == "200"      # 10 x 20 ticks, none stopped
    assert "(10 replicates)" in out and "stopped" not in out
    assert "workload ch3: dispersion_system1 in maze" in err
