"""Where compiled kernels are kept: ``$ENDOCRINE_CACHE_DIR/kernels`` (default ``~/.cache/endocrine``)."""
from __future__ import annotations

import os
from pathlib import Path


def cache_dir() -> Path:
    d = Path(os.environ.get("ENDOCRINE_CACHE_DIR") or Path.home() / ".cache" / "endocrine") / "kernels"
    d.mkdir(parents=True, exist_ok=True)
    return d
