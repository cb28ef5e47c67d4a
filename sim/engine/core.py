"""The world's data, named settings, random numbers, geometry and grids (Numba).

A replicate's world is three namedtuples: ``W`` (the static arena: walls, regions, nest),
``S`` (named scalar settings, :data:`SETTINGS`) and ``R`` (the replicate's arrays, struct of
arrays). Geometry is in metres, one tick is 0.1 s. Random numbers come from a counter-based
hash of the replicate seed, the tick, the robot and a call site, so a replicate's numbers never
depend on other replicates, threads or batch sizes.
"""
from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

from endocrine.sim.host import BEHAVIOURS, HOST_INPUTS, HOST_OUTPUTS

# host input rows, output slots, behaviour ids: the names of sim/host.py, in its order
(I_AVOIDING, I_COLLISION, I_ITEM_VISIBLE, I_HOLDING, I_AT_NEST, I_DELIVERED, I_PICKED_UP, I_DEMAND,
 I_SPEED_NOW, I_FLOOR, I_IN_AREA, I_OBSTACLE, I_SWARM_SIZE, I_AREA_DEMAND) = range(len(HOST_INPUTS))
O_SPEED, O_LEFT, O_RIGHT, O_TARGET_AREA = range(len(HOST_OUTPUTS))
(B_RANDOM_WALK, B_APPROACH, B_GO_HOME, B_IDLE, B_GO_TO_AREA, B_STEER, B_WALL_FOLLOW,
 B_AVOID) = range(len(BEHAVIOURS))
assert HOST_INPUTS[I_SWARM_SIZE] == "swarm_size" and HOST_INPUTS[I_AREA_DEMAND] == "area_demand" and HOST_OUTPUTS[O_TARGET_AREA] == "target_area"
assert BEHAVIOURS[B_AVOID] == "avoid"

MAP_CELL = 0.15   # the 15 cm rule of the Chapter 3 metric

#: every setting the engine reads, by name (floats and ints; see sim/runner.py for their sources)
SETTINGS = (
    "dt", "radius", "speed", "turn", "axle",
    # sensing
    "avoid_range", "contact_range", "avoid_cone", "camera", "rab", "max_msgs",
    # avoidance and turning (ARGoS footbot_foraging: diffusion vector, wheel turning mechanism)
    "delta", "no_turn", "soft_turn", "hard_turn", "goal_weight",
    # the nest (its first region) and which of its sides (bottom, right, top, left) open onto the arena;
    # homing and resting in it
    "has_nest", "nest_x0", "nest_y0", "nest_x1", "nest_y1", "nest_open_b", "nest_open_r", "nest_open_t",
    "nest_open_l", "home_depth", "rest_depth", "settle_ticks",
    # energy and wear
    "energy_poly", "e_fwd", "e_turn", "e_still", "e_carry", "p0", "p1", "p2", "p3", "p4", "zeta",
    # items and demand
    "pickup", "item_value", "respawn", "items_total", "demand_t", "allot", "stop",
    # random walk
    "turn_p", "max_turn",
    # grids: cell sizes and counts (robots, messages, items, map points)
    "fcell", "fnx", "fny", "ccell", "cnx", "cny", "icell", "inx", "iny", "mnx", "mny", "nareas",
    # Eq. 6.2's time units: seconds per unit of t and of t_T (scenario demand.time_unit); the
    # share of the item target each area's demand asks for (1, or 1 / areas: demand.area_target)
    "demand_ut", "demand_utt", "area_share",
    # range and bearing: 1 when another robot's body between two robots blocks their messages
    # (scenario sensors.rab_occluded_by_robots), 0 when only walls do
    "rab_robots",
)
Settings = namedtuple("Settings", SETTINGS)
INT_SETTINGS = {"has_nest", "nest_open_b", "nest_open_r", "nest_open_t", "nest_open_l", "max_msgs", "settle_ticks", "energy_poly", "respawn", "items_total", "stop", "fnx", "fny",
                "cnx", "cny", "inx", "iny", "mnx", "mny", "nareas", "rab_robots"}

World = namedtuple("World", [
    # wall_box: each wall's bounding box (x0, y0, x1, y1), to skip walls out of range cheaply
    # wall_group: -2 outer boundary, -1 unnamed wall, k >= 0 the k-th named wall
    # los_walls: the walls a line of sight between two points in the arena can cross (all but the
    # edges of a convex outer boundary, which no segment between two points inside it crosses)
    "walls", "wall_box", "wall_group", "los_walls", "reg_rect", "reg_kind", "reg_area", "area_center", "area_rect",
    "floor_factor", "bbox", "type_best"])

