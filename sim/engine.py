"""The simulator's tick phases, compiled with Numba. A replicate's world is a few namedtuples of
arrays (struct of arrays); sim/runner.py binds a model's kernel between the phases:

    events -> sense (grids, sensors, host inputs, messages) -> kernel -> act (behaviours,
    motion, collisions, pickups, energy) -> record (metrics, trace)

Geometry is in metres, one tick is 0.1 s. Random numbers come from a counter-based hash of the
replicate seed, the tick, the robot and a call site, so a replicate's numbers never depend on
other replicates, threads or batch sizes.
"""
from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

# host inputs the simulator computes (rows of HX), outputs it reads, behaviours it runs
HOST_INPUTS = ("avoiding", "collision", "item_visible", "holding", "at_nest", "delivered", "picked_up",
               "demand", "speed_now", "floor", "in_area", "obstacle", "swarm_size")
HOST_OUTPUTS = ("speed", "left_wheel", "right_wheel", "target_area")
BEHAVIOURS = ("random_walk", "approach_item", "go_home", "idle", "go_to_area", "hormone_steer", "wall_follow", "avoid")
METRICS = ("tick", "items_delivered", "energy", "energy_efficiency", "food_per_energy", "target_pct",
           "mapped_points", "correct_pct")
(I_AVOIDING, I_COLLISION, I_ITEM_VISIBLE, I_HOLDING, I_AT_NEST, I_DELIVERED, I_PICKED_UP, I_DEMAND,
 I_SPEED_NOW, I_FLOOR, I_IN_AREA, I_OBSTACLE, I_SWARM_SIZE) = range(len(HOST_INPUTS))
B_RANDOM_WALK, B_APPROACH, B_GO_HOME, B_IDLE, B_GO_TO_AREA, B_STEER, B_WALL_FOLLOW, B_AVOID = range(len(BEHAVIOURS))
MAP_CELL = 0.15   # the 15 cm rule of the Chapter 3 metric

World = namedtuple("World", [
    # wall_group: -2 outer boundary, -1 unnamed wall, k >= 0 the k-th named wall
    "walls", "wall_group", "reg_rect", "reg_kind", "reg_area", "area_center", "area_rect", "nest_center",
    "floor_factor", "bbox", "cfg", "icfg", "type_best"])
Rep = namedtuple("Rep", [
    "x", "y", "th", "typ", "active", "carry", "energy", "wear", "turn_left", "turn_dir", "avoid_flag", "escape", "avoid_dir",
    "delivered_ev", "picked_ev", "speed_now", "beh", "target", "target_item",
    "item_x", "item_y", "item_state", "item_area", "wall_on", "area_floor",
    "HX", "counters", "seed", "rcell_start", "rcell_items", "ccell_start", "ccell_items", "icell_start",
    "icell_items", "map_head", "map_next", "map_x", "map_y",
    "msg_off", "msg_src", "msg_dist", "msg_bear", "near_wall_x", "near_wall_y", "near_wall_d",
    "near_rob_d", "near_rob_b", "front_block", "front_side", "vis_item"])

# cfg (float64) indices
(C_DT, C_RADIUS, C_SPEED, C_TURN, C_AXLE, C_PROX, C_CONE, C_CAMERA, C_RAB, C_E_FWD, C_E_TURN, C_E_STILL,
 C_E_CARRY, C_PICKUP, C_ITEM_VALUE, C_TURN_P, C_MAX_TURN, C_ZETA, C_DEMAND_T, C_ALLOT, C_P0, C_P1, C_P2, C_P3,
 C_P4, C_FCELL, C_CCELL, C_ICELL, C_ESCAPE) = range(29)
N_CFG = 29
# icfg (int64) indices
(K_ENERGY_POLY, K_RESPAWN, K_STOP, K_ITEMS_TOTAL, K_SAMPLE, K_RAB_ON, K_FNX, K_FNY, K_CNX, K_CNY, K_INX, K_INY,
 K_MNX, K_MNY, K_NAREAS) = range(15)
N_ICFG = 15
# counters (int64)
CT_DELIVERED, CT_ACTIVE, CT_STOP_TICK, CT_NMAP, CT_NMSG = range(5)

