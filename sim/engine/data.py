"""The engine's data, declared once: every per-robot and per-item field, setting, counter,
sampled metric, item state, region kind, wall group, event kind and random-number call site,
with its meaning. Everything else is derived from these tables:

* the slot constants the compiled code indexes with (``RF_X``, ``RI_CARRY``, ``RB_ACTIVE``,
  ``S_RADIUS``, ``CT_DELIVERED``, ``M_ENERGY``, ``ITEM_FREE``, ``RS_WALK_TURN`` ...: the table's
  prefix and the name in capitals), bound in this module and imported by the engine's modules;
* the replicate's arrays (:class:`Rep`): per-robot fields are rows of one 2-D array per type
  (``f`` float64, ``i`` int64, ``b`` bool), items rows of ``item_f`` / ``item_i``, so that a
  compiled function takes a handful of arrays, not sixty;
* the one mapping the runner, the viewer and the tests read a replicate through: ``R.x``,
  ``R.carry``, ``R.active``, ``R.item_state`` ... are views of those rows, by name (writable);
* the settings vector (:func:`settings_vector`) and its Python-side record (:class:`Settings`).

The host's inputs, outputs and behaviours are declared in :mod:`endocrine.sim.host`, and their
slots (``I_``, ``O_``, ``B_``) are derived here too.

>>> RF_X, RB_ACTIVE, FLOAT_FIELDS[RF_X].name
(0, 0, 'x')
>>> RS_PLACE_X, RS_RESPAWN_Y, RS_STRIDE
(1000, 50001, 2)
"""
from __future__ import annotations

import math
from collections import namedtuple
from dataclasses import dataclass

import numpy as np

from endocrine.backend.layout import KERNEL_ERROR_FIELDS, KERNEL_ERRORS
from endocrine.style import SIM_TICK_S
from ..host import BEHAVIOURS, HOST_INPUTS, HOST_OUTPUTS

#: seconds per tick: the simulator's tick, declared once in :mod:`endocrine.style` (a base module
#: that the figures read too, and that may not import the simulator)
TICK_S = SIM_TICK_S
#: the 15 cm rule of the Chapter 3 mapping metric (m)
MAP_CELL = 0.15
#: what the tick loop's ``need_msgs`` asks of the messages: none (0), all of them, all but the
#: bearings (NaN), which a model that never reads ``m.bearing`` does not need (an atan2 each), or
#: bearings of the right sign for a model that only compares them with 0 (ir.bearing_sign_only):
#: +1 or -1 where the sender is clearly left or right of the heading, the bearing itself within
#: a relative 1e-9 of straight ahead or behind (sensing.messages)
MSGS, MSGS_NO_BEARING, MSGS_BEARING_SIGN = 1, 2, 3


@dataclass(frozen=True)
class Field:
    name: str
    doc: str
    init: float = 0.0          # the value a fresh replicate starts with (runner-set fields: see doc)


def _f(name, doc, init=0.0):
    return Field(name, doc, init)


