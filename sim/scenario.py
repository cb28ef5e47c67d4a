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
import types
from typing import Annotated, Literal, Optional, Union, get_args, get_origin

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator
from pydantic_core import InitErrorDetails, PydanticCustomError

# ---- limits: what one machine can hold, each named in the message that refuses a value ----
MAX_ROBOTS = 100_000          # robots in a run, with every add_robots event counted
MAX_ITEMS = 1_000_000         # items in all (count, groups and per_region)
MAX_EVENTS = 10_000
MAX_POLYGON_POINTS = 1_000    # the boundary and an item group's polygon
MAX_WALL_POINTS = 10_000      # all walls together
MAX_LIST = 1_000              # regions, walls, item rectangles and groups, robot types
MAX_COORD = 100_000.0         # |x|, |y| in metres
MAX_ARENA_CELLS = 100_000_000 # the arena's bounding box in the mapping grid's 15 cm cells (8 bytes each)
MAX_TICKS = 10_000_000
MAP_CELL_M = 0.15             # sim.engine.data.MAP_CELL (not imported here: a scenario loads before the engine's declarations)


def _accepts(annotation, kind) -> bool:
    """Does a field's type take values of ``kind`` (bool or str) as they are?"""
    if annotation is kind:
        return True
    origin = get_origin(annotation)
    if origin is Literal:
        return any(isinstance(a, kind) for a in get_args(annotation))
    if origin is Annotated:
        return _accepts(get_args(annotation)[0], kind)
    if origin in (Union, types.UnionType):
        return any(_accepts(a, kind) for a in get_args(annotation))
    return False


def _element_types(annotation) -> list:
    """The element types of a list or tuple field (through Optional and Annotated), else []."""
    origin = get_origin(annotation)
    if origin is Annotated:
        return _element_types(get_args(annotation)[0])
    if origin in (Union, types.UnionType):
        return [t for a in get_args(annotation) for t in _element_types(a)]
    if origin in (list, tuple):
        return [a for a in get_args(annotation) if a is not Ellipsis]
    return []


def _coerced(value, annotation) -> str | None:
    for kind, what in ((bool, "true or false"), (str, "text")):
        if type(value) is kind and not _accepts(annotation, kind):
            return what
    return None


def no_coercion(cls, data):
    """A number is a number: ``true`` or ``"10"`` where a count or a length goes is refused
    (pydantic would read them as 1 and 10), also as an element of a list of numbers."""
    if not isinstance(data, dict):
        return data
    bad = []
    for name, field in cls.model_fields.items():
        key = field.alias or name
        if key not in data:
            continue
        v = data[key]
        what = _coerced(v, field.annotation)
        if what is None and isinstance(v, list) and not _accepts(field.annotation, list):
            elements = _element_types(field.annotation)
            if elements:
                for i, x in enumerate(v):
                    if all(_coerced(x, t) for t in elements):
                        what, key, v = _coerced(x, elements[0]), (key, i), x
                        break
        if what:
            bad.append(InitErrorDetails(type=PydanticCustomError("wrong_type", f"{what} is not a value for this key"),
                                        loc=key if isinstance(key, tuple) else (key,), input=v))
    if bad:
        raise ValidationError.from_exception_data(cls.__name__, bad)
    return data


class _S(BaseModel):
    # every float finite: NaN and infinities are refused where they are read, with the key
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    @model_validator(mode="before")
    @classmethod
    def _no_coercion(cls, data):
        return no_coercion(cls, data)


Coord = Annotated[float, Field(ge=-MAX_COORD, le=MAX_COORD)]
Rect = tuple[Coord, Coord, Coord, Coord]
Point = tuple[Coord, Coord]


# ---- plane geometry for the checks ------------------------------------------------------
def polygon_area(pts) -> float:
    """Signed area (shoelace; positive anticlockwise)."""
    n = len(pts)
    return 0.5 * sum(pts[i][0] * pts[(i + 1) % n][1] - pts[(i + 1) % n][0] * pts[i][1] for i in range(n))


def _orient(ax, ay, bx, by, cx, cy, eps):
    v = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    return 0 if abs(v) <= eps else (1 if v > 0 else -1)