GOLDEN = np.uint64(0x9E3779B97F4A7C15)


@njit(cache=True, nogil=True)
def _mix(z):
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@njit(cache=True, nogil=True)
def rand(seed, tick, robot, site):
    """Uniform [0, 1) for (replicate seed, tick, robot, call site)."""
    k = np.uint64(tick) * GOLDEN + np.uint64(robot) * np.uint64(0xD6E8FEB86659FD93) + np.uint64(site) * np.uint64(0xA0761D6478BD642F)
    z = _mix(np.uint64(seed) ^ _mix(k))
    return float(z >> np.uint64(11)) * (1.0 / 9007199254740992.0)


# ---- geometry ----------------------------------------------------------------------------
@njit(cache=True, nogil=True)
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
    return math.hypot(px - cx, py - cy), cx, cy


@njit(cache=True, nogil=True)
def segments_cross(ax, ay, bx, by, cx, cy, dx, dy):
    """Do segments AB and CD intersect (touching counts)?"""
    d1 = (dx - cx) * (ay - cy) - (dy - cy) * (ax - cx)
    d2 = (dx - cx) * (by - cy) - (dy - cy) * (bx - cx)
    d3 = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    d4 = (bx - ax) * (dy - ay) - (by - ay) * (dx - ax)
    if ((d1 > 0 and d2 < 0) or (d1 < 0 and d2 > 0)) and ((d3 > 0 and d4 < 0) or (d3 < 0 and d4 > 0)):
        return True
    return False


@njit(cache=True, nogil=True)
def line_of_sight(W, R, x1, y1, x2, y2):
    walls = W.walls
    for k in range(walls.shape[0]):
        if R.wall_on[k] and segments_cross(x1, y1, x2, y2, walls[k, 0], walls[k, 1], walls[k, 2], walls[k, 3]):
            return False
    return True


@njit(cache=True, nogil=True)
def wrap(a):
    while a > math.pi:
        a -= 2 * math.pi
    while a <= -math.pi:
        a += 2 * math.pi
    return a


@njit(cache=True, nogil=True)
def region_at(W, x, y, kind):
    """Index of the first region of a kind (0 nest, 1 area) containing the point, or -1."""
    rr = W.reg_rect
    for k in range(rr.shape[0]):
        if W.reg_kind[k] == kind and rr[k, 0] <= x <= rr[k, 2] and rr[k, 1] <= y <= rr[k, 3]:
            return k
    return -1


# ---- grids (counting sort into cells) ------------------------------------------------------
@njit(cache=True, nogil=True)
def cell_of(W, x, y, cell, nx, ny):
    cx = int((x - W.bbox[0]) / cell)
    cy = int((y - W.bbox[1]) / cell)
    cx = 0 if cx < 0 else (nx - 1 if cx >= nx else cx)
    cy = 0 if cy < 0 else (ny - 1 if cy >= ny else cy)
    return cy * nx + cx


@njit(cache=True, nogil=True)
def build_grid(W, xs, ys, use, cell, nx, ny, start, items):
    start[:] = 0
    for i in range(xs.shape[0]):
        if use[i]:
            start[cell_of(W, xs[i], ys[i], cell, nx, ny) + 1] += 1
    for c in range(nx * ny):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    for i in range(xs.shape[0]):
        if use[i]:
            c = cell_of(W, xs[i], ys[i], cell, nx, ny)
            items[fill[c]] = i
            fill[c] += 1


# ---- events ------------------------------------------------------------------------------
@njit(cache=True, nogil=True)
def place_robot(W, R, i, tick, start_rect):
    """Put robot i at a free random spot of the start rectangle (tries 1000 times)."""
    r = W.cfg[C_RADIUS]
    for attempt in range(1000):
        x = start_rect[0] + r + rand(R.seed[0], tick, i, 1000 + 2 * attempt) * (start_rect[2] - start_rect[0] - 2 * r)
        y = start_rect[1] + r + rand(R.seed[0], tick, i, 1001 + 2 * attempt) * (start_rect[3] - start_rect[1] - 2 * r)
        if free_spot(W, R, i, x, y, -1):
            R.x[i], R.y[i] = x, y
            R.th[i] = (rand(R.seed[0], tick, i, 999) * 2 - 1) * math.pi
            return True
    return False