# ---- per robot ----------------------------------------------------------------------------
#: float64 per robot (rows of ``R.f``)
FLOAT_FIELDS = (
    _f("x", "position, m (set by the runner: a jittered lattice in the start region)"),
    _f("y", "position, m"),
    _f("th", "heading, rad"),
    _f("energy", "energy consumed so far (energy units or J)"),
    _f("wear", "M_c: the wheels' remaining speed factor (Eq. 6.10)", 1.0),
    _f("turn_dir", "the random walk's turn per tick while turning in place, rad"),
    _f("speed_now", "the speed actually driven last tick, cm/s"),
    _f("near_wall_x", "the nearest wall point (sensing), m"),
    _f("near_wall_y", "the nearest wall point (sensing), m"),
    _f("near_wall_d", "distance to the nearest wall from the body, m"),
    _f("near_rob_d", "distance to the nearest robot's body from the body, m"),
    _f("diff_x", "the diffusion vector in the robot's frame (ahead)"),
    _f("diff_y", "the diffusion vector in the robot's frame (left)"),
    _f("near_obst_d", "min(near_wall_d, near_rob_d), m"),
    _f("cam_x", "where the camera last searched from (NaN: never)", math.nan),
    _f("cam_y", "where the camera last searched from", math.nan),
    _f("cam_lb", "a lower bound, from (cam_x, cam_y), on the distance of every free item but the one the search "
                 "found (m; NaN: none, the answer holds only where it was found)", math.nan),
    _f("max_dist", "the furthest the robot got from the nest, m"),
    _f("cos_th", "the cosine of the heading at sensing this tick (the behaviours and a move without a turn reuse it)"),
    _f("sin_th", "the sine of the heading at sensing this tick"),
    _f("trig_th", "the heading cos_th and sin_th hold the cosine and sine of (act leaves them for the next "
                  "tick's sensing when it has them for the heading it ends at; NaN: none)", math.nan),
)
#: int64 per robot (rows of ``R.i``)
INT_FIELDS = (
    _f("typ", "the robot's wheel type (an index into the scenario's robot types)"),
    _f("carry", "the item carried, or -1", -1),
    _f("turn_left", "ticks of turning in place left (random walk)"),
    _f("turn_mech", "ARGoS's turning mechanism: TURN_NONE, TURN_SOFT, TURN_HARD"),
    _f("settle", "ticks spent settling into the nest before resting"),
    _f("beh", "the behaviour run this tick (a B_ slot)"),
    _f("vis_item", "the item the camera sees, or -1", -1),
    _f("cam_ver", "the items version the camera last searched (CT_ITEMS_VERSION), -1 never", -1),
    _f("blocked_ticks", "jam figure: ticks it wanted to drive and a wall or a robot refused the move"),
    _f("turning_ticks", "jam figure: ticks it wanted to drive and turned on the spot instead"),
    _f("moving_ticks", "jam figure: ticks it wanted to drive"),
)
#: bool per robot (rows of ``R.b``)
BOOL_FIELDS = (
    _f("active", "in the swarm (robots added or removed by events are inactive outside it)"),
    _f("avoid_flag", "it turned away from an obstacle this tick (the host input avoiding)"),
    _f("delivered_ev", "it deposited an item this tick"),
    _f("picked_ev", "it picked an item up this tick"),
)
#: per item: float64 rows of ``R.item_f``, int64 rows of ``R.item_i``
ITEM_FLOAT_FIELDS = (_f("item_x", "item position, m"), _f("item_y", "item position, m"))
ITEM_INT_FIELDS = (_f("item_state", "ITEM_FREE, ITEM_CARRIED or ITEM_DELIVERED"),
                   _f("item_area", "the foraging area it was placed in, or -1"))
#: per model state: int64 rows of ``R.state_t`` (jam figures per state)
STATE_FIELDS = (_f("state_ticks", "robot-ticks in the state"),
                _f("state_blocked", "robot-ticks in the state blocked"),
                _f("state_turning", "robot-ticks in the state turning on the spot"))

ITEM_STATES = (("free", "lying on the floor, visible"), ("carried", "held by a robot"),
               ("delivered", "deposited at the nest (and not respawned)"))
REGION_KINDS = (("nest", "the nest (the first is the swarm's)"), ("area", "a foraging area"))
TURN_MECHANISMS = (("none", "straight on"), ("soft", "both wheels forward, one slower"), ("hard", "in place"))
#: ``W.wall_group``: these two, or k >= 0 for the k-th named wall
WALL_GROUPS = (("boundary", -2, "the outer boundary"), ("unnamed", -1, "a wall without a name"))
EVENT_KINDS = (("remove_wall", "remove the walls of a named group (a: the group)"),
               ("swap_floors", "swap two floor types across the areas (a, b: the floors)"),
               ("add_robots", "activate a inactive robots, placed in the start region"),
               ("remove_robots", "deactivate the a highest-numbered active robots; a carried item drops"))
#: a behaviour's result: how (a, b) drive the robot, and what act() does after it
MOVE_MODES = (("heading", "(a, b): a heading vector in the robot's frame, its length the speed in m per tick"),
              ("direct", "(a, b): forward speed (m per tick) and turn (rad per tick)"))
ACTIONS = (("none", "nothing"), ("pick_up", "pick up the visible item"),
           ("record", "record the nearest wall point on the map"))

#: the replicate's counters (int64, ``R.counters``)
COUNTERS = (
    ("delivered", "items deposited at the nest"),
    ("active", "active robots"),
    ("nmap", "map points recorded"),
    ("nmsg", "messages this tick"),
    ("dropped", "messages dropped beyond max_neighbours, in all"),
    ("items_dirty", "the item grid must be rebuilt"),
    ("items_version", "bumped whenever what a camera could see changes (an item picked up, freed or moved, a "
                      "wall removed), so that a robot that has not moved reuses what it saw"),
    ("area_delivered", "+ a: items delivered that were placed in area a (MAX_AREAS slots)"),
)
MAX_AREAS = 16