def polygon_problem(pts) -> str | None:
    """Why ``pts`` is not a simple polygon with an area (None when it is): fewer than 3 points,
    a repeated point, no area, or two edges that cross or touch (a self-intersecting outline)."""
    n = len(pts)
    if n < 3:
        return f"a polygon needs at least 3 points, got {n}"
    xs, ys = [p[0] for p in pts], [p[1] for p in pts]
    scale = max(max(xs) - min(xs), max(ys) - min(ys))
    if scale <= 0:
        return "all its points are the same point"
    for i in range(n):
        if pts[i] == pts[(i + 1) % n]:
            return f"point {i + 1 if i + 1 < n else 1} repeats the point before it"
    eps = 1e-12 * scale * scale
    for i in range(n):              # neighbouring edges share their corner and may not fold back
        a, c, b = pts[i - 1], pts[i], pts[(i + 1) % n]
        if _orient(*a, *c, *b, eps) == 0 and (a[0] - c[0]) * (b[0] - c[0]) + (a[1] - c[1]) * (b[1] - c[1]) > 0:
            return f"the edges before and after point {i + 1} fold back onto each other"
    P = np.asarray(pts, dtype=np.float64)
    A, B = P, np.roll(P, -1, axis=0)
    i, j = np.triu_indices(n, 2)
    keep = ~((i == 0) & (j == n - 1))                      # the last edge neighbours the first
    i, j = i[keep], j[keep]

    def orient(a, b, c):
        v = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
        return np.where(np.abs(v) <= eps, 0, np.sign(v))

    def on(a, b, c):
        return ((np.minimum(a[:, 0], b[:, 0]) - 1e-12 * scale <= c[:, 0]) &
                (c[:, 0] <= np.maximum(a[:, 0], b[:, 0]) + 1e-12 * scale) &
                (np.minimum(a[:, 1], b[:, 1]) - 1e-12 * scale <= c[:, 1]) &
                (c[:, 1] <= np.maximum(a[:, 1], b[:, 1]) + 1e-12 * scale))

    p1, p2, p3, p4 = A[i], B[i], A[j], B[j]
    d1, d2, d3, d4 = orient(p3, p4, p1), orient(p3, p4, p2), orient(p1, p2, p3), orient(p1, p2, p4)
    meet = ((d1 * d2 < 0) & (d3 * d4 < 0)) | ((d1 == 0) & on(p3, p4, p1)) | ((d2 == 0) & on(p3, p4, p2)) | \
        ((d3 == 0) & on(p1, p2, p3)) | ((d4 == 0) & on(p1, p2, p4))
    if meet.any():
        k = int(np.argmax(meet))
        return f"edges {i[k] + 1} and {j[k] + 1} cross or touch (the outline intersects itself)"
    if abs(polygon_area(pts)) <= 1e-9 * scale * scale:
        return "it has no area (its points lie on a line)"
    return None


def point_in_polygon(x, y, poly) -> bool:
    """Whether (x, y) lies inside the polygon (even-odd rule; the one test, used by the
    scenario checks and the runner's placement).

    >>> point_in_polygon(0.5, 0.5, [(0, 0), (1, 0), (1, 1), (0, 1)]), point_in_polygon(2, 0.5, [(0, 0), (1, 0), (1, 1), (0, 1)])
    (True, False)
    """
    from .engine.geometry import ray_crosses       # the engine's own test (no Numba needed)
    inside = False
    n = len(poly)
    for a in range(n):
        (x1, y1), (x2, y2) = poly[a], poly[(a + 1) % n]
        if ray_crosses(x, y, x1, y1, x2, y2):
            inside = not inside
    return inside


def _dist_to_segment(px, py, ax, ay, bx, by) -> float:
    dx, dy = bx - ax, by - ay
    L = dx * dx + dy * dy
    t = 0.0 if L == 0 else max(0.0, min(1.0, ((px - ax) * dx + (py - ay) * dy) / L))
    return math.hypot(px - ax - t * dx, py - ay - t * dy)


def inside_or_on(x, y, poly, tol) -> bool:
    """Is the point inside the polygon or within ``tol`` of its outline?"""
    if point_in_polygon(x, y, poly):
        return True
    n = len(poly)
    return any(_dist_to_segment(x, y, *poly[i], *poly[(i + 1) % n]) <= tol for i in range(n))