@njit(cache=True, nogil=True)
def free_spot(W, R, i, x, y, grid_ok):
    """No wall and no active robot other than i closer than the body radius."""
    r = W.cfg[C_RADIUS]
    walls = W.walls
    for k in range(walls.shape[0]):
        if R.wall_on[k]:
            d, _, _ = seg_point(walls[k, 0], walls[k, 1], walls[k, 2], walls[k, 3], x, y)
            if d < r:
                return False
    if grid_ok < 0:
        for j in range(R.x.shape[0]):
            if j != i and R.active[j] and math.hypot(R.x[j] - x, R.y[j] - y) < 2 * r:
                return False
        return True
    cell = W.cfg[C_FCELL]
    nx, ny = W.icfg[K_FNX], W.icfg[K_FNY]
    cx = int((x - W.bbox[0]) / cell)
    cy = int((y - W.bbox[1]) / cell)
    for gy in range(max(cy - 1, 0), min(cy + 2, ny)):
        for gx in range(max(cx - 1, 0), min(cx + 2, nx)):
            c = gy * nx + gx
            for q in range(R.rcell_start[c], R.rcell_start[c + 1]):
                j = R.rcell_items[q]
                if j != i and R.active[j] and math.hypot(R.x[j] - x, R.y[j] - y) < 2 * r:
                    return False
    return True


@njit(cache=True, nogil=True)
def apply_events(W, R, tick, ev_tick, ev_kind, ev_a, ev_b, start_rect):
    for e in range(ev_tick.shape[0]):
        if ev_tick[e] != tick:
            continue
        k = ev_kind[e]
        if k == 0:      # remove the walls of a group
            for w in range(W.walls.shape[0]):
                if W.wall_group[w] == ev_a[e]:
                    R.wall_on[w] = False
        elif k == 1:    # swap two floor types across the areas
            for a in range(R.area_floor.shape[0]):
                if R.area_floor[a] == ev_a[e]:
                    R.area_floor[a] = ev_b[e]
                elif R.area_floor[a] == ev_b[e]:
                    R.area_floor[a] = ev_a[e]
        elif k == 2:    # add robots: activate inactive ones, placed in the start region
            left = ev_a[e]
            for i in range(R.x.shape[0]):
                if left == 0:
                    break
                if not R.active[i]:
                    R.active[i] = True
                    if place_robot(W, R, i, tick, start_rect):
                        left -= 1
                    else:
                        R.active[i] = False
        elif k == 3:    # remove robots: the highest-numbered active ones; a carried item drops
            left = ev_a[e]
            for i in range(R.x.shape[0] - 1, -1, -1):
                if left == 0:
                    break
                if R.active[i]:
                    R.active[i] = False
                    if R.carry[i] >= 0:
                        it = R.carry[i]
                        R.item_state[it] = 0
                        R.item_x[it], R.item_y[it] = R.x[i], R.y[i]
                        R.carry[i] = -1
                    left -= 1
    n_act = 0
    for i in range(R.x.shape[0]):
        if R.active[i]:
            n_act += 1
    R.counters[CT_ACTIVE] = n_act


