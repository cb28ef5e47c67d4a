"""What the simulator provides to a model, declared once.

Every input the simulator computes, every output it reads, every behaviour it runs and the
range-and-bearing message channel are declared here, each with its type, unit, range and
meaning, and with the host profiles (``host NAME`` in a model) that offer it. Everything else
is derived from this module:

* the profile TOML files the checker reads (``endocrine/lang/profiles/*.toml``) are written by
  ``python -m endocrine.sim.host --write`` and a test fails when they differ from what this module says;
* the engine's input rows, output slots and behaviour ids (:data:`HOST_INPUTS`,
  :data:`HOST_OUTPUTS`, :data:`BEHAVIOURS`) are these names, in this order;
* the simulator checks a model through the same profile ``endocrine check`` uses.

>>> "collision" in HOST_INPUTS and "idle" in BEHAVIOURS
True
>>> profile_names()
['foraging', 'foraging_areas', 'mapping']
"""
from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class Value:
    name: str
    type: str                      # bool, int, float, or a family name (an index into it)
    doc: str
    profiles: tuple[str, ...]
    unit: str | None = None
    range: tuple[float, float] | None = None


@dataclass(frozen=True)
class Behaviour:
    """A behaviour the engine runs: its function is ``fn`` ("module:function", compiled with
    ``sim.engine.behaviours.behaviour``), by default the function of its name in
    :mod:`sim.engine.behaviours`; its id is its index in :data:`BEHAVIOURS`."""
    name: str
    doc: str
    profiles: tuple[str, ...]
    fn: str | None = None


@dataclass(frozen=True)
class Profile:
    name: str
    doc: str
    comment: str
    extends: str | None = None
    families: tuple[tuple[str, str, int, int], ...] = ()   # (name, doc, min_size, max_size)
    messages: bool = False


#: the range-and-bearing channel (foot-bot RAB: line of sight); the engine keeps at most
#: MAX_NEIGHBOURS messages per robot per tick, the nearest first
RAB_RANGE_CM = 500.0
MAX_NEIGHBOURS = 100
MESSAGE_DOC = "range-and-bearing: line of sight, 5 m; distance in cm, bearing in radians (positive = left)"

PROFILES = (
    Profile("foraging", "Foraging host: items seen within 2 m, one carried at a time, a nest region; no messages.",
            "Chapter 4 (and Chapter 6 single-area systems): foraging from a nest, no communication."),
    Profile("foraging_areas", "Foraging in several areas of different floor type, with range-and-bearing messages.",
            "Chapter 5 (HIBAS) and the Chapter 6 amalgamation: several foraging areas, RAB messages.",
            extends="foraging",
            families=(("area", "the foraging areas of the arena (their number comes from the scenario)", 1, 16),),
            messages=True),
    Profile("mapping", "Mapping host: proximity sensing, range-and-bearing messages, differential drive, wall following.",
            "Chapter 3: dispersion and mapping with explicit motor control (foot-bot-like robots).", messages=True),
)

F, FA, M = ("foraging",), ("foraging_areas",), ("mapping",)

INPUTS = (
    Value("avoiding", "bool", "the robot is avoiding an obstacle or a robot this tick: something within the "
          "scenario's avoid_range (50 cm) makes it turn away (sensors.avoid_range)", F),
    Value("collision", "bool", "the proximity sensors detect something this tick: a wall or a robot within the "
          "scenario's contact_range (10 cm, the foot-bot's proximity ring)", F),
    Value("item_visible", "bool", "a free item is seen within 2 m with line of sight", F),
    Value("holding", "bool", "the robot carries an item", F),
    Value("at_nest", "bool", "the robot is inside the nest region (its centre on the nest floor)", F),
    Value("delivered", "bool", "the robot deposited an item at the nest this tick", F),
    Value("picked_up", "bool", "the robot picked up an item this tick", F),
    Value("demand", "float", "D(t) = I_T/t_T - (I_c+1)/t (Eq. 6.2), items per second or per tick (the scenario's "
          "demand.time_unit); meaningful while at the nest",
          F, range=(-100.0, 100.0)),
    Value("speed_now", "float", "the robot's actual speed", F, unit="cm/s", range=(0.0, 60.0)),
    Value("floor", "area", "the area whose floor the robot is on (when outside the nest)", FA),
    Value("in_area", "bool", "the robot is inside some foraging area (not in the nest)", FA),
    Value("obstacle", "bool", "a non-robot obstacle (a wall) is within the scenario's avoid_range (50 cm)", M),
    Value("swarm_size", "int", "N, the number of robots in the swarm (Eq. 3.3)", M, range=(1.0, 1000.0)),
    Value("area_demand", "float", "D(t) of Eq. 6.2 for one area (Section 6.4.2): I_c counts only the items taken "
          "from the area the robot's target_area output names (the swarm-wide demand without that output), "
          "I_T is the scenario's demand.area_target share of the target; meaningful while at the nest",
          FA, range=(-100.0, 100.0)),
)

OUTPUTS = (
    Value("speed", "float", "commanded forward speed (Chapter 6); hosts without speed control ignore it", F,
          unit="cm/s", range=(0.0, 60.0)),
    Value("left_wheel", "float", "left wheel command as a fraction of full speed (used by behaviour hormone_steer)",
          M, range=(0.0, 1.0)),
    Value("right_wheel", "float", "right wheel command as a fraction of full speed (used by behaviour hormone_steer)",
          M, range=(0.0, 1.0)),
    Value("target_area", "area", "the area behaviour go_to_area drives to", FA),
)

