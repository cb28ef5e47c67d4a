"""Sensing: grids, proximity (the avoidance vector and contact), the item camera, the host
inputs of :mod:`endocrine.sim.host`, and range-and-bearing messages.

Proximity follows the foot-bot (spec section 4b): every wall and robot within ``avoid_range``
and within ``avoid_cone`` of the heading adds a reading to a *diffusion vector*, pointing at
it with weight ``1 - distance / avoid_range`` (ARGoS footbot_foraging.cpp, DiffusionVector);
``collision`` is anything within ``contact_range`` (the ring's 10 cm).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from endocrine.sim.engine.core import (CT_ACTIVE, CT_AREA_DELIVERED, CT_DELIVERED, CT_DROPPED, CT_ITEMS_DIRTY, CT_ITEMS_VERSION, CT_NMSG, I_AT_NEST, I_AVOIDING,
                   I_COLLISION, I_DELIVERED, I_DEMAND, I_FLOOR, I_HOLDING, I_IN_AREA, I_ITEM_VISIBLE, I_OBSTACLE,
                   I_PICKED_UP, I_SPEED_NOW, I_SWARM_SIZE, I_AREA_DEMAND, O_TARGET_AREA, build_grid, in_nest, region_in,
                   seg_point, segments_cross, wrap)


@njit(cache=True, nogil=True, error_model='numpy')
def sense(W, S, R, tick, need_msgs):
    n = R.x.shape[0]
    r = S.radius
    rng, contact, cone, cam = S.avoid_range, S.contact_range, S.avoid_cone, S.camera
    build_grid(W.bbox[0], W.bbox[1], R.x, R.y, R.active, S.fcell, S.fnx, S.fny, R.rcell_start, R.rcell_items)
    if R.counters[CT_ITEMS_DIRTY]:
        build_grid(W.bbox[0], W.bbox[1], R.item_x, R.item_y, R.item_state == 0, S.icell, S.inx, S.iny, R.icell_start, R.icell_items)
        R.counters[CT_ITEMS_DIRTY] = 0
    HX = R.HX
    t_s = max(tick * S.dt, S.dt)
    demand = 0.0
    if S.demand_t > 0:
        demand = S.demand_t / (S.allot / S.demand_utt) - (R.counters[CT_DELIVERED] + 1) / (t_s / S.demand_ut)
    demand = max(-100.0, min(100.0, demand))
    walls, wall_on = W.walls, R.wall_on
    xs, ys, ths, active = R.x, R.y, R.th, R.active
    rstart, ritems = R.rcell_start, R.rcell_items
    cell = S.fcell
    nx, ny = S.fnx, S.fny
    reach2 = (rng + 2 * r) ** 2
    reach = rng + r
    wbox = W.wall_box
    los_walls = W.los_walls
    # arrays taken out of R once: an attribute of a tuple read inside a loop can cost an atomic
    # reference count per read (see docs/simulator.md, "The engine")
    r_HX = R.HX
    r_cam_x, r_cam_y, r_cam_ver = R.cam_x, R.cam_y, R.cam_ver
    items_ver = R.counters[CT_ITEMS_VERSION]
    r_active = R.active
    r_avoid_flag = R.avoid_flag
    r_carry = R.carry
    r_delivered_ev = R.delivered_ev
    r_diff_x = R.diff_x
    r_diff_y = R.diff_y
    r_icell_items = R.icell_items
    r_icell_start = R.icell_start
    r_item_state = R.item_state
    r_item_x = R.item_x
    r_item_y = R.item_y
    r_near_obst_d = R.near_obst_d
    r_near_rob_b = R.near_rob_b
    r_near_rob_d = R.near_rob_d
    r_near_wall_d = R.near_wall_d
    r_near_wall_x = R.near_wall_x
    r_near_wall_y = R.near_wall_y
    r_picked_ev = R.picked_ev
    r_rcell_items = R.rcell_items
    r_rcell_start = R.rcell_start
    r_speed_now = R.speed_now
    r_th = R.th
    r_vis_item = R.vis_item
    r_wall_on = R.wall_on
    r_x = R.x
    r_y = R.y
    icell, inx, iny = S.icell, S.inx, S.iny
    bx0, by0 = W.bbox[0], W.bbox[1]
    w_reg_rect, w_reg_kind, w_reg_area = W.reg_rect, W.reg_kind, W.reg_area
    counters = R.counters
    n_active = float(counters[CT_ACTIVE])
    nareas = S.nareas
    for i in range(n):
        if not active[i]:
            for q in range(HX.shape[0]):
                HX[q, i] = 0.0
            r_vis_item[i] = -1
            continue
        xi, yi, ti = xs[i], ys[i], ths[i]
        ci, si = math.cos(ti), math.sin(ti)
        vx, vy = 0.0, 0.0            # the diffusion vector, in the robot's frame
        touch = False
        wd, wx, wy = 1e9, 0.0, 0.0
        for k in range(walls.shape[0]):
            if not wall_on[k] or xi < wbox[k, 0] - reach or xi > wbox[k, 2] + reach or \
                    yi < wbox[k, 1] - reach or yi > wbox[k, 3] + reach:
                continue       # out of range (the nearest wall only matters within it)
            d, cx, cy = seg_point(walls[k, 0], walls[k, 1], walls[k, 2], walls[k, 3], xi, yi)
            d -= r
            if d < wd:
                wd, wx, wy = d, cx, cy
            if d < rng:
                if d < contact:
                    touch = True
                # bearing of the closest point, in the robot's frame
                ex, ey = cx - xi, cy - yi
                fx, fy = ex * ci + ey * si, -ex * si + ey * ci
                L = math.hypot(fx, fy)
                if L > 0 and abs(math.atan2(fy, fx)) <= cone:
                    w = 1.0 - max(d, 0.0) / rng
                    vx += w * fx / L
                    vy += w * fy / L
        rd, rb = 1e9, 0.0
        cx0 = int((xi - bx0) / cell)
        cy0 = int((yi - by0) / cell)
        for gy in range(max(cy0 - 1, 0), min(cy0 + 2, ny)):
            for gx in range(max(cx0 - 1, 0), min(cx0 + 2, nx)):
                c = gy * nx + gx
                for q in range(rstart[c], rstart[c + 1]):
                    j = ritems[q]
                    if j == i:
                        continue
                    ex, ey = xs[j] - xi, ys[j] - yi
                    cd2 = ex * ex + ey * ey
                    if cd2 < reach2:
                        cd = math.sqrt(cd2)
                        d = cd - 2 * r
                        if d < contact:
                            touch = True
                        fx, fy = ex * ci + ey * si, -ex * si + ey * ci
                        b = math.atan2(fy, fx)
                        if d < rd:
                            rd, rb = d, b
                        if cd > 0 and abs(b) <= cone:
                            w = 1.0 - max(d, 0.0) / rng
                            vx += w * fx / cd
                            vy += w * fy / cd
        r_near_wall_d[i], r_near_wall_x[i], r_near_wall_y[i] = wd, wx, wy
        r_near_rob_d[i], r_near_rob_b[i] = rd, rb
        r_diff_x[i], r_diff_y[i] = vx, vy
        r_near_obst_d[i] = min(wd, rd)
        # item camera: the nearest free item in range with line of sight
        best = -1
        if cam > 0 and r_cam_ver[i] == items_ver and r_cam_x[i] == xi and r_cam_y[i] == yi:
            best = r_vis_item[i]          # it has not moved and nothing it could see changed
        elif cam > 0:
            # the nearest item in range; line of sight is tested for it alone, and only if
            # that fails are all candidates tested (same answer, far fewer tests)
            best = nearest_item(r_icell_start, r_icell_items, r_item_x, r_item_y, r_item_state, walls, wall_on, wbox,
                                los_walls, icell, inx, iny, bx0, by0, xi, yi, cam, False)
            if best >= 0 and not _clear_boxed(walls, wall_on, wbox, los_walls, xi, yi, r_item_x[best], r_item_y[best]):
                best = nearest_item(r_icell_start, r_icell_items, r_item_x, r_item_y, r_item_state, walls, wall_on, wbox,
                                    los_walls, icell, inx, iny, bx0, by0, xi, yi, cam, True)
        r_vis_item[i] = best
        r_cam_x[i], r_cam_y[i], r_cam_ver[i] = xi, yi, items_ver
        area_reg = region_in(w_reg_rect, w_reg_kind, xi, yi, 1) if nareas > 0 else -1
        HX[I_AVOIDING, i] = 1.0 if r_avoid_flag[i] else 0.0
        HX[I_COLLISION, i] = 1.0 if touch else 0.0
        HX[I_ITEM_VISIBLE, i] = 1.0 if best >= 0 else 0.0
        HX[I_HOLDING, i] = 1.0 if r_carry[i] >= 0 else 0.0
        HX[I_AT_NEST, i] = 1.0 if in_nest(S, xi, yi) else 0.0
        HX[I_DELIVERED, i] = 1.0 if r_delivered_ev[i] else 0.0
        HX[I_PICKED_UP, i] = 1.0 if r_picked_ev[i] else 0.0
        HX[I_DEMAND, i] = demand
        HX[I_SPEED_NOW, i] = r_speed_now[i]
        HX[I_FLOOR, i] = float(w_reg_area[area_reg]) if area_reg >= 0 else 0.0
        HX[I_IN_AREA, i] = 1.0 if area_reg >= 0 else 0.0
        HX[I_OBSTACLE, i] = 1.0 if wd < rng else 0.0
        HX[I_SWARM_SIZE, i] = n_active
    if need_msgs:
        messages(S, walls, wall_on, wbox, los_walls, W.bbox, xs, ys, ths, active, R.ccell_start, R.ccell_items,
                 R.msg_off, R.msg_src, R.msg_dist, R.msg_bear, R.los_pair, counters)


@njit(cache=True, nogil=True, error_model='numpy')
def nearest_item(istart, iitems, ix, iy, istate, walls, wall_on, wbox, los_walls, icell, inx, iny, x0, y0, xi, yi, cam, need_los):
    """The nearest free item within ``cam`` of (xi, yi) (with line of sight if asked), or -1.
    (Arrays come as arguments, not in the world tuples: see :func:`messages`.)"""
    best, best_d2 = -1, cam * cam
    ix0 = int((xi - x0) / icell)
    iy0 = int((yi - y0) / icell)
    # rings of cells outward from the robot's own; stop once a ring cannot hold anything nearer
    # than the best so far (or than the camera's range)
    for k in range(max(inx, iny)):
        if k >= 1 and ((k - 1) * icell) ** 2 >= best_d2:
            break
        for gy in range(iy0 - k, iy0 + k + 1):
            if gy < 0 or gy >= iny:
                continue
            edge = gy == iy0 - k or gy == iy0 + k
            gx = ix0 - k
            while gx <= ix0 + k:
                if 0 <= gx < inx:
                    c = gy * inx + gx
                    for q in range(istart[c], istart[c + 1]):
                        it = iitems[q]
                        if istate[it] != 0:
                            continue
                        dx, dy = ix[it] - xi, iy[it] - yi
                        d2 = dx * dx + dy * dy
                        if d2 < best_d2 and (not need_los or _clear_boxed(walls, wall_on, wbox, los_walls, xi, yi, ix[it], iy[it])):
                            best, best_d2 = it, d2
                gx += 1 if (edge or k == 0) else 2 * k
    return best


@njit(cache=True, nogil=True, error_model='numpy')
def messages(S, walls, wall_on, wbox, los_walls, bbox, xs, ys, ths, active, cstart, citems, msg_off, msg_src,
             msg_dist, msg_bear, pair, counters):
    """Range-and-bearing: active robots within range with line of sight, as a CSR list; at
    most ``max_msgs`` per robot per tick (the host's max_neighbours), the rest counted.

    Line of sight: no wall crosses the segment between the two robots' centres and, with
    ``S.rab_robots`` (scenario ``sensors.rab_occluded_by_robots``, the default), no third robot's
    body (a disc of ``S.radius``) meets it (:func:`_robots_clear`). The blockers looked at are
    the robots within range of the receiver: for bodies that do not overlap, any disc that meets
    the segment i-j has its centre nearer to i than j is, so none is missed.

    Line of sight is symmetric: robot i tests it for each j > i in range and keeps the answer in
    ``R.los_pair[i, j]``, which j reads at its own turn (j's candidates and i's are found by the
    same grid and the same distance, so the entry is always this tick's). Swarms too large for
    an n x n table (``los_pair`` is 0 x 0) test every pair both ways.

    The arrays come one by one (``R.x`` as ``xs``, ``W.walls`` as ``walls`` and so on), not in
    the world tuples: a function entered with a tuple of arrays increments and later decrements
    the reference count of every array in it, atomically (about 0.6 us for ``R``, every call),
    and an array read from a tuple inside the pair loop costs the same per read (see
    "The engine" in docs/simulator.md)."""
    n = xs.shape[0]
    rab2 = S.rab * S.rab
    shared = pair.shape[0] >= n
    x0, y0 = bbox[0], bbox[1]
    build_grid(x0, y0, xs, ys, active, S.ccell, S.cnx, S.cny, cstart, citems)
    cell = S.ccell
    nx, ny = S.cnx, S.cny
    max_msgs = S.max_msgs
    cap = msg_src.shape[0]
    occlude = S.rab_robots != 0
    r2 = S.radius * S.radius
    # the receiver's robots in range, in the grid's order (the order of its messages)
    nb = np.empty(n, dtype=np.int64)
    nb_x = np.empty(n)
    nb_y = np.empty(n)
    nb_d2 = np.empty(n)
    k = 0
    dropped = 0
    msg_off[0] = 0
    for i in range(n):
        if active[i]:
            xi, yi = xs[i], ys[i]
            got = 0
            m = 0
            cx0 = int((xi - x0) / cell)
            cy0 = int((yi - y0) / cell)
            for gy in range(max(cy0 - 1, 0), min(cy0 + 2, ny)):
                for gx in range(max(cx0 - 1, 0), min(cx0 + 2, nx)):
                    c = gy * nx + gx
                    for q in range(cstart[c], cstart[c + 1]):
                        j = citems[q]
                        if j == i:
                            continue
                        ex, ey = xs[j] - xi, ys[j] - yi
                        d2 = ex * ex + ey * ey
                        if d2 > rab2:
                            continue
                        nb[m], nb_x[m], nb_y[m], nb_d2[m] = j, ex, ey, d2
                        m += 1
            for a in range(m):
                j = nb[a]
                ex, ey, d2 = nb_x[a], nb_y[a], nb_d2[a]
                if shared and j < i:
                    seen = pair[j, i] == 1          # found at j's turn
                else:
                    seen = _clear_boxed(walls, wall_on, wbox, los_walls, xi, yi, xs[j], ys[j])
                    if seen and occlude:
                        seen = _robots_clear(nb_x, nb_y, nb_d2, m, a, ex, ey, d2, r2)
                    if shared:
                        pair[i, j] = 1 if seen else 0
                if seen:
                    if got >= max_msgs or k >= cap:
                        dropped += 1
                        continue
                    msg_src[k] = j
                    msg_dist[k] = math.sqrt(d2) * 100.0   # cm
                    msg_bear[k] = wrap(math.atan2(ey, ex) - ths[i])
                    k += 1
                    got += 1
        msg_off[i + 1] = k
    counters[CT_DROPPED] += dropped
    counters[CT_NMSG] = k


@njit(cache=True, nogil=True, error_model='numpy')
def _robots_clear(nb_x, nb_y, nb_d2, m, a, ex, ey, d2, r2):
    """No robot of the receiver's ``m`` in range but the sender ``a`` has its body (radius
    ``sqrt(r2)``) on the segment from the receiver (the origin) to (ex, ey), ``d2`` its squared
    length. Coordinates are relative to the receiver."""
    reach = math.sqrt(d2) + math.sqrt(r2)
    reach *= reach
    for b in range(m):
        if b == a or nb_d2[b] >= reach:
            continue                  # the sender itself, or too far to reach the segment
        kx, ky = nb_x[b], nb_y[b]
        cr = kx * ey - ky * ex        # |cr| / |e|: its distance from the line
        if cr * cr >= r2 * d2:
            continue
        dot = kx * ex + ky * ey       # where along the segment (0 .. d2) its nearest point lies
        if dot <= 0.0:
            if nb_d2[b] < r2:         # beside the receiver's centre
                return False
        elif dot >= d2:
            fx, fy = kx - ex, ky - ey
            if fx * fx + fy * fy < r2:
                return False
        else:
            return False
    return True


@njit(cache=True, nogil=True, error_model='numpy')
def _clear_boxed(walls, wall_on, wbox, los_walls, x1, y1, x2, y2):
    """Line of sight (:func:`core.line_of_sight`) between two points in the arena: the walls of
    ``los_walls`` only, skipping those whose bounding box misses the segment's (the same answer,
    fewer tests)."""
    lo_x, hi_x = min(x1, x2), max(x1, x2)
    lo_y, hi_y = min(y1, y2), max(y1, y2)
    for q in range(los_walls.shape[0]):
        k = los_walls[q]
        if wbox[k, 2] < lo_x or wbox[k, 0] > hi_x or wbox[k, 3] < lo_y or wbox[k, 1] > hi_y:
            continue
        if wall_on[k] and segments_cross(x1, y1, x2, y2, walls[k, 0], walls[k, 1], walls[k, 2], walls[k, 3]):
            return False
    return True


@njit(cache=True, nogil=True, error_model='numpy')
def area_demand(S, HX, counters, tick, O, omap):
    """The host input ``area_demand``: Eq. 6.2 for the area each robot's ``target_area`` output
    named on the previous tick, counting only the items taken from that area (Section 6.4.2);
    without that output, the swarm-wide demand."""
    n = HX.shape[1]
    if S.demand_t <= 0:
        for i in range(n):
            HX[I_AREA_DEMAND, i] = 0.0
        return
    t_u = max(tick * S.dt, S.dt) / S.demand_ut
    rate = S.area_share * S.demand_t / (S.allot / S.demand_utt)
    for i in range(n):
        if omap[O_TARGET_AREA] >= 0:
            a = int(O[omap[O_TARGET_AREA], i])
            got = counters[CT_AREA_DELIVERED + a] if 0 <= a < S.nareas else 0
        else:
            got = counters[CT_DELIVERED]
        d = rate - (got + 1) / t_u
        HX[I_AREA_DEMAND, i] = max(-100.0, min(100.0, d))


@njit(cache=True, nogil=True, error_model='numpy')
def gather_inputs(HX, xmap, X):
    """The model's inputs: the rows ``xmap`` of the host inputs ``HX`` (``R.HX``)."""
    for q in range(xmap.shape[0]):
        X[q, :] = HX[xmap[q], :]