# ---- sensing -----------------------------------------------------------------------------
@njit(cache=True, nogil=True)
def sense(W, R, tick, need_msgs):
    cfg, icfg = W.cfg, W.icfg
    n = R.x.shape[0]
    r = cfg[C_RADIUS]
    prox, cone, cam = cfg[C_PROX], cfg[C_CONE], cfg[C_CAMERA]
    build_grid(W, R.x, R.y, R.active, cfg[C_FCELL], icfg[K_FNX], icfg[K_FNY], R.rcell_start, R.rcell_items)
    free = R.item_state == 0
    build_grid(W, R.item_x, R.item_y, free, cfg[C_ICELL], icfg[K_INX], icfg[K_INY], R.icell_start, R.icell_items)
    HX = R.HX
    t_s = max(tick * cfg[C_DT], cfg[C_DT])
    demand = 0.0
    if cfg[C_DEMAND_T] > 0:
        demand = cfg[C_DEMAND_T] / cfg[C_ALLOT] - (R.counters[CT_DELIVERED] + 1) / t_s
    walls = W.walls
    for i in range(n):
        if not R.active[i]:
            for q in range(HX.shape[0]):
                HX[q, i] = 0.0
            R.vis_item[i] = -1
            continue
        xi, yi, ti = R.x[i], R.y[i], R.th[i]
        # proximity: nearest wall and nearest robot within range, and what blocks the front
        wd, wx, wy = 1e9, 0.0, 0.0
        block, side, block_d = False, 0.0, 1e9
        for k in range(walls.shape[0]):
            if not R.wall_on[k]:
                continue
            d, cx, cy = seg_point(walls[k, 0], walls[k, 1], walls[k, 2], walls[k, 3], xi, yi)
            d -= r
            if d < wd:
                wd, wx, wy = d, cx, cy
            if d < prox:
                b = wrap(math.atan2(cy - yi, cx - xi) - ti)
                if abs(b) < cone and d < block_d:
                    block, side, block_d = True, b, d
        rd, rb = 1e9, 0.0
        cell = cfg[C_FCELL]
        nx, ny = icfg[K_FNX], icfg[K_FNY]
        cx0 = int((xi - W.bbox[0]) / cell)
        cy0 = int((yi - W.bbox[1]) / cell)
        for gy in range(max(cy0 - 1, 0), min(cy0 + 2, ny)):
            for gx in range(max(cx0 - 1, 0), min(cx0 + 2, nx)):
                c = gy * nx + gx
                for q in range(R.rcell_start[c], R.rcell_start[c + 1]):
                    j = R.rcell_items[q]
                    if j == i:
                        continue
                    d = math.hypot(R.x[j] - xi, R.y[j] - yi) - 2 * r
                    if d < prox:
                        b = wrap(math.atan2(R.y[j] - yi, R.x[j] - xi) - ti)
                        if d < rd:
                            rd, rb = d, b
                        if abs(b) < cone and d < block_d:
                            block, side, block_d = True, b, d
        R.near_wall_d[i], R.near_wall_x[i], R.near_wall_y[i] = wd, wx, wy
        R.near_rob_d[i], R.near_rob_b[i] = rd, rb
        R.front_block[i] = block
        R.front_side[i] = side
        # item camera: the nearest free item in range with line of sight
        best = -1
        if cam > 0:
            # the nearest item in range; line of sight is tested for it alone, and only if
            # that fails are all candidates tested (same answer, far fewer tests)
            best = nearest_item(W, R, xi, yi, cam, False)
            if best >= 0 and not line_of_sight(W, R, xi, yi, R.item_x[best], R.item_y[best]):
                best = nearest_item(W, R, xi, yi, cam, True)
        R.vis_item[i] = best
        nest = region_at(W, xi, yi, 0)
        area_reg = region_at(W, xi, yi, 1)
        HX[I_AVOIDING, i] = 1.0 if R.avoid_flag[i] else 0.0
        HX[I_COLLISION, i] = 1.0 if (wd < prox or rd < prox) else 0.0
        HX[I_ITEM_VISIBLE, i] = 1.0 if best >= 0 else 0.0
        HX[I_HOLDING, i] = 1.0 if R.carry[i] >= 0 else 0.0
        HX[I_AT_NEST, i] = 1.0 if nest >= 0 else 0.0
        HX[I_DELIVERED, i] = 1.0 if R.delivered_ev[i] else 0.0
        HX[I_PICKED_UP, i] = 1.0 if R.picked_ev[i] else 0.0
        HX[I_DEMAND, i] = max(-100.0, min(100.0, demand))
        HX[I_SPEED_NOW, i] = R.speed_now[i]
        HX[I_FLOOR, i] = float(W.reg_area[area_reg]) if area_reg >= 0 else 0.0
        HX[I_IN_AREA, i] = 1.0 if area_reg >= 0 else 0.0
        HX[I_OBSTACLE, i] = 1.0 if wd < prox else 0.0
        HX[I_SWARM_SIZE, i] = float(R.counters[CT_ACTIVE])
    if need_msgs:
        messages(W, R)