# the model kernel's error record (its fields KE_*, its kinds KERR_*): declared with the kernel
# interface, in endocrine.backend.layout


@dataclass(frozen=True)
class Site:
    name: str
    base: int
    stride: int          # per attempt of a retried draw (0: drawn once)
    attempts: int
    doc: str


#: every call site of the random numbers (:func:`sim.engine.core.rand`'s last argument): a draw
#: is (replicate seed, tick, robot or item, base + stride x attempt); no two sites share a value
RANDOM_SITES = (
    Site("walk_turn", 1, 0, 1, "random walk: does the robot start a turn this tick"),
    Site("walk_angle", 2, 0, 1, "random walk: the turn's angle"),
    Site("place_heading", 999, 0, 1, "a robot added by an event: its heading"),
    Site("place_x", 1000, 2, 1000, "a robot added by an event: x of the attempt"),
    Site("place_y", 1001, 2, 1000, "a robot added by an event: y of the attempt"),
    Site("respawn_x", 50000, 2, 200, "a delivered item put back: x of the attempt"),
    Site("respawn_y", 50001, 2, 200, "a delivered item put back: y of the attempt"),
)
_used = [s.base + s.stride * a for s in RANDOM_SITES for a in range(s.attempts)]
assert len(_used) == len(set(_used)), "two random call sites share a value"

#: every setting the engine reads (``S``, one float64 vector; the int ones hold whole numbers);
#: (name, is int, meaning); the runner computes them from the scenario (sim/runner.py)
SETTINGS = (
    ("dt", False, "seconds per tick (TICK_S)"),
    ("radius", False, "body radius, m"), ("speed", False, "nominal speed, cm/s"),
    ("turn", False, "turn per tick in place, rad"), ("axle", False, "wheel base, m"),
    ("avoid_range", False, "proximity range, m"), ("contact_range", False, "collision range, m"),
    ("avoid_cone", False, "proximity half-cone, rad"), ("camera", False, "item camera range, m"),
    ("rab", False, "range-and-bearing range, m"), ("max_msgs", True, "messages kept per robot per tick"),
    # avoidance and turning (ARGoS footbot_foraging: diffusion vector, wheel turning mechanism)
    ("delta", False, "diffusion vector length that triggers avoidance"), ("no_turn", False, "rad"),
    ("soft_turn", False, "rad"), ("hard_turn", False, "rad"), ("goal_weight", False, "goal vs diffusion"),
    # the nest (its first region) and which of its sides open onto the arena; homing and resting in it
    ("has_nest", True, "1 if there is a nest"), ("nest_x0", False, "m"), ("nest_y0", False, "m"),
    ("nest_x1", False, "m"), ("nest_y1", False, "m"), ("nest_open_b", True, "bottom side open"),
    ("nest_open_r", True, "right side open"), ("nest_open_t", True, "top side open"),
    ("nest_open_l", True, "left side open"), ("home_depth", False, "m"), ("rest_depth", False, "m"),
    ("settle_ticks", True, "ticks"),
    # energy and wear
    ("energy_poly", True, "1: Eq. 6.1's polynomial per wheel; 0: the table"), ("e_fwd", False, "per s"),
    ("e_turn", False, "per s"), ("e_still", False, "per s"), ("e_carry", False, "per s"),
    ("p0", False, "Eq. 6.1"), ("p1", False, "Eq. 6.1"), ("p2", False, "Eq. 6.1"), ("p3", False, "Eq. 6.1"),
    ("p4", False, "Eq. 6.1"), ("zeta", False, "wear (Eq. 6.10), 0 none"),
    # items and demand
    ("pickup", False, "pick-up distance from the body, m"), ("item_value", False, "E_F per item"),
    ("respawn", True, "1: delivered items are put back"), ("items_total", True, "items"),
    ("demand_t", False, "the item target I_T"), ("allot", False, "t_T, s"),
    ("stop", True, "the stop rule: STOP_NEVER, STOP_ALL_ITEMS, STOP_TARGET"),
    # random walk
    ("turn_p", False, "turn probability per tick"), ("max_turn", False, "rad"),
    # grids: cell sizes and counts (robots, messages, items, map points)
    ("fcell", False, "m"), ("fnx", True, ""), ("fny", True, ""), ("ccell", False, "m"), ("cnx", True, ""),
    ("cny", True, ""), ("icell", False, "m"), ("inx", True, ""), ("iny", True, ""), ("mnx", True, ""),
    ("mny", True, ""), ("nareas", True, "foraging areas"),
    # Eq. 6.2's time units: seconds per unit of t and of t_T (scenario demand.time_unit); the share of
    # the item target each area's demand asks for (1, or 1 / areas: demand.area_target)
    ("demand_ut", False, "s"), ("demand_utt", False, "s"), ("area_share", False, ""),
    # range and bearing: 1 when another robot's body between two robots blocks their messages
    ("rab_robots", True, "scenario sensors.rab_occluded_by_robots"),
)
SETTING_NAMES = tuple(s[0] for s in SETTINGS)
INT_SETTINGS = frozenset(s[0] for s in SETTINGS if s[1])
STOP_RULES = ("never", "all_items", "target")

