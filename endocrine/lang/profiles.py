"""Host profiles: what a host (our simulator, ARGoS, a real robot) provides to a model.

A profile is a TOML file in ``endocrine/lang/profiles/`` validated by :class:`Profile`: the inputs a
host supplies (name, type, range), the outputs it accepts, the behaviours its state machine
can select, the families whose members it defines at run time, and whether it delivers
messages between robots. A model names its profile with ``host NAME``; ``endocrine check``
checks the model against it.

>>> p = load_profile("foraging")
>>> p.inputs["avoiding"].type
'bool'
>>> "idle" in p.behaviours
True
"""
from __future__ import annotations

import tomllib
from functools import lru_cache
from pathlib import Path
from typing import Optional

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

PROFILE_DIR = Path(__file__).resolve().parent / "profiles"


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class ValueSpec(_Strict):
    type: str = Field(description="bool, int, float, or the name of a family (an index into it)")
    range: Optional[tuple[float, float]] = None
    unit: Optional[str] = None
    doc: str = ""

    @field_validator("range")
    @classmethod
    def _ordered(cls, v):
        if v is not None and not v[0] <= v[1]:
            raise ValueError(f"range [{v[0]}, {v[1]}] is empty")
        return v


class FamilySpec(_Strict):
    doc: str = ""
    min_size: int = 1
    max_size: int = 64


class MessageSpec(_Strict):
    range_cm: float = 500.0
    max_neighbours: int = Field(100, description="upper bound on messages one robot receives per tick")
    distance: tuple[float, float] = (0.0, 500.0)
    line_of_sight: bool = True
    doc: str = ""


class Profile(_Strict):
    name: str
    doc: str = ""
    extends: Optional[str] = None
    inputs: dict[str, ValueSpec] = {}
    outputs: dict[str, ValueSpec] = {}
    behaviours: dict[str, str] = {}
    families: dict[str, FamilySpec] = {}
    messages: Optional[MessageSpec] = None


class ProfileError(Exception):
    pass


def available_profiles() -> list[str]:
    return sorted(p.stem for p in PROFILE_DIR.glob("*.toml"))


@lru_cache(maxsize=None)
def load_profile(name: str) -> Profile:
    """Load and validate a profile (with what it ``extends`` merged in); ProfileError if unknown."""
    return _load(name, ())


def _load(name: str, seen: tuple[str, ...]) -> Profile:
    if name in seen:
        raise ProfileError(f"host profile '{name}' extends itself (through {' -> '.join(seen)})")
    # only a name from the list is turned into a path (a 300-character name must not reach the
    # file system: OSError 'File name too long')
    if not name.isidentifier() or name not in available_profiles():
        raise ProfileError(f"unknown host profile '{name[:80]}{'...' if len(name) > 80 else ''}'")
    path = PROFILE_DIR / f"{name}.toml"
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
        prof = Profile.model_validate({"name": name, **data})
    except (tomllib.TOMLDecodeError, ValidationError) as e:
        raise ProfileError(f"host profile {path}: {e}") from None
    if prof.extends:
        parent = _load(prof.extends, seen + (name,))
        prof = Profile(
            name=prof.name, doc=prof.doc, extends=prof.extends,
            inputs={**parent.inputs, **prof.inputs}, outputs={**parent.outputs, **prof.outputs},
            behaviours={**parent.behaviours, **prof.behaviours},
            families={**parent.families, **prof.families},
            messages=prof.messages or parent.messages)
    return prof