@njit(cache=True, nogil=True)
def nearest_item(W, R, xi, yi, cam, need_los):
    cfg, icfg = W.cfg, W.icfg
    best, best_d2 = -1, cam * cam
    icell = cfg[C_ICELL]
    inx, iny = icfg[K_INX], icfg[K_INY]
    ix0 = int((xi - W.bbox[0]) / icell)
    iy0 = int((yi - W.bbox[1]) / icell)
    for gy in range(max(iy0 - 1, 0), min(iy0 + 2, iny)):
        for gx in range(max(ix0 - 1, 0), min(ix0 + 2, inx)):
            c = gy * inx + gx
            for q in range(R.icell_start[c], R.icell_start[c + 1]):
                it = R.icell_items[q]
                dx, dy = R.item_x[it] - xi, R.item_y[it] - yi
                d2 = dx * dx + dy * dy
                if d2 < best_d2 and (not need_los or line_of_sight(W, R, xi, yi, R.item_x[it], R.item_y[it])):
                    best, best_d2 = it, d2
    return best


@njit(cache=True, nogil=True)
def messages(W, R):
    """Range-and-bearing: every active robot within range with line of sight, as a CSR list."""
    cfg, icfg = W.cfg, W.icfg
    n = R.x.shape[0]
    rab = cfg[C_RAB]
    build_grid(W, R.x, R.y, R.active, cfg[C_CCELL], icfg[K_CNX], icfg[K_CNY], R.ccell_start, R.ccell_items)
    cell = cfg[C_CCELL]
    nx, ny = icfg[K_CNX], icfg[K_CNY]
    cap = R.msg_src.shape[0]
    k = 0
    R.msg_off[0] = 0
    for i in range(n):
        if R.active[i]:
            xi, yi = R.x[i], R.y[i]
            cx0 = int((xi - W.bbox[0]) / cell)
            cy0 = int((yi - W.bbox[1]) / cell)
            for gy in range(max(cy0 - 1, 0), min(cy0 + 2, ny)):
                for gx in range(max(cx0 - 1, 0), min(cx0 + 2, nx)):
                    c = gy * nx + gx
                    for q in range(R.ccell_start[c], R.ccell_start[c + 1]):
                        j = R.ccell_items[q]
                        if j == i:
                            continue
                        d = math.hypot(R.x[j] - xi, R.y[j] - yi)
                        if d <= rab and k < cap and line_of_sight(W, R, xi, yi, R.x[j], R.y[j]):
                            R.msg_src[k] = j
                            R.msg_dist[k] = d * 100.0   # cm
                            R.msg_bear[k] = wrap(math.atan2(R.y[j] - yi, R.x[j] - xi) - R.th[i])
                            k += 1
        R.msg_off[i + 1] = k
    R.counters[CT_NMSG] = k


@njit(cache=True, nogil=True)
def gather_inputs(R, xmap, X):
    for q in range(xmap.shape[0]):
        X[q, :] = R.HX[xmap[q], :]


# ---- acting ------------------------------------------------------------------------------
@njit(cache=True, nogil=True)
def steer_to(W, R, i, tx, ty, v):
    """(v, w) turning toward a target, driving when roughly facing it."""
    ang = wrap(math.atan2(ty - R.y[i], tx - R.x[i]) - R.th[i])
    turn = W.cfg[C_TURN]
    if abs(ang) > 0.3:
        return 0.0, (turn if ang > 0 else -turn)
    return v, max(-turn, min(turn, ang))


