"""Packaging: the simulator is installed as ``endocrine.sim``; nothing imports a top-level ``sim``."""
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TOP_LEVEL_SIM = re.compile(r"^\s*(from\s+sim(\.|\s)|import\s+sim(\.|\s|$))", re.M)


def test_no_top_level_sim_imports():
    offenders = [str(p.relative_to(ROOT)) for d in ("endocrine", "sim", "tests", "benchmarks", "examples")
                 for p in (ROOT / d).rglob("*.py") if TOP_LEVEL_SIM.search(p.read_text(encoding="utf-8"))]
    assert offenders == []


def test_simulator_is_inside_the_endocrine_namespace():
    import endocrine.sim.runner as runner
    assert runner.__name__ == "endocrine.sim.runner"
    assert Path(runner.__file__).parent.name == "sim"


def test_the_wheel_maps_sim_into_endocrine():
    text = (ROOT / "pyproject.toml").read_text()
    assert 'packages = ["endocrine"]' in text and '"sim" = "endocrine/sim"' in text
