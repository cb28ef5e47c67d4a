import os
import tempfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
FIXTURES = ROOT / "tests" / "fixtures"
MODELS = sorted((ROOT / "models").rglob("*.endo"))


def pytest_addoption(parser):
    parser.addoption("--update-golden", action="store_true", help="rewrite golden files from current output")


def test_kernel_cache_dir() -> Path:
    """The one kernel cache every test session shares, kept between sessions.

    ``ENDOCRINE_TEST_CACHE_DIR`` chooses it (point it at an empty folder to time a cold run);
    otherwise ``.test-kernel-cache`` in the checkout, or a folder in the temp directory when
    the checkout is read-only. The cache key covers the IR, the code generator and the
    versions of endocrine, Numba, NumPy and Python, so a stale entry is never used.
    """
    chosen = os.environ.get("ENDOCRINE_TEST_CACHE_DIR")
    if chosen:
        return Path(chosen)
    here = ROOT / ".test-kernel-cache"
    try:
        here.mkdir(exist_ok=True)
        probe = here / ".probe"
        probe.write_text("")
        probe.unlink()
        return here
    except OSError:
        return Path(tempfile.gettempdir()) / f"endocrine-test-kernels-{os.getuid()}"


test_kernel_cache_dir.__test__ = False


@pytest.fixture(scope="session", autouse=True)
def kernel_cache():
    """One persistent kernel cache for the whole session (see :func:`test_kernel_cache_dir`)."""
    path = test_kernel_cache_dir()
    path.mkdir(parents=True, exist_ok=True)
    old = os.environ.get("ENDOCRINE_CACHE_DIR")
    os.environ["ENDOCRINE_CACHE_DIR"] = str(path)
    yield path
    if old is None:
        os.environ.pop("ENDOCRINE_CACHE_DIR", None)
    else:
        os.environ["ENDOCRINE_CACHE_DIR"] = old


# Models whose per-model tests (a kernel or C compile each) run in the default suite: one per
# chapter's kind of model (single system, messages and families, composition), plus the
# fixtures that exercise messages, families, helpers and memories. Every model runs with -m slow.
CORE_MODELS = {"sleep", "hibas", "system2", "pref_speed", "messages_and_families", "helpers_and_memory"}


def every_model(paths):
    """``paths`` as parameters: the core ones in the default suite, the others marked slow."""
    return [pytest.param(p, id=p.stem, marks=() if p.stem in CORE_MODELS else pytest.mark.slow) for p in paths]


@pytest.fixture
def update_golden(request):
    return request.config.getoption("--update-golden")


def stable_model(text: str, name: str = "m.endo") -> Path:
    """A model file at a path that stays the same between test sessions (in the session's
    kernel cache): the IR holds the file name, so the persistent cache then serves its kernel."""
    import hashlib
    folder = Path(os.environ["ENDOCRINE_CACHE_DIR"]) / "test-models" / hashlib.sha256(text.encode()).hexdigest()[:16]
    folder.mkdir(parents=True, exist_ok=True)
    p = folder / name
    if not p.exists() or p.read_text() != text:
        p.write_text(text)
    return p


def check_golden(path: Path, text: str, update: bool) -> None:
    """Compare ``text`` with a golden file. A missing golden file is a failure, never written
    silently: ``--update-golden`` writes it."""
    if update:
        path.write_text(text)
        return
    if not path.exists():
        pytest.fail(f"golden file {path.relative_to(ROOT)} is missing; run pytest --update-golden to create it")
    assert text == path.read_text(), f"{path.name} changed; rerun with --update-golden if intended"


#: an experiment file of one condition: Chapter 4's sleep model, 2 robots, 5 ticks (the hostile batches
#: edit it into what they refuse)
ONE_CONDITION_EXP = f'''name = "e"
replicates = 1
seed = 1
[[conditions]]
name = "c"
model = "{ROOT / "models" / "ch4" / "sleep.endo"}"
scenario = "ch4/octagon"
robots = [2]
ticks = 5
'''


def edit(text: str, **replace) -> str:
    """``text`` with each ``old=new`` replacement made; each ``old`` must be there (a fixture text
    that changed under a test fails here, not as a test that quietly tests nothing)."""
    for old, new in replace.items():
        assert old in text, old
        text = text.replace(old, new)
    return text


def no_traceback(*texts) -> None:
    """No Python traceback in any of the outputs (stdout, stderr, a log)."""
    for t in texts:
        assert "Traceback" not in t, t[-2000:]


def sql(path, *statements) -> None:
    """Run SQL statements on an SQLite file and commit (to damage a results database on purpose)."""
    import sqlite3
    con = sqlite3.connect(path)
    try:
        for s in statements:
            con.execute(s)
        con.commit()
    finally:
        con.close()


def run_cli(*args, input=None):
    """Run the CLI in-process through click's runner; returns (exit code, stdout, stderr)."""
    from click.testing import CliRunner
    from endocrine.lab.cli import main
    runner = CliRunner()
    res = runner.invoke(main, [str(a) for a in args], input=input, catch_exceptions=False)
    return res.exit_code, res.stdout, res.stderr


@pytest.fixture
def figures(monkeypatch):
    """Every matplotlib figure saved while the test runs (savefig still writes the file)."""
    from matplotlib.figure import Figure
    saved = []
    original = Figure.savefig

    def savefig(self, *a, **kw):
        saved.append(self)
        return original(self, *a, **kw)
    monkeypatch.setattr(Figure, "savefig", savefig)
    return saved