@njit(cache=True, nogil=True)
def act(W, R, tick, O, omap, state, bmap):
    cfg = W.cfg
    n = R.x.shape[0]
    r = cfg[C_RADIUS]
    dt = cfg[C_DT]
    turn = cfg[C_TURN]
    for i in range(n):
        R.delivered_ev[i] = False
        R.picked_ev[i] = False
    for i in range(n):
        if not R.active[i]:
            continue
        beh = bmap[state[i]]
        R.beh[i] = beh
        # the commanded speed, cm/s: the model's speed output, else the nominal speed
        cmd = cfg[C_SPEED]
        if omap[0] >= 0 and O[omap[0], i] > 0:
            cmd = O[omap[0], i]
        area_reg = region_at(W, R.x[i], R.y[i], 1)
        factor = 1.0
        if area_reg >= 0:
            factor = W.floor_factor[R.typ[i], R.area_floor[W.reg_area[area_reg]]]
        v_max = cmd * factor * R.wear[i] * 0.01 * dt          # m per tick
        v, w = 0.0, 0.0
        avoiding = False
        moving = beh == B_RANDOM_WALK or beh == B_APPROACH or beh == B_GO_HOME or beh == B_GO_TO_AREA
        block = R.front_block[i]
        if beh == B_APPROACH and block and R.vis_item[i] >= 0:
            it = R.vis_item[i]
            if math.hypot(R.item_x[it] - R.x[i], R.item_y[it] - R.y[i]) - r < min(R.near_wall_d[i], R.near_rob_d[i]):
                block = False      # the item is nearer than the obstacle
        if moving and block:
            # turn away until the front is clear, then drive straight for a while
            avoiding = True
            if not R.avoid_flag[i]:     # a new manoeuvre: turn away from the nearest obstacle ...
                R.avoid_dir[i] = -turn if R.front_side[i] > 0 else turn
            w = R.avoid_dir[i]          # ... and keep turning that way until the front is clear
            R.escape[i] = int(cfg[C_ESCAPE])
        elif moving and R.escape[i] > 0:
            avoiding = True
            v = v_max
            R.escape[i] -= 1
        elif beh == B_RANDOM_WALK:
            if R.turn_left[i] > 0:
                w = R.turn_dir[i]
                R.turn_left[i] -= 1
            elif rand(R.seed[0], tick, i, 1) < cfg[C_TURN_P]:
                ang = (rand(R.seed[0], tick, i, 2) * 2 - 1) * cfg[C_MAX_TURN]
                R.turn_left[i] = int(abs(ang) / turn)
                R.turn_dir[i] = turn if ang > 0 else -turn
                w = R.turn_dir[i] if R.turn_left[i] > 0 else 0.0
            else:
                v = v_max
        elif beh == B_APPROACH:
            it = R.vis_item[i]
            if it >= 0:
                d = math.hypot(R.item_x[it] - R.x[i], R.item_y[it] - R.y[i])
                if d <= r + cfg[C_PICKUP] and R.carry[i] < 0:
                    R.carry[i] = it
                    R.item_state[it] = 1
                    R.picked_ev[i] = True
                else:
                    v, w = steer_to(W, R, i, R.item_x[it], R.item_y[it], min(v_max, max(d - r, 0.0)))
        elif beh == B_GO_HOME:
            if region_at(W, R.x[i], R.y[i], 0) >= 0 and R.carry[i] >= 0:
                it = R.carry[i]
                R.carry[i] = -1
                R.delivered_ev[i] = True
                R.counters[CT_DELIVERED] += 1
                if W.icfg[K_RESPAWN] and respawn_item(W, R, it, tick):
                    R.item_state[it] = 0
                else:
                    R.item_state[it] = 2
            else:
                v, w = steer_to(W, R, i, W.nest_center[0], W.nest_center[1], v_max)
        elif beh == B_GO_TO_AREA:
            a = int(O[omap[3], i]) if omap[3] >= 0 else 0
            a = max(0, min(a, W.area_center.shape[0] - 1))
            if W.area_center.shape[0] > 0:
                v, w = steer_to(W, R, i, W.area_center[a, 0], W.area_center[a, 1], v_max)
        elif beh == B_STEER:
            lw = O[omap[1], i] if omap[1] >= 0 else 0.0
            rw = O[omap[2], i] if omap[2] >= 0 else 0.0
            lw = max(0.0, min(1.0, lw)) * v_max
            rw = max(0.0, min(1.0, rw)) * v_max
            v = (lw + rw) / 2
            w = (rw - lw) / cfg[C_AXLE]
        elif beh == B_WALL_FOLLOW:
            if R.near_wall_d[i] < cfg[C_PROX]:
                # keep the wall on the right at half the proximity range
                wa = math.atan2(R.near_wall_y[i] - R.y[i], R.near_wall_x[i] - R.x[i])
                err = R.near_wall_d[i] - cfg[C_PROX] / 2
                desired = wa + math.pi / 2 + max(-0.8, min(0.8, -3.0 * err))
                ang = wrap(desired - R.th[i])
                w = max(-turn, min(turn, ang))
                v = v_max if abs(ang) < 0.6 else 0.0
                record_point(W, R, R.near_wall_x[i], R.near_wall_y[i])
            else:
                v = v_max
        elif beh == B_AVOID:
            ax, ay = 0.0, 0.0
            if R.near_wall_d[i] < cfg[C_PROX]:
                ax += R.x[i] - R.near_wall_x[i]
                ay += R.y[i] - R.near_wall_y[i]
            if R.near_rob_d[i] < cfg[C_PROX]:
                ax -= math.cos(R.th[i] + R.near_rob_b[i])
                ay -= math.sin(R.th[i] + R.near_rob_b[i])
            if ax != 0.0 or ay != 0.0:
                v, w = steer_to(W, R, i, R.x[i] + ax, R.y[i] + ay, v_max)
            else:
                v = v_max
        R.avoid_flag[i] = avoiding
        # move; a move that would overlap a wall or a robot is not made
        th = wrap(R.th[i] + w)
        R.th[i] = th
        moved = False
        if v > 0:
            nxp = R.x[i] + v * math.cos(th)
            nyp = R.y[i] + v * math.sin(th)
            if free_spot(W, R, i, nxp, nyp, 1):
                R.x[i], R.y[i] = nxp, nyp
                moved = True
        R.speed_now[i] = (v / (0.01 * dt)) if moved else 0.0
        if R.carry[i] >= 0:
            R.item_x[R.carry[i]], R.item_y[R.carry[i]] = R.x[i], R.y[i]
        # energy, per second x dt; charged for the commanded motion
        if W.icfg[K_ENERGY_POLY]:
            s = v / (0.01 * dt) if v > 0 else (abs(w) / dt * cfg[C_AXLE] / 2 * 100.0 if w != 0 else 0.0)
            p = cfg[C_P0] + s * (cfg[C_P1] + s * (cfg[C_P2] + s * (cfg[C_P3] + s * cfg[C_P4])))
            R.energy[i] += 2.0 * p * dt
        else:
            e = cfg[C_E_FWD] if v > 0 else (cfg[C_E_TURN] if w != 0 else cfg[C_E_STILL])
            if R.carry[i] >= 0:
                e += cfg[C_E_CARRY]
            R.energy[i] += e * dt
        if cfg[C_ZETA] > 0 and v > 0:
            R.wear[i] = max(0.0, R.wear[i] - cmd * dt / cfg[C_ZETA])