#: the sampled metrics: the first columns of a sample row (``out_row``), then the occupancy of each state
METRICS = ("tick", "items_delivered", "energy", "energy_efficiency", "food_per_energy", "target_pct",
           "mapped_points", "correct_pct")

#: the static arena (``W``)
WORLD_FIELDS = (
    ("walls", "(x0, y0, x1, y1) per wall segment"),
    ("wall_box", "each wall's bounding box, to skip walls out of range cheaply"),
    ("wall_group", "WALL_BOUNDARY, WALL_UNNAMED, or k >= 0 the k-th named wall"),
    ("los_walls", "the walls a line of sight between two points in the arena can cross (all but the edges of a "
                  "convex outer boundary)"),
    ("reg_rect", "regions' rectangles"), ("reg_kind", "REG_NEST or REG_AREA"), ("reg_area", "area index or -1"),
    ("area_center", "per area"), ("area_rect", "per area"),
    ("floor_factor", "(wheel type, floor) speed factor"), ("bbox", "the arena's bounding box + 0.5 m"),
    ("type_best", "(wheel type, floor): the type is the fastest there"),
)
World = namedtuple("World", [f[0] for f in WORLD_FIELDS])

# ---- the replicate's arrays -----------------------------------------------------------------
#: (field, meaning) of :class:`Rep` besides the per-robot / per-item tables
REP_FIELDS = (
    ("f", "float64 (len(FLOAT_FIELDS), n)"), ("i", "int64 (len(INT_FIELDS), n)"), ("b", "bool (len(BOOL_FIELDS), n)"),
    ("item_f", "float64 (2, items)"), ("item_i", "int64 (2, items)"),
    ("wall_on", "bool per wall"), ("area_floor", "int64: the floor of each area (events swap them)"),
    ("HX", "float64 (host inputs, n): the rows of HOST_INPUTS"), ("counters", "int64 (COUNTERS)"),
    ("seed", "uint64 (1,): the replicate's seed"),
    ("rcell_start", "robot grid (counting sort)"), ("rcell_items", ""),
    ("ccell_start", "message grid"), ("ccell_items", ""), ("icell_start", "item grid"), ("icell_items", ""),
    ("map_head", "map points: per cell the last"), ("map_next", "the one before"), ("map_x", ""), ("map_y", ""),
    ("msg_off", "messages (CSR): offsets per receiver"), ("msg_src", "sender"), ("msg_dist", "cm"),
    ("msg_bear", "rad"),
    ("los_pair", "uint8 (n, n) or (0, 0): line of sight between robots i < j, found at i's turn, read at j's"),
    ("nb_j", "int64 (n,): scratch of the messages: the receiver's robots in range"),
    ("nb_f", "float64 (3, n): their offsets x, y from the receiver and squared distances"),
    ("state_t", "int64 (len(STATE_FIELDS), states)"),
)


def _view(table: str, row: int):
    return property(lambda self: getattr(self, table)[row], doc=f"row {row} of {table}")


class Rep(namedtuple("Rep", [f[0] for f in REP_FIELDS])):
    """A replicate's arrays; per-robot, per-item and per-state fields by name are views of the
    rows of ``f``, ``i``, ``b``, ``item_f``, ``item_i`` and ``state_t`` (``R.x[3] = 1.0`` writes)."""
    __slots__ = ()


for _table, _fields in (("f", FLOAT_FIELDS), ("i", INT_FIELDS), ("b", BOOL_FIELDS), ("item_f", ITEM_FLOAT_FIELDS),
                        ("item_i", ITEM_INT_FIELDS), ("state_t", STATE_FIELDS)):
    for _k, _fd in enumerate(_fields):
        setattr(Rep, _fd.name, _view(_table, _k))