Rep = namedtuple("Rep", [
    # robots
    "x", "y", "th", "typ", "active", "carry", "energy", "wear", "turn_left", "turn_dir", "turn_mech",
    "avoid_flag", "settle", "delivered_ev", "picked_ev", "speed_now", "beh",
    # items, walls, areas
    "item_x", "item_y", "item_state", "item_area", "wall_on", "area_floor",
    # host inputs (rows of HOST_INPUTS) and counters
    "HX", "counters", "seed",
    # grids
    "rcell_start", "rcell_items", "ccell_start", "ccell_items", "icell_start", "icell_items",
    "map_head", "map_next", "map_x", "map_y",
    # messages (CSR)
    "msg_off", "msg_src", "msg_dist", "msg_bear",
    # line of sight between robots i < j, found at i's turn and read at j's (n x n, or 0 x 0)
    "los_pair",
    # what sensing found, per robot
    "near_wall_x", "near_wall_y", "near_wall_d", "near_rob_d", "near_rob_b", "diff_x", "diff_y", "near_obst_d",
    "vis_item", "cam_x", "cam_y", "cam_ver",
    # jam figures, per robot
    "blocked_ticks", "turning_ticks", "moving_ticks", "max_dist", "state_ticks", "state_blocked", "state_turning"])

# counters (int64)
# CT_ITEMS_VERSION: bumped whenever what a camera could see changes (an item picked up, freed or
# moved, a wall removed), so a robot that has not moved reuses what it saw
CT_DELIVERED, CT_ACTIVE, CT_STOP_TICK, CT_NMAP, CT_NMSG, CT_DROPPED, CT_ITEMS_DIRTY, CT_ITEMS_VERSION = range(8)
# CT_AREA_DELIVERED + a: items delivered that were placed in area a (the per-area demand, Section 6.4.2)
CT_AREA_DELIVERED = 8
MAX_AREAS = 16
N_COUNTERS = CT_AREA_DELIVERED + MAX_AREAS

GOLDEN = np.uint64(0x9E3779B97F4A7C15)


@njit(cache=True, nogil=True, error_model='numpy')
def _mix(z):
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@njit(cache=True, nogil=True, error_model='numpy')
def rand(seed, tick, robot, site):
    """Uniform [0, 1) for (replicate seed, tick, robot, call site)."""
    k = np.uint64(tick) * GOLDEN + np.uint64(robot) * np.uint64(0xD6E8FEB86659FD93) + np.uint64(site) * np.uint64(0xA0761D6478BD642F)
    z = _mix(np.uint64(seed) ^ _mix(k))
    return float(z >> np.uint64(11)) * (1.0 / 9007199254740992.0)


# ---- geometry ----------------------------------------------------------------------------
@njit(cache=True, nogil=True, error_model='numpy')
def seg_point(x1, y1, x2, y2, px, py):
    """(distance, closest x, closest y) from a point to a segment."""
    dx, dy = x2 - x1, y2 - y1
    L = dx * dx + dy * dy
    t = 0.0 if L == 0.0 else ((px - x1) * dx + (py - y1) * dy) / L
    if t < 0.0:
        t = 0.0
    elif t > 1.0:
        t = 1.0
    cx, cy = x1 + t * dx, y1 + t * dy
    ex, ey = px - cx, py - cy
    return math.sqrt(ex * ex + ey * ey), cx, cy


@njit(cache=True, nogil=True, error_model='numpy')
def segments_cross(ax, ay, bx, by, cx, cy, dx, dy):
    """Do segments AB and CD intersect (touching counts)?"""
    d1 = (dx - cx) * (ay - cy) - (dy - cy) * (ax - cx)
    d2 = (dx - cx) * (by - cy) - (dy - cy) * (bx - cx)
    d3 = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    d4 = (bx - ax) * (dy - ay) - (by - ay) * (dx - ax)
    if ((d1 > 0 and d2 < 0) or (d1 < 0 and d2 > 0)) and ((d3 > 0 and d4 < 0) or (d3 < 0 and d4 > 0)):
        return True
    return False


