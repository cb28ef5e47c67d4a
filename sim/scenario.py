"""Scenarios: arenas, regions, items, robots, sensors, energy and events, as TOML files
validated with pydantic. Errors name the file, the key and its line, and the allowed values.

Scenarios ship beside the models (``models/<chapter>/scenarios/<name>.toml``) and are named
``<chapter>/<name>`` (``ch4/octagon``); a bare ``<name>`` works when it is unique.
Distances are in metres, speeds in cm/s (as the thesis tables), times in ticks of 0.1 s.
"""
from __future__ import annotations

import math
import re
import tomllib
from pathlib import Path
from typing import Literal, Optional

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

TICK_S = 0.1


class _S(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


Rect = tuple[float, float, float, float]
Point = tuple[float, float]


class Boundary(_S):
    """The arena's outer wall: a rectangle, a regular octagon, or any polygon."""
    rect: Optional[Rect] = None
    octagon: Optional[tuple[float, float, float]] = Field(None, description="centre x, centre y, width (flat to flat)")
    polygon: Optional[list[Point]] = None

    @model_validator(mode="after")
    def _one(self):
        given = [k for k in ("rect", "octagon", "polygon") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError("give exactly one of rect, octagon, polygon")
        return self

    def points(self) -> list[Point]:
        if self.rect:
            x0, y0, x1, y1 = self.rect
            return [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
        if self.octagon:
            cx, cy, w = self.octagon
            r = w / 2 / math.cos(math.pi / 8)
            return [(cx + r * math.cos(math.pi / 8 + k * math.pi / 4), cy + r * math.sin(math.pi / 8 + k * math.pi / 4))
                    for k in range(8)]
        return list(self.polygon)


class Wall(_S):
    name: str = ""
    points: list[Point] = Field(min_length=2)
    closed: bool = False


class Region(_S):
    name: str
    kind: Literal["nest", "area"]
    rect: Rect
    floor: str = "nest"

    @field_validator("rect")
    @classmethod
    def _ordered(cls, r):
        if not (r[0] < r[2] and r[1] < r[3]):
            raise ValueError("rect is [x0, y0, x1, y1] with x0 < x1 and y0 < y1")
        return r


class ItemGroup(_S):
    count: int = Field(ge=0, le=10_000_000)
    rects: list[Rect] = Field(default_factory=list, description="placed uniformly in these rectangles")
    polygon: list[Point] = Field(default_factory=list, description="... and inside this polygon, if given")


class Items(_S):
    count: int = Field(0, ge=0, le=10_000_000)
    place: list[Rect] = Field(default_factory=list, description="rectangles to place `count` items in, uniformly")
    groups: list[ItemGroup] = Field(default_factory=list, description="further items, placed group by group")
    per_region: dict[str, int] = Field(default_factory=dict, description="item counts per area region")
    value: float = Field(2000.0, ge=0, description="energy an item yields (Eq. 4.6)")
    respawn: bool = False
    pickup_distance: float = Field(0.05, ge=0, description="m beyond the robot's radius")


class RobotType(_S):
    count: int = Field(ge=0)
    floor_speed: dict[str, float] = Field(default_factory=dict, description="cm/s on each floor (Table 5.2)")
    floor_factor: dict[str, float] = Field(default_factory=dict, description="multiplies the speed (Table 6.6)")


class Robots(_S):
    count: int = Field(10, ge=1, le=100_000)
    start: Rect
    radius: float = Field(0.085, gt=0, le=1)
    speed: float = Field(10.0, gt=0, le=200, description="nominal forward speed, cm/s")
    turn_rate: float = Field(90.0, gt=0, le=1000, description="turning in place, degrees/s")
    axle: float = Field(0.14, gt=0, description="wheel separation for differential drive, m")
    types: dict[str, RobotType] = Field(default_factory=dict)
    wear_zeta: float = Field(0.0, ge=0, description="Eq. 6.10 zeta in cm; 0 disables wear")


class Sensors(_S):
    """What a robot senses (spec section 4b's Decision: two ranges)."""
    avoid_range: float = Field(0.5, gt=0, le=5, description="m: walls and robots this near (body to body) start an "
                               "avoidance manoeuvre and count as obstacles (the thesis' 50 cm)")
    contact_range: float = Field(0.1, gt=0, le=5, description="m: what the `collision` input reports (the foot-bot's "
                                 "proximity ring reaches 0.1 m)")
    avoid_cone: float = Field(180.0, gt=0, le=180, description="half-angle around the heading that the proximity "
                              "readings cover, degrees (180: the whole ring)")
    camera: float = Field(2.0, ge=0, le=20, description="item camera range, m (line of sight)")
    rab: float = Field(5.0, ge=0, le=5, description="range-and-bearing range, m (line of sight, at most the host's "
                       "5 m); 0: no messages")

    @model_validator(mode="before")
    @classmethod
    def _renamed(cls, data):
        if isinstance(data, dict) and "proximity" in data:
            raise ValueError("sensors.proximity is now two keys: avoid_range (avoidance, 0.5 m) and "
                             "contact_range (the collision input, 0.1 m)")
        return data


class Avoidance(_S):
    """Avoidance and turning as ARGoS's foraging controller does them (footbot_foraging.cpp and
    its foraging.argos settings): a diffusion vector, then soft and hard turns."""
    delta: float = Field(0.1, ge=0, description="a diffusion vector shorter than this is ignored (one reading "
                         "weighs 1 - distance / avoid_range: 0.1 is a robot or wall 45 cm away)")
    no_turn: float = Field(10.0, ge=0, le=180, description="degrees: headings within this drive straight")
    soft_turn: float = Field(70.0, ge=0, le=180, description="degrees: above this (from straight) a soft turn starts")
    hard_turn: float = Field(90.0, gt=0, le=180, description="degrees: above this the robot turns in place")
    goal_weight: float = Field(1.0, gt=0, le=10, description="weight of the goal direction against the diffusion "
                               "vector when going somewhere (ARGoS's foraging example: 1)")

    @model_validator(mode="after")
    def _ordered(self):
        if not self.no_turn <= self.soft_turn <= self.hard_turn:
            raise ValueError("avoidance angles must satisfy no_turn <= soft_turn <= hard_turn")
        return self


class Nest(_S):
    """Homing and resting (spec section 4b)."""
    home_depth: float = Field(0.3, ge=0, le=10, description="m: homing heads for the nearest point this far "
                              "inside the nest from its open sides")
    rest_depth: float = Field(0.5, ge=0, le=10, description="m: a robot that rests in the nest first drives on "
                              "until it is this far inside, away from the entrance")
    settle_ticks: int = Field(300, ge=0, le=100_000, description="ticks a resting robot spends at most looking for "
                              "its place in the nest (then it stops where it is)")


class Energy(_S):
    model: Literal["table", "polynomial"] = "table"
    forward: float = 8.0
    turning: float = 4.0
    stationary: float = 1.0
    carrying: float = 2.0
    coefficients: list[float] = Field(default_factory=lambda: [0.05, -7.76e-3, 2.2e-3, -8.89e-5, 1.14e-6])


class Demand(_S):
    target_items: int = Field(0, ge=0)
    allotted_s: float = Field(500.0, gt=0)
    # Eq. 6.2 calls t "the current time step" and t_T "the end time for the allotted period"
    # without units: "s" (both in seconds, D in items per second), "tick" (both in ticks, D in
    # items per tick: a tenth of "s"), "tick_s" (t in ticks, t_T in seconds)
    time_unit: Literal["s", "tick", "tick_s"] = Field("s", description="units of t and t_T in Eq. 6.2")
    # the per-area demand (host input area_demand, Section 6.4.2): I_c counts the items of the
    # robot's area only; I_T is the whole target ("full") or the target over the number of areas
    area_target: Literal["full", "split"] = Field("full", description="I_T of each area's demand")


class RandomWalk(_S):
    turn_probability: float = Field(0.02, ge=0, le=1, description="chance per tick of starting a random turn")
    max_turn: float = Field(180.0, ge=0, le=180, description="largest random turn, degrees")


class Event(_S):
    at: int = Field(ge=0, description="tick")
    remove_wall: Optional[str] = None
    swap_floors: Optional[tuple[str, str]] = None
    add_robots: Optional[int] = Field(None, ge=1)
    remove_robots: Optional[int] = Field(None, ge=1)

    @model_validator(mode="after")
    def _one(self):
        given = [k for k in ("remove_wall", "swap_floors", "add_robots", "remove_robots") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError("an event does exactly one of remove_wall, swap_floors, add_robots, remove_robots")
        return self


class Scenario(_S):
    name: str
    doc: str = ""
    geometry: str = Field("", description="where the geometry comes from (thesis, or designed to its description)")
    ticks: int = Field(15000, ge=1, le=10_000_000)
    sample_every: int = Field(100, ge=1)
    stop: Literal["never", "all_items", "target"] = "never"
    boundary: Boundary
    walls: list[Wall] = Field(default_factory=list)
    regions: list[Region] = Field(default_factory=list)
    items: Items = Items()
    robots: Robots
    sensors: Sensors = Sensors()
    energy: Energy = Energy()
    demand: Demand = Demand()
    random_walk: RandomWalk = RandomWalk()
    avoidance: Avoidance = Avoidance()
    nest: Nest = Nest()
    events: list[Event] = Field(default_factory=list)

    @model_validator(mode="after")
    def _consistent(self):
        names = [r.name for r in self.regions]
        if len(set(names)) != len(names):
            raise ValueError("two regions share a name")
        floors = {r.floor for r in self.regions}
        for t, rt in self.robots.types.items():
            for f in list(rt.floor_speed) + list(rt.floor_factor):
                if f not in floors:
                    raise ValueError(f"robot type '{t}' names floor '{f}', which no region has "
                                     f"(floors: {', '.join(sorted(floors))})")
        wall_names = {w.name for w in self.walls}
        for e in self.events:
            if e.remove_wall is not None and e.remove_wall not in wall_names:
                raise ValueError(f"event at tick {e.at} removes wall '{e.remove_wall}', which is not defined")
            if e.swap_floors is not None:
                for f in e.swap_floors:
                    if f not in floors:
                        raise ValueError(f"event at tick {e.at} swaps floor '{f}', which no region has")
        for reg in self.items.per_region:
            if reg not in names:
                raise ValueError(f"items.per_region names region '{reg}', which is not defined")
        if self.robots.types and sum(t.count for t in self.robots.types.values()) == 0:
            raise ValueError("robot types have no robots")
        return self

    # -- derived --
    @property
    def areas(self) -> list[Region]:
        return [r for r in self.regions if r.kind == "area"]

    @property
    def has_messages(self) -> bool:
        return self.sensors.rab > 0

    def item_total(self) -> int:
        return self.items.count + sum(self.items.per_region.values()) + sum(g.count for g in self.items.groups)


# ---- finding and loading -----------------------------------------------------------------
class ScenarioError(Exception):
    pass


def scenario_dirs() -> list[Path]:
    from endocrine._resources import models_dir
    return sorted(p for p in models_dir().glob("*/scenarios") if p.is_dir())


def available() -> dict[str, Path]:
    out = {}
    for d in scenario_dirs():
        for f in sorted(d.glob("*.toml")):
            out[f"{d.parent.name}/{f.stem}"] = f
    return out


def find(name_or_path: str) -> Path:
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists():
        if not p.is_file():
            raise ScenarioError(f"no scenario file '{name_or_path}'")
        return p
    avail = available()
    if name_or_path in avail:
        return avail[name_or_path]
    short = [k for k in avail if k.split("/", 1)[1] == name_or_path]
    if len(short) == 1:
        return avail[short[0]]
    import difflib
    close = difflib.get_close_matches(name_or_path, list(avail) + [k.split("/", 1)[1] for k in avail], n=1)
    msg = f"unknown scenario '{name_or_path}'"
    if len(short) > 1:
        msg = f"scenario '{name_or_path}' is ambiguous: {', '.join(short)}"
    elif close:
        msg += f"; did you mean '{close[0]}'?"
    raise ScenarioError(msg + "\navailable scenarios:\n  " + "\n  ".join(avail))


def _line_of(text: str, loc: tuple) -> int | None:
    """Best-effort line of a key path in TOML text (for error messages)."""
    lines = text.split("\n")
    keys = [k for k in loc if isinstance(k, str)]
    if not keys:
        return None
    table = None
    best = None
    for i, raw in enumerate(lines, 1):
        line = raw.strip()
        m = re.match(r"^\[\[?\s*([^\]]+?)\s*\]\]?", line)
        if m:
            table = m.group(1).split(".")
            if table == keys[: len(table)] and best is None and len(table) == len(keys):
                best = i
            continue
        m = re.match(r"^([A-Za-z0-9_\"']+)\s*=", line)
        if m:
            key = m.group(1).strip("\"'")
            path = (table or []) + [key]
            if path == keys[: len(path)] and (len(path) == len(keys) or best is None):
                if len(path) == len(keys):
                    return i
                best = best or i
        elif table is None:
            continue
    return best


def load(name_or_path: str) -> Scenario:
    path = find(name_or_path)
    text = path.read_text(encoding="utf-8")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"{path}: {e}") from None
    data.setdefault("name", path.stem)
    try:
        return Scenario.model_validate(data)
    except ValidationError as e:
        msgs = []
        for err in e.errors():
            loc = tuple(err["loc"])
            key = ".".join(str(k) for k in loc) or "(top level)"
            line = _line_of(text, loc)
            where = f"{path}:{line}" if line else str(path)
            detail = err["msg"]
            if err["type"] == "extra_forbidden":
                detail = "unknown key"
            msgs.append(f"{where}: {key}: {detail}" + (f" (got {err['input']!r})" if err["type"] not in (
                "extra_forbidden", "missing") and not isinstance(err.get("input"), dict) else ""))
        raise ScenarioError("\n".join(msgs)) from None


def scaled(sc: Scenario, robots: int) -> Scenario:
    """The same scenario at constant density for ``robots`` robots: every length times
    sqrt(robots / count), item counts times robots / count (for the scaling benchmark)."""
    f = robots / sc.robots.count
    k = math.sqrt(f)
    sp = lambda p: (p[0] * k, p[1] * k)
    sr = lambda r: (r[0] * k, r[1] * k, r[2] * k, r[3] * k)
    data = sc.model_dump()
    b = data["boundary"]
    if b["rect"]:
        b["rect"] = sr(b["rect"])
    if b["octagon"]:
        b["octagon"] = (b["octagon"][0] * k, b["octagon"][1] * k, b["octagon"][2] * k)
    if b["polygon"]:
        b["polygon"] = [sp(p) for p in b["polygon"]]
    for w in data["walls"]:
        w["points"] = [sp(p) for p in w["points"]]
    for r in data["regions"]:
        r["rect"] = sr(r["rect"])
    it = data["items"]
    it["count"] = int(round(it["count"] * f))
    it["place"] = [sr(r) for r in it["place"]]
    it["per_region"] = {a: int(round(c * f)) for a, c in it["per_region"].items()}
    for g in it["groups"]:
        g["count"] = int(round(g["count"] * f))
        g["rects"] = [sr(r) for r in g["rects"]]
        g["polygon"] = [sp(p) for p in g["polygon"]]
    data["robots"]["start"] = sr(data["robots"]["start"])
    data["robots"]["count"] = robots
    for t in data["robots"]["types"].values():
        t["count"] = max(1, int(round(t["count"] * f)))
    data["name"] = f"{sc.name}x{robots}"
    return Scenario.model_validate(data)