BEHAVIOUR_DECLS = (
    Behaviour("random_walk", "search: random walk with obstacle and robot avoidance", F + M),
    Behaviour("approach_item", "drive to the nearest visible item and pick it up", F),
    Behaviour("go_home", "drive into the nest region (phototaxis with avoidance) and deposit any item there", F),
    Behaviour("idle", "rest in low-power mode; in the nest a robot first drives on, away from the entrance, "
              "before it stops", F),
    Behaviour("go_to_area", "drive to the area named by the target_area output, then search there", FA),
    Behaviour("hormone_steer", "drive each wheel with the model's left_wheel / right_wheel outputs", M),
    Behaviour("wall_follow", "follow the wall at constant distance with the proximity sensors, recording map points",
              M),
    Behaviour("avoid", "move away from the wall and the nearest robot", M),
)

#: the engine's slots: rows of its input matrix, output slots, behaviour ids
HOST_INPUTS = tuple(v.name for v in INPUTS)
HOST_OUTPUTS = tuple(v.name for v in OUTPUTS)
BEHAVIOURS = tuple(b.name for b in BEHAVIOUR_DECLS)


def declare_behaviour(b: Behaviour) -> None:
    """Add a behaviour to the declarations at run time (a plug-in, or a test), before the
    engine is first imported: the engine compiles its registry, and keys its cache, from the
    declarations it finds then (a behaviour from another module adds that module's source to
    the key). Declaring one for good is a line in :data:`BEHAVIOUR_DECLS` instead."""
    global BEHAVIOUR_DECLS, BEHAVIOURS
    if "endocrine.sim.engine.loop" in sys.modules or "endocrine.sim.engine.data" in sys.modules:
        raise RuntimeError(f"behaviour '{b.name}': declare behaviours before the engine is imported")
    if b.name in BEHAVIOURS:
        raise ValueError(f"behaviour '{b.name}' is declared already")
    BEHAVIOUR_DECLS = BEHAVIOUR_DECLS + (b,)
    BEHAVIOURS = BEHAVIOURS + (b.name,)


def profile_names() -> list[str]:
    return sorted(p.name for p in PROFILES)


def _profile(name: str) -> Profile:
    return next(p for p in PROFILES if p.name == name)


def _lineage(name: str) -> list[str]:
    out = []
    while name:
        out.append(name)
        name = _profile(name).extends
    return out


def offers(profile: str) -> dict[str, set[str]]:
    """The names a profile offers (with what it extends): {'inputs': ..., 'outputs': ..., 'behaviours': ...}."""
    names = set(_lineage(profile))
    return {"inputs": {v.name for v in INPUTS if names & set(v.profiles)},
            "outputs": {v.name for v in OUTPUTS if names & set(v.profiles)},
            "behaviours": {b.name for b in BEHAVIOUR_DECLS if names & set(b.profiles)}}


def _q(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _num(x: float) -> str:
    return repr(float(x))


def profile_toml(name: str) -> str:
    """The profile file the checker reads, generated from this declaration."""
    p = _profile(name)
    out = [f"# {p.comment}", "# Generated from sim/host.py by `python -m endocrine.sim.host --write`: edit that file, not this one.",
           f"doc = {_q(p.doc)}"]
    if p.extends:
        out.append(f"extends = {_q(p.extends)}")
    for fam, doc, lo, hi in p.families:
        out += ["", f"[families.{fam}]", f"doc = {_q(doc)}", f"min_size = {lo}", f"max_size = {hi}"]
    for kind, values in (("inputs", INPUTS), ("outputs", OUTPUTS)):
        for v in values:
            if name not in v.profiles:
                continue
            out += ["", f"[{kind}.{v.name}]", f"type = {_q(v.type)}"]
            if v.range is not None:
                out.append(f"range = [{_num(v.range[0])}, {_num(v.range[1])}]")
            if v.unit:
                out.append(f"unit = {_q(v.unit)}")
            out.append(f"doc = {_q(v.doc)}")
    beh = [b for b in BEHAVIOUR_DECLS if name in b.profiles]
    if beh:
        out += ["", "[behaviours]"] + [f"{b.name} = {_q(b.doc)}" for b in beh]
    if p.messages:
        out += ["", "[messages]", f"range_cm = {_num(RAB_RANGE_CM)}", f"max_neighbours = {MAX_NEIGHBOURS}",
                f"distance = [0.0, {_num(RAB_RANGE_CM)}]", f"doc = {_q(MESSAGE_DOC)}"]
    return "\n".join(out) + "\n"


def profile_dir() -> Path:
    from endocrine.lang.profiles import PROFILE_DIR
    return PROFILE_DIR


def write_profiles(directory: Path | None = None) -> list[Path]:
    d = Path(directory or profile_dir())
    written = []
    for p in PROFILES:
        path = d / f"{p.name}.toml"
        path.write_text(profile_toml(p.name), encoding="utf-8")
        written.append(path)
    return written


if __name__ == "__main__":      # python -m endocrine.sim.host --write | --check
    if "--write" in sys.argv:
        for path in write_profiles():
            print("wrote", path)
    else:
        stale = [p.name for p in PROFILES if (profile_dir() / f"{p.name}.toml").read_text() != profile_toml(p.name)]
        print("profiles differ from sim/host.py: " + ", ".join(stale) if stale else "profiles match sim/host.py")
        sys.exit(1 if stale else 0)
