"""Locate data shipped with the package (grammar, models, host profiles).

In a wheel, ``grammars/`` and ``models/`` are installed inside the package
(``endocrine/grammars``, ``endocrine/models``); in a source checkout they sit at the top
of the repository, next to the package.
"""
from __future__ import annotations

from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent


def data_dir(name: str) -> Path:
    """``grammars``, ``models`` or ``profiles``: the installed copy, else the checkout's."""
    inside = PACKAGE_DIR / name
    if inside.is_dir():
        return inside
    beside = PACKAGE_DIR.parent / name
    if beside.is_dir():
        return beside
    raise FileNotFoundError(f"endocrine data folder '{name}' is missing from the installation")


def grammar_path() -> Path:
    return data_dir("grammars") / "endo.lark"


def models_dir() -> Path:
    return data_dir("models")