@njit(cache=True, nogil=True)
def respawn_item(W, R, it, tick):
    """Put a delivered item back at a random spot of the area it was picked up in (or, if it
    lay in no area, anywhere outside the nest)."""
    a = R.item_area[it]
    for attempt in range(200):
        if a >= 0:
            x0, y0, x1, y1 = W.area_rect[a, 0], W.area_rect[a, 1], W.area_rect[a, 2], W.area_rect[a, 3]
        else:
            x0, y0, x1, y1 = W.bbox[0], W.bbox[1], W.bbox[2], W.bbox[3]
        x = x0 + rand(R.seed[0], tick, it, 50000 + 2 * attempt) * (x1 - x0)
        y = y0 + rand(R.seed[0], tick, it, 50001 + 2 * attempt) * (y1 - y0)
        if region_at(W, x, y, 0) < 0 and inside_arena(W, R, x, y):
            R.item_x[it], R.item_y[it] = x, y
            return True
    return False


@njit(cache=True, nogil=True)
def inside_arena(W, R, x, y):
    """Away from every wall by 2 cm and inside the outer boundary (ray casting on it)."""
    walls = W.walls
    inside = False
    for k in range(walls.shape[0]):
        d, _, _ = seg_point(walls[k, 0], walls[k, 1], walls[k, 2], walls[k, 3], x, y)
        if R.wall_on[k] and d < 0.02:
            return False
        if W.wall_group[k] == -2:       # the outer boundary
            x1, y1, x2, y2 = walls[k, 0], walls[k, 1], walls[k, 2], walls[k, 3]
            if (y1 > y) != (y2 > y) and x < (x2 - x1) * (y - y1) / (y2 - y1) + x1:
                inside = not inside
    return inside