def clipped_area(poly, rect) -> float:
    """The area of the polygon inside the rectangle (Sutherland-Hodgman against its 4 sides)."""
    x0, y0, x1, y1 = rect
    out = list(poly)
    for inside, cut in (
            (lambda p: p[0] >= x0, lambda p, q: (x0, p[1] + (q[1] - p[1]) * (x0 - p[0]) / (q[0] - p[0]))),
            (lambda p: p[0] <= x1, lambda p, q: (x1, p[1] + (q[1] - p[1]) * (x1 - p[0]) / (q[0] - p[0]))),
            (lambda p: p[1] >= y0, lambda p, q: (p[0] + (q[0] - p[0]) * (y0 - p[1]) / (q[1] - p[1]), y0)),
            (lambda p: p[1] <= y1, lambda p, q: (p[0] + (q[0] - p[0]) * (y1 - p[1]) / (q[1] - p[1]), y1))):
        src, out = out, []
        for k in range(len(src)):
            p, q = src[k - 1], src[k]
            if inside(q):
                if not inside(p):
                    out.append(cut(p, q))
                out.append(q)
            elif inside(p):
                out.append(cut(p, q))
        if not out:
            return 0.0
    return abs(polygon_area(out))


MIN_INSIDE = 0.01      # an item rectangle or polygon: at least this share of it inside the arena


def _grid_share(rect, polygons, n: int = 64) -> float:
    """About how much of the rectangle lies inside every polygon (an n x n grid of points)."""
    x0, y0, x1, y1 = rect
    if not (x1 > x0 and y1 > y0):
        return 0.0
    gx, gy = np.meshgrid(x0 + (np.arange(n) + 0.5) * (x1 - x0) / n, y0 + (np.arange(n) + 0.5) * (y1 - y0) / n)
    px, py = gx.ravel(), gy.ravel()
    ok = np.ones(px.shape, bool)
    for poly in polygons:
        P = np.asarray(poly, dtype=np.float64)
        inside = np.zeros(px.shape, bool)
        for (ax, ay), (bx, by) in zip(P, np.roll(P, -1, axis=0)):
            if ay == by:
                continue
            cross = ((ay > py) != (by > py)) & (px < (bx - ax) * (py - ay) / (by - ay) + ax)
            inside ^= cross
        ok &= inside
    return float(ok.mean())


def _rect_problem(r) -> str | None:
    if not (r[0] < r[2] and r[1] < r[3]):
        return "a rectangle is [x0, y0, x1, y1] with x0 < x1 and y0 < y1"
    return None