def robot_tables(n: int):
    """(f, i, b): the per-robot tables of n robots at their declared initial values."""
    f = np.empty((len(FLOAT_FIELDS), n))
    i = np.empty((len(INT_FIELDS), n), dtype=np.int64)
    b = np.zeros((len(BOOL_FIELDS), n), dtype=np.bool_)
    for k, fd in enumerate(FLOAT_FIELDS):
        f[k] = fd.init
    for k, fd in enumerate(INT_FIELDS):
        i[k] = int(fd.init)
    return f, i, b


Settings = namedtuple("Settings", SETTING_NAMES)
Settings.__doc__ = "The settings by name, as Python numbers (the engine reads :func:`settings_vector`)."


def settings_vector(s: Settings) -> np.ndarray:
    return np.asarray([float(v) for v in s], dtype=np.float64)


# ---- the slot constants ------------------------------------------------------------------------
def _slots(prefix: str, names) -> dict:
    return {f"{prefix}{n.upper()}": k for k, n in enumerate(names)}


_SLOTS = {}
_SLOTS.update(_slots("RF_", [f.name for f in FLOAT_FIELDS]))
_SLOTS.update(_slots("RI_", [f.name for f in INT_FIELDS]))
_SLOTS.update(_slots("RB_", [f.name for f in BOOL_FIELDS]))
_SLOTS.update(_slots("IF_", [f.name.removeprefix("item_") for f in ITEM_FLOAT_FIELDS]))
_SLOTS.update(_slots("II_", [f.name.removeprefix("item_") for f in ITEM_INT_FIELDS]))
_SLOTS.update(_slots("ST_", [f.name.removeprefix("state_") for f in STATE_FIELDS]))
_SLOTS.update(_slots("ITEM_", [s[0] for s in ITEM_STATES]))
_SLOTS.update(_slots("REG_", [s[0] for s in REGION_KINDS]))
_SLOTS.update(_slots("TURN_", [s[0] for s in TURN_MECHANISMS]))
_SLOTS.update({f"WALL_{g[0].upper()}": g[1] for g in WALL_GROUPS})
_SLOTS.update(_slots("EV_", [s[0] for s in EVENT_KINDS]))
_SLOTS.update(_slots("MODE_", [s[0] for s in MOVE_MODES]))
_SLOTS.update(_slots("ACT_", [s[0] for s in ACTIONS]))
_SLOTS.update(_slots("CT_", [c[0] for c in COUNTERS]))
_SLOTS.update(_slots("KE_", [c[0] for c in KERNEL_ERROR_FIELDS]))
_SLOTS.update(_slots("KERR_", [c[0] for c in KERNEL_ERRORS]))
_SLOTS.update({f"RS_{s.name.upper()}": s.base for s in RANDOM_SITES})
_SLOTS.update(_slots("S_", SETTING_NAMES))
_SLOTS.update(_slots("STOP_", STOP_RULES))
_SLOTS.update(_slots("M_", METRICS))
_SLOTS.update(_slots("I_", HOST_INPUTS))
_SLOTS.update(_slots("O_", HOST_OUTPUTS))
_SLOTS.update(_slots("B_", BEHAVIOURS))
assert len(_SLOTS) == sum(map(len, (FLOAT_FIELDS, INT_FIELDS, BOOL_FIELDS, ITEM_FLOAT_FIELDS, ITEM_INT_FIELDS,
                                    STATE_FIELDS, ITEM_STATES, REGION_KINDS, TURN_MECHANISMS, WALL_GROUPS,
                                    EVENT_KINDS, MOVE_MODES, ACTIONS, COUNTERS, KERNEL_ERROR_FIELDS, KERNEL_ERRORS,
                                    RANDOM_SITES, SETTINGS,
                                    STOP_RULES, METRICS, HOST_INPUTS, HOST_OUTPUTS, BEHAVIOURS))), "two slots share a name"
globals().update(_SLOTS)
N_COUNTERS = CT_AREA_DELIVERED + MAX_AREAS  # noqa: F821  (bound just above)
RS_STRIDE = 2                                 # per attempt of place_* and respawn_*
assert all(s.stride in (0, RS_STRIDE) for s in RANDOM_SITES)

__all__ = sorted(_SLOTS) + ["TICK_S", "MAP_CELL", "MSGS", "MSGS_NO_BEARING", "MSGS_BEARING_SIGN", "MAX_AREAS", "N_COUNTERS", "RS_STRIDE", "World", "Rep",
                            "Settings", "SETTING_NAMES", "INT_SETTINGS", "METRICS", "STOP_RULES", "settings_vector",
                            "robot_tables", "HOST_INPUTS", "HOST_OUTPUTS", "BEHAVIOURS"]
