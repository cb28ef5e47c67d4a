from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
FIXTURES = ROOT / "tests" / "fixtures"
MODELS = sorted((ROOT / "models").rglob("*.endo"))


def pytest_addoption(parser):
    parser.addoption("--update-golden", action="store_true", help="rewrite golden files from current output")


@pytest.fixture
def update_golden(request):
    return request.config.getoption("--update-golden")


def run_cli(*args, input=None):
    """Run the CLI in-process through click's runner; returns (exit code, stdout, stderr)."""
    from click.testing import CliRunner
    from endocrine.cli import main
    runner = CliRunner()
    res = runner.invoke(main, [str(a) for a in args], input=input, catch_exceptions=False)
    return res.exit_code, res.stdout, res.stderr
