"""The back end's structure: targets come from entry points; modules import on their own."""
import subprocess
import sys
from importlib import metadata

import pytest

from endocrine.backend import registry
from conftest import run_cli


def test_targets_come_from_entry_points():
    eps = {ep.name: ep.value for ep in metadata.entry_points(group=registry.GROUP)}
    assert {"reference", "numba", "c"} <= set(eps)
    for name in eps:
        assert registry.get(name).name == name
    assert set(registry.names()) == set(eps) | set(registry.BUILTIN)


def test_cli_target_choices_are_the_registry():
    _, out, _ = run_cli("verify", "--help")
    for name in registry.runnable():
        assert name in out
    assert "argos" in registry.with_source() and "argos" not in registry.runnable()
    _, out, _ = run_cli("compile", "--help")
    for name in registry.with_source():
        assert name in out
    with pytest.raises(registry.UnknownTarget, match="targets are"):
        registry.get("fortran")


@pytest.mark.parametrize("module", ["endocrine.lang.builtins", "endocrine.backend.lowering", "endocrine.backend.numba",
                                    "endocrine.backend.c", "endocrine.backend.registry", "endocrine.backend.reference",
                                    "endocrine.backend.jax", "endocrine.backend.targets"])
def test_each_backend_module_imports_alone(module):
    """No circular imports: every module imports first, in a fresh interpreter."""
    res = subprocess.run([sys.executable, "-c", f"import {module}"], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