class Boundary(_S):
    """The arena's outer wall: a rectangle, a regular octagon, or any simple polygon."""
    rect: Optional[Rect] = None
    octagon: Optional[tuple[Coord, Coord, Annotated[float, Field(gt=0, le=MAX_COORD)]]] = Field(
        None, description="centre x, centre y, width (flat to flat)")
    polygon: Optional[list[Point]] = Field(None, min_length=3, max_length=MAX_POLYGON_POINTS)

    @model_validator(mode="after")
    def _one(self):
        given = [k for k in ("rect", "octagon", "polygon") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError("give exactly one of rect, octagon, polygon")
        if self.rect is not None and _rect_problem(self.rect):
            raise ValueError("rect: " + _rect_problem(self.rect))
        if self.polygon is not None:
            why = polygon_problem(self.polygon)
            if why:
                raise ValueError(f"polygon: not a simple polygon: {why}")
        pts = self.points()
        w = max(p[0] for p in pts) - min(p[0] for p in pts) + 1.0
        h = max(p[1] for p in pts) - min(p[1] for p in pts) + 1.0
        cells = (w / MAP_CELL_M) * (h / MAP_CELL_M)
        if cells > MAX_ARENA_CELLS:
            raise ValueError(f"the arena is {w - 1:.6g} m x {h - 1:.6g} m; the simulator holds at most "
                             f"{MAX_ARENA_CELLS:,} cells of {MAP_CELL_M * 100:g} cm (about "
                             f"{math.sqrt(MAX_ARENA_CELLS) * MAP_CELL_M:,.0f} m x "
                             f"{math.sqrt(MAX_ARENA_CELLS) * MAP_CELL_M:,.0f} m)")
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
    points: list[Point] = Field(min_length=2, max_length=MAX_WALL_POINTS)
    closed: bool = False

    @model_validator(mode="after")
    def _segments(self):
        ps = list(self.points) + ([self.points[0]] if self.closed else [])
        for k, (a, b) in enumerate(zip(ps, ps[1:])):
            if a == b:
                raise ValueError(f"points {k + 1} and {k + 2 if k + 2 <= len(self.points) else 1} are the same "
                                 "point (a wall segment needs a length)")
        return self


class Region(_S):
    name: str
    kind: Literal["nest", "area"]
    rect: Rect
    floor: str = "nest"

    @field_validator("rect")
    @classmethod
    def _ordered(cls, r):
        if _rect_problem(r):
            raise ValueError(_rect_problem(r))
        return r


def _rects_ordered(rects):
    for k, r in enumerate(rects):
        if _rect_problem(r):
            raise ValueError(f"rectangle {k + 1}: {_rect_problem(r)}")
    return rects


class ItemGroup(_S):
    count: int = Field(ge=0, le=MAX_ITEMS)
    rects: list[Rect] = Field(default_factory=list, max_length=MAX_LIST, description="placed uniformly in these rectangles")
    polygon: list[Point] = Field(default_factory=list, max_length=MAX_POLYGON_POINTS,
                                 description="... and inside this polygon, if given")

    @field_validator("rects")
    @classmethod
    def _ordered(cls, rs):
        return _rects_ordered(rs)

    @model_validator(mode="after")
    def _where(self):
        if self.polygon:
            why = polygon_problem(self.polygon)
            if why:
                raise ValueError(f"polygon: not a simple polygon: {why}")
        elif not self.rects and self.count:
            raise ValueError("a group of items needs rects or a polygon to place them in")
        return self


class Items(_S):
    count: int = Field(0, ge=0, le=MAX_ITEMS)
    place: list[Rect] = Field(default_factory=list, max_length=MAX_LIST,
                              description="rectangles to place `count` items in, uniformly")
    groups: list[ItemGroup] = Field(default_factory=list, max_length=MAX_LIST,
                                    description="further items, placed group by group")
    per_region: dict[str, Annotated[int, Field(ge=0, le=MAX_ITEMS)]] = Field(
        default_factory=dict, description="item counts per area region")
    value: float = Field(2000.0, ge=0, le=1e12, description="energy an item yields (Eq. 4.6)")
    respawn: bool = False
    pickup_distance: float = Field(0.05, ge=0, le=10, description="m beyond the robot's radius")

    @field_validator("place")
    @classmethod
    def _ordered(cls, rs):
        return _rects_ordered(rs)


class RobotType(_S):
    count: int = Field(ge=0, le=MAX_ROBOTS)
    floor_speed: dict[str, Annotated[float, Field(ge=0, le=200)]] = Field(
        default_factory=dict, description="cm/s on each floor (Table 5.2)")
    floor_factor: dict[str, Annotated[float, Field(ge=0, le=100)]] = Field(
        default_factory=dict, description="multiplies the speed (Table 6.6)")


class Robots(_S):
    count: int = Field(10, ge=1, le=MAX_ROBOTS)
    start: Rect
    radius: float = Field(0.085, gt=0, le=1)
    speed: float = Field(10.0, gt=0, le=200, description="nominal forward speed, cm/s")
    turn_rate: float = Field(90.0, gt=0, le=1000, description="turning in place, degrees/s")
    axle: float = Field(0.14, gt=0, le=10, description="wheel separation for differential drive, m")
    types: dict[str, RobotType] = Field(default_factory=dict, max_length=MAX_LIST)
    wear_zeta: float = Field(0.0, ge=0, le=1e12, description="Eq. 6.10 zeta in cm; 0 disables wear")

    @field_validator("start")
    @classmethod
    def _ordered(cls, r):
        if _rect_problem(r):
            raise ValueError(_rect_problem(r))
        return r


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
    rab_occluded_by_robots: bool = Field(True, description="another robot's body on the line between two robots "
                                         "blocks their messages, as walls do (methods.md 5.6.2: 'closer robots "
                                         "blocking the transmitted hormone values'; ARGoS's range-and-bearing medium "
                                         "checks occlusions by default); false: only walls block")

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
    delta: float = Field(0.1, gt=0, description="a diffusion vector shorter than this is ignored (one reading "
                         "weighs 1 - distance / avoid_range: 0.1 is a robot or wall 45 cm away); more than 0, "
                         "since a vector of length 0 has no direction to escape from")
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


Rate = Annotated[float, Field(ge=-1e9, le=1e9)]


class Energy(_S):
    model: Literal["table", "polynomial"] = "table"
    forward: Rate = 8.0
    turning: Rate = 4.0
    stationary: Rate = 1.0
    carrying: Rate = 2.0
    coefficients: list[Rate] = Field(default_factory=lambda: [0.05, -7.76e-3, 2.2e-3, -8.89e-5, 1.14e-6],
                                     max_length=20)


class Demand(_S):
    target_items: int = Field(0, ge=0, le=MAX_ITEMS)
    allotted_s: float = Field(500.0, gt=0, le=1e9)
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
    at: int = Field(ge=0, le=MAX_TICKS, description="tick")
    remove_wall: Optional[str] = None
    swap_floors: Optional[tuple[str, str]] = None
    add_robots: Optional[int] = Field(None, ge=1, le=MAX_ROBOTS)
    remove_robots: Optional[int] = Field(None, ge=1, le=MAX_ROBOTS)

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
    ticks: int = Field(15000, ge=1, le=MAX_TICKS)
    sample_every: int = Field(100, ge=1, le=MAX_TICKS)
    stop: Literal["never", "all_items", "target"] = "never"
    boundary: Boundary
    walls: list[Wall] = Field(default_factory=list, max_length=MAX_LIST)
    regions: list[Region] = Field(default_factory=list, max_length=MAX_LIST)
    items: Items = Items()
    robots: Robots
    sensors: Sensors = Sensors()
    energy: Energy = Energy()
    demand: Demand = Demand()
    random_walk: RandomWalk = RandomWalk()
    avoidance: Avoidance = Avoidance()
    nest: Nest = Nest()
    events: list[Event] = Field(default_factory=list, max_length=MAX_EVENTS)

    @model_validator(mode="after")
    def _consistent(self):
        problems: list[tuple[tuple, str]] = []
        names = [r.name for r in self.regions]
        for k, r in enumerate(self.regions):
            if names.index(r.name) != k:
                problems.append((("regions", k, "name"), f"two regions share the name '{r.name}'"))
        floors = {r.floor for r in self.regions}
        for t, rt in self.robots.types.items():
            for key in ("floor_speed", "floor_factor"):
                for f in getattr(rt, key):
                    if f not in floors:
                        problems.append((("robots", "types", t, key, f), f"robot type '{t}' names floor '{f}', which "
                                         f"no region has (floors: {', '.join(sorted(floors)) or 'none'})"))
        wall_names = {w.name for w in self.walls}
        for k, e in enumerate(self.events):
            if e.remove_wall is not None and e.remove_wall not in wall_names:
                problems.append((("events", k, "remove_wall"), f"event at tick {e.at} removes wall "
                                 f"'{e.remove_wall}', which is not defined"))
            if e.swap_floors is not None:
                for f in e.swap_floors:
                    if f not in floors:
                        problems.append((("events", k, "swap_floors"), f"event at tick {e.at} swaps floor '{f}', "
                                         "which no region has"))
        for reg in self.items.per_region:
            if reg not in names:
                problems.append((("items", "per_region", reg), f"items.per_region names region '{reg}', which is "
                                 "not defined"))
        if self.robots.types and sum(t.count for t in self.robots.types.values()) == 0:
            problems.append((("robots", "types"), "robot types have no robots"))
        # counts: what one machine holds
        typed = sum(t.count for t in self.robots.types.values())
        if typed > MAX_ROBOTS:
            problems.append((("robots", "types"), f"the robot types have {typed:,} robots; at most {MAX_ROBOTS:,}"))
        added = sum(e.add_robots or 0 for e in self.events)
        if self.robots.count + added > MAX_ROBOTS:
            k = next(k for k, e in enumerate(self.events) if e.add_robots)
            problems.append((("events", k, "add_robots"), f"{self.robots.count:,} robots and {added:,} added by "
                             f"events make {self.robots.count + added:,}; a run holds at most {MAX_ROBOTS:,} robots"))
        if self.item_total() > MAX_ITEMS:
            problems.append((("items",), f"{self.item_total():,} items in all (count, groups and per_region); at "
                             f"most {MAX_ITEMS:,}"))
        wall_points = sum(len(w.points) for w in self.walls)
        if wall_points > MAX_WALL_POINTS:
            problems.append((("walls",), f"the walls have {wall_points:,} points in all; at most {MAX_WALL_POINTS:,}"))
        problems += self._geometry_problems()
        if problems:
            raise ValidationError.from_exception_data("Scenario", [
                InitErrorDetails(type=PydanticCustomError("scenario", msg), loc=loc, input=None)
                for loc, msg in problems])
        return self

    def _geometry_problems(self) -> list[tuple[tuple, str]]:
        """Start region, walls and item places inside the arena (regions at least touching it)."""
        out = []
        arena = self.boundary.points()
        xs, ys = [p[0] for p in arena], [p[1] for p in arena]
        size = max(max(xs) - min(xs), max(ys) - min(ys))
        tol = 1e-6 * size
        for k, w in enumerate(self.walls):
            for i, (x, y) in enumerate(w.points):
                if not inside_or_on(x, y, arena, tol):
                    out.append((("walls", k, "points", i), f"wall point ({x:g}, {y:g}) is outside the arena"))
                    break

        def share(rect) -> float:
            a = (rect[2] - rect[0]) * (rect[3] - rect[1])
            return clipped_area(arena, rect) / a if a > 0 else 0.0

        st = self.robots.start
        corners = ((st[0], st[1]), (st[2], st[1]), (st[2], st[3]), (st[0], st[3]))
        inside = all(inside_or_on(x, y, arena, tol) for x, y in corners) and not any(
            st[0] + tol < x < st[2] - tol and st[1] + tol < y < st[3] - tol for x, y in arena)
        f = 1.0 if inside else min(share(st), 1 - 1e-9)
        if not inside:
            out.append((("robots", "start"), f"the start region {list(st)} is not inside the arena ("
                        + (f"{100 * f:.3g}% of it is" if f > 0 else "none of it is") + "); robots start inside it"))
        for k, r in enumerate(self.items.place):
            if share(r) < MIN_INSIDE:
                out.append((("items", "place", k), f"the rectangle {list(r)} is (almost) all outside the arena "
                            f"({100 * share(r):.3g}% inside; items are placed where it overlaps the arena, which "
                            f"needs at least {100 * MIN_INSIDE:g}%)"))
        for g, grp in enumerate(self.items.groups):
            if not grp.count:
                continue
            for k, r in enumerate(grp.rects):
                if share(r) < MIN_INSIDE:
                    out.append((("items", "groups", g, "rects", k), f"the rectangle {list(r)} is (almost) all "
                                f"outside the arena ({100 * share(r):.3g}% inside; at least {100 * MIN_INSIDE:g}%)"))
            if grp.polygon and not grp.rects:
                gx, gy = [p[0] for p in grp.polygon], [p[1] for p in grp.polygon]
                f = _grid_share((min(gx), min(gy), max(gx), max(gy)), [arena, grp.polygon])
                if f < MIN_INSIDE:
                    out.append((("items", "groups", g, "polygon"), f"the polygon is (almost) all outside the arena "
                                f"(about {100 * f:.3g}% of its bounding box is in both; at least "
                                f"{100 * MIN_INSIDE:g}%)"))
        for k, r in enumerate(self.regions):
            if share(r.rect) <= 0:
                out.append((("regions", k, "rect"), f"region '{r.name}' {list(r.rect)} lies outside the arena"))
            elif r.name in self.items.per_region and self.items.per_region[r.name] and share(r.rect) < MIN_INSIDE:
                out.append((("items", "per_region", r.name), f"region '{r.name}' is (almost) all outside the arena "
                            f"({100 * share(r.rect):.3g}% inside; at least {100 * MIN_INSIDE:g}% to place items)"))
        return out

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


def printable(text: str) -> str:
    """Text for a message: control and direction characters shown as escapes."""
    return "".join(c if c.isprintable() else f"\\u{ord(c):04x}" for c in text)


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
        m = re.match(r"^(\"[^\"]*\"|'[^']*'|[A-Za-z0-9_\-]+(?:\s*\.\s*[A-Za-z0-9_\-]+)*)\s*=", line)
        if m:
            raw_key = m.group(1)
            # a quoted key is one key, dots and all ("robots.count" in a grid's axes); a bare
            # dotted key is a path of tables (a.b = 1)
            keys_here = [raw_key[1:-1]] if raw_key[0] in "\"'" else [k.strip() for k in raw_key.split(".")]
            path = (table or []) + keys_here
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
    except RecursionError:           # [[[[ ... ]]]] thousands deep: the TOML reader recurses
        raise ScenarioError(f"{path}: arrays or tables nested too deeply to read") from None
    data.setdefault("name", path.stem)
    try:
        return Scenario.model_validate(data)
    except ValidationError as e:
        msgs = []
        for err in e.errors():
            loc = tuple(err["loc"])
            key = printable(".".join(str(k) for k in loc)) or "(top level)"
            line = _line_of(text, loc)
            where = f"{path}:{line}" if line else str(path)
            detail = err["msg"].removeprefix("Value error, ")
            if err["type"] == "extra_forbidden":
                detail = "unknown key"
            got = err.get("input")
            shown = repr(got) if not isinstance(got, str) else repr(got[:60] + ("..." if len(got) > 60 else ""))
            msgs.append(f"{where}: {key}: {detail}" + (f" (got {shown[:80]})" if err["type"] not in (
                "extra_forbidden", "missing", "scenario") and not isinstance(got, (dict, list)) else ""))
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