@njit(cache=True, nogil=True, error_model='numpy')
def line_of_sight(W, R, x1, y1, x2, y2):
    """No wall that is on crosses the segment."""
    walls, wall_on = W.walls, R.wall_on
    for k in range(walls.shape[0]):
        if wall_on[k] and segments_cross(x1, y1, x2, y2, walls[k, 0], walls[k, 1], walls[k, 2], walls[k, 3]):
            return False
    return True


@njit(cache=True, nogil=True, error_model='numpy')
def wrap(a):
    while a > math.pi:
        a -= 2 * math.pi
    while a <= -math.pi:
        a += 2 * math.pi
    return a


@njit(cache=True, nogil=True, error_model='numpy')
def region_at(W, x, y, kind):
    """Index of the first region of a kind (0 nest, 1 area) containing the point, or -1."""
    return region_in(W.reg_rect, W.reg_kind, x, y, kind)


@njit(cache=True, nogil=True, error_model='numpy')
def region_in(rr, rk, x, y, kind):
    """:func:`region_at` on the world's region arrays (for loops that took them out of W once)."""
    for k in range(rr.shape[0]):
        if rk[k] == kind and rr[k, 0] <= x <= rr[k, 2] and rr[k, 1] <= y <= rr[k, 3]:
            return k
    return -1


# The nest lives in the settings (scalars), so that per-robot functions can take it without the
# cost of passing arrays around (see docs/simulator.md, "The engine").
@njit(cache=True, nogil=True, error_model='numpy')
def in_nest(S, x, y):
    return S.has_nest and S.nest_x0 <= x <= S.nest_x1 and S.nest_y0 <= y <= S.nest_y1


@njit(cache=True, nogil=True, error_model='numpy')
def nest_target(S, x, y, depth):
    """The point of the nest nearest to (x, y) that lies ``depth`` m inside it from every side
    open to the arena (sides that are walls need no margin): where homing heads."""
    hw, hh = 0.5 * (S.nest_x1 - S.nest_x0), 0.5 * (S.nest_y1 - S.nest_y0)
    lo_x = S.nest_x0 + (min(depth, hw) if S.nest_open_l else 0.0)
    hi_x = S.nest_x1 - (min(depth, hw) if S.nest_open_r else 0.0)
    lo_y = S.nest_y0 + (min(depth, hh) if S.nest_open_b else 0.0)
    hi_y = S.nest_y1 - (min(depth, hh) if S.nest_open_t else 0.0)
    return min(max(x, lo_x), hi_x), min(max(y, lo_y), hi_y)


@njit(cache=True, nogil=True, error_model='numpy')
def nest_depth(S, x, y):
    """How far inside the nest the point lies, from its nearest side open to the arena (m);
    negative outside; large when no side is open."""
    if not in_nest(S, x, y):
        return -1.0
    d = 1e9
    if S.nest_open_b:
        d = min(d, y - S.nest_y0)
    if S.nest_open_r:
        d = min(d, S.nest_x1 - x)
    if S.nest_open_t:
        d = min(d, S.nest_y1 - y)
    if S.nest_open_l:
        d = min(d, x - S.nest_x0)
    return d


@njit(cache=True, nogil=True, error_model='numpy')
def dist_to_nest(S, x, y):
    if not S.has_nest:
        return 0.0
    dx = max(S.nest_x0 - x, 0.0, x - S.nest_x1)
    dy = max(S.nest_y0 - y, 0.0, y - S.nest_y1)
    return math.sqrt(dx * dx + dy * dy)


# ---- grids (counting sort into cells) ------------------------------------------------------
@njit(cache=True, nogil=True, error_model='numpy')
def cell_of(x0, y0, x, y, cell, nx, ny):
    cx = int((x - x0) / cell)
    cy = int((y - y0) / cell)
    cx = 0 if cx < 0 else (nx - 1 if cx >= nx else cx)
    cy = 0 if cy < 0 else (ny - 1 if cy >= ny else cy)
    return cy * nx + cx


@njit(cache=True, nogil=True, error_model='numpy')
def build_grid(x0, y0, xs, ys, use, cell, nx, ny, start, items):
    """Counting sort of the points that ``use`` into cells of a grid with origin (x0, y0)."""
    start[:] = 0
    for i in range(xs.shape[0]):
        if use[i]:
            start[cell_of(x0, y0, xs[i], ys[i], cell, nx, ny) + 1] += 1
    for c in range(nx * ny):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    for i in range(xs.shape[0]):
        if use[i]:
            c = cell_of(x0, y0, xs[i], ys[i], cell, nx, ny)
            items[fill[c]] = i
            fill[c] += 1