@njit(cache=True, nogil=True)
def record_point(W, R, px, py):
    """Count a mapped point unless a counted one is within 15 cm (the Chapter 3 metric)."""
    nx, ny = W.icfg[K_MNX], W.icfg[K_MNY]
    cx = int((px - W.bbox[0]) / MAP_CELL)
    cy = int((py - W.bbox[1]) / MAP_CELL)
    for gy in range(max(cy - 1, 0), min(cy + 2, ny)):
        for gx in range(max(cx - 1, 0), min(cx + 2, nx)):
            q = R.map_head[gy * nx + gx]
            while q >= 0:
                if math.hypot(R.map_x[q] - px, R.map_y[q] - py) < MAP_CELL:
                    return False
                q = R.map_next[q]
    k = R.counters[CT_NMAP]
    if k >= R.map_x.shape[0] or not (0 <= cx < nx and 0 <= cy < ny):
        return False
    R.map_x[k], R.map_y[k] = px, py
    c = cy * nx + cx
    R.map_next[k] = R.map_head[c]
    R.map_head[c] = k
    R.counters[CT_NMAP] = k + 1
    return True


# ---- metrics -----------------------------------------------------------------------------
@njit(cache=True, nogil=True)
def record(W, R, tick, out_row, state, n_states, O, omap):
    cfg = W.cfg
    n = R.x.shape[0]
    e = 0.0
    for i in range(n):
        e += R.energy[i]
    delivered = R.counters[CT_DELIVERED]
    total = W.icfg[K_ITEMS_TOTAL]
    out_row[0] = tick
    out_row[1] = delivered
    out_row[2] = e
    e_a = total * cfg[C_ITEM_VALUE]
    out_row[3] = (delivered * cfg[C_ITEM_VALUE] - e) / e_a if e_a > 0 else 0.0
    out_row[4] = delivered / e if e > 0 else 0.0
    target = cfg[C_DEMAND_T] if cfg[C_DEMAND_T] > 0 else float(total)
    out_row[5] = 100.0 * delivered / target if target > 0 else 0.0
    out_row[6] = R.counters[CT_NMAP]
    # correctly categorised: working in, or heading to, an area whose floor suits the robot best
    good, counted = 0, 0
    for i in range(n):
        if not R.active[i]:
            continue
        counted += 1
        a = -1
        reg = region_at(W, R.x[i], R.y[i], 1)
        if reg >= 0:
            a = W.reg_area[reg]
        elif omap[3] >= 0:
            a = int(O[omap[3], i])
        if a >= 0 and a < R.area_floor.shape[0] and W.type_best[R.typ[i], R.area_floor[a]]:
            good += 1
    out_row[7] = 100.0 * good / counted if counted > 0 else 0.0
    for s in range(n_states):
        c = 0
        for i in range(n):
            if R.active[i] and state[i] == s:
                c += 1
        out_row[len(METRICS) + s] = c / max(1, R.counters[CT_ACTIVE])


@njit(cache=True, nogil=True)
def finished(W, R):
    stop = W.icfg[K_STOP]
    if stop == 1:
        return R.counters[CT_DELIVERED] >= W.icfg[K_ITEMS_TOTAL] and W.icfg[K_ITEMS_TOTAL] > 0
    if stop == 2:
        return W.cfg[C_DEMAND_T] > 0 and R.counters[CT_DELIVERED] >= W.cfg[C_DEMAND_T]
    return False
