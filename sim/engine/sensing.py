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

from .core import JIT, around, build_grid, clear_boxed, in_nest, region_in, seg_point, segments_cross, wrap
from .data import *  # noqa: F401,F403  (the slot constants)


@njit(**JIT)
def sense(W, S, R, tick, need_msgs):
    """Every active robot's proximity, camera and host inputs (``R.HX``); then the messages
    (``need_msgs``: 0 none, else their mode, :data:`MSGS` (or True), :data:`MSGS_NO_BEARING` or
    :data:`MSGS_BEARING_SIGN`: see :func:`messages`)."""
    f, ri, rb = R.f, R.i, R.b
    xs, ys, ths = f[RF_X], f[RF_Y], f[RF_TH]
    active = rb[RB_ACTIVE]
    n = xs.shape[0]
    r = S[S_RADIUS]
    rng, contact, cone, cam = S[S_AVOID_RANGE], S[S_CONTACT_RANGE], S[S_AVOID_CONE], S[S_CAMERA]
    counters = R.counters
    bx0, by0 = W.bbox[0], W.bbox[1]
    cell = S[S_FCELL]
    nx, ny = int(S[S_FNX]), int(S[S_FNY])
    rstart, ritems = R.rcell_start, R.rcell_items
    build_grid(bx0, by0, xs, ys, active, cell, nx, ny, rstart, ritems)
    item_x, item_y, item_state = R.item_f[IF_X], R.item_f[IF_Y], R.item_i[II_STATE]
    icell, inx, iny = S[S_ICELL], int(S[S_INX]), int(S[S_INY])
    istart, iitems = R.icell_start, R.icell_items
    if counters[CT_ITEMS_DIRTY]:
        free = np.empty(item_state.shape[0], dtype=np.bool_)
        for it in range(item_state.shape[0]):
            free[it] = item_state[it] == ITEM_FREE
        build_grid(bx0, by0, item_x, item_y, free, icell, inx, iny, istart, iitems)
        counters[CT_ITEMS_DIRTY] = 0
    HX = R.HX
    t_s = max(tick * S[S_DT], S[S_DT])
    demand = 0.0
    if S[S_DEMAND_T] > 0:
        demand = S[S_DEMAND_T] / (S[S_ALLOT] / S[S_DEMAND_UTT]) - (counters[CT_DELIVERED] + 1) / (t_s / S[S_DEMAND_UT])
    demand = max(-100.0, min(100.0, demand))
    walls, wall_on = W.walls, R.wall_on
    reach2 = (rng + 2 * r) ** 2
    reach = rng + r
    wbox = W.wall_box
    los_walls = W.los_walls
    r_cam_x, r_cam_y, r_cam_lb, r_cam_ver = f[RF_CAM_X], f[RF_CAM_Y], f[RF_CAM_LB], ri[RI_CAM_VER]
    items_ver = counters[CT_ITEMS_VERSION]
    r_avoid_flag = rb[RB_AVOID_FLAG]
    r_carry = ri[RI_CARRY]
    r_delivered_ev = rb[RB_DELIVERED_EV]
    r_picked_ev = rb[RB_PICKED_EV]
    r_diff_x, r_diff_y = f[RF_DIFF_X], f[RF_DIFF_Y]
    r_near_obst_d, r_near_rob_d = f[RF_NEAR_OBST_D], f[RF_NEAR_ROB_D]
    r_near_wall_d, r_near_wall_x, r_near_wall_y = f[RF_NEAR_WALL_D], f[RF_NEAR_WALL_X], f[RF_NEAR_WALL_Y]
    r_speed_now = f[RF_SPEED_NOW]
    r_cos_th, r_sin_th, r_trig_th = f[RF_COS_TH], f[RF_SIN_TH], f[RF_TRIG_TH]
    r_vis_item = ri[RI_VIS_ITEM]
    w_reg_rect, w_reg_kind, w_reg_area = W.reg_rect, W.reg_kind, W.reg_area
    n_active = float(counters[CT_ACTIVE])
    nareas = int(S[S_NAREAS])
    # at 180 degrees or more every bearing is within the cone (atan2 is within [-pi, pi])
    all_cone = cone >= math.pi
    for i in range(n):
        if not active[i]:
            for q in range(HX.shape[0]):
                HX[q, i] = 0.0
            r_vis_item[i] = -1
            continue
        xi, yi, ti = xs[i], ys[i], ths[i]
        # the heading's cosine and sine, kept for act (the behaviours, and a move without a turn);
        # act left them if it had them for the heading it ended the last tick at (the same values)
        if r_trig_th[i] == ti and ti != 0.0:      # (0 and -0 compare equal; their sines do not)
            ci, si = r_cos_th[i], r_sin_th[i]
        else:
            ci, si = math.cos(ti), math.sin(ti)
            r_cos_th[i], r_sin_th[i], r_trig_th[i] = ci, si, ti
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
                if L > 0 and (all_cone or abs(math.atan2(fy, fx)) <= cone):
                    w = 1.0 - max(d, 0.0) / rng
                    vx += w * fx / L
                    vy += w * fy / L
        # the nearest robot's distance
        rd = 1e9
        _, _, gx0, gx1, gy0, gy1 = around(bx0, by0, xi, yi, cell, nx, ny)
        for gy in range(gy0, gy1):
            for gx in range(gx0, gx1):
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
                        if d < rd:
                            rd = d
                        if cd > 0 and (all_cone or abs(math.atan2(fy, fx)) <= cone):
                            w = 1.0 - max(d, 0.0) / rng
                            vx += w * fx / cd
                            vy += w * fy / cd
        r_near_wall_d[i], r_near_wall_x[i], r_near_wall_y[i] = wd, wx, wy
        r_near_rob_d[i] = rd
        r_diff_x[i], r_diff_y[i] = vx, vy
        r_near_obst_d[i] = min(wd, rd)
        # item camera: the nearest free item in range with line of sight
        best = -1
        if cam > 0:
            if r_cam_ver[i] == items_ver and camera_holds(item_x, item_y, walls, wall_on, wbox, los_walls, xi, yi,
                                                         r_cam_x[i], r_cam_y[i], r_cam_lb[i], r_vis_item[i], cam):
                best = r_vis_item[i]
            else:
                best, lb = nearest_item(istart, iitems, item_x, item_y, item_state, walls, wall_on, wbox,
                                        los_walls, icell, inx, iny, bx0, by0, xi, yi, cam)
                r_cam_x[i], r_cam_y[i], r_cam_ver[i], r_cam_lb[i] = xi, yi, items_ver, lb
        r_vis_item[i] = best
        area_reg = region_in(w_reg_rect, w_reg_kind, xi, yi, REG_AREA) if nareas > 0 else -1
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
                 R.msg_off, R.msg_src, R.msg_dist, R.msg_bear, R.los_pair, counters, R.nb_j, R.nb_f,
                 int(need_msgs), r_cos_th, r_sin_th)


#: m: the margin by which the camera's bounds must hold before a search is skipped (the
#: distances' rounding errors are some 1e-15 m)
CAM_MARGIN = 1e-9
#: m: how far past the nearest item the camera's search looks (rings of cells), so that the bound it
#: leaves (``cam_lb``) lets the answer stand for some ticks of driving
CAM_SLACK = 0.25


@njit(**JIT)
def camera_holds(ix, iy, walls, wall_on, wbox, los_walls, xi, yi, ax, ay, lb, best, cam):
    """Would :func:`nearest_item` from (xi, yi) give ``best`` again, the items unchanged since it
    gave it from (ax, ay) with the bound ``lb`` (every other free item at least ``lb`` from
    there, line of sight or not)? Every other item is at least ``lb - moved`` away now; ``best``
    holds if it is in range, in sight and nearer than that by :data:`CAM_MARGIN`; no item, if
    that is beyond the camera's range. Exact: the search's own answer, without its search."""
    if xi == ax and yi == ay:
        return True                    # not moved: the search's answer
    if math.isnan(lb):
        return False                   # NaN: found by the line-of-sight search, no bound kept
    ex, ey = xi - ax, yi - ay
    far = lb - math.sqrt(ex * ex + ey * ey) - CAM_MARGIN
    if best < 0:
        return far > cam
    dx, dy = ix[best] - xi, iy[best] - yi
    d2 = dx * dx + dy * dy
    if not (d2 < cam * cam) or not (math.sqrt(d2) < far):
        return False
    return clear_boxed(walls, wall_on, wbox, los_walls, xi, yi, ix[best], iy[best])


@njit(**JIT)
def nearest_item(istart, iitems, ix, iy, istate, walls, wall_on, wbox, los_walls, icell, inx, iny, x0, y0, xi, yi, cam):
    """(the nearest free item within ``cam`` of (xi, yi) with line of sight, or -1; a lower bound
    on the distance of every other free item, or NaN). Line of sight is tested for the nearest
    item alone, and only if that fails is every candidate tested (the same answer, far fewer
    tests). Rings of cells outward from the robot's own, in a fixed order, the first strictly
    nearest kept; the search stops once a ring cannot hold anything nearer than the best so far
    (or than the camera's range) plus :data:`CAM_SLACK`. The bound (:func:`camera_holds`) is the
    distance of the second nearest item seen, or of the first ring not searched; NaN when the
    line-of-sight search was needed."""
    need_los = False
    ix0 = int((xi - x0) / icell)
    iy0 = int((yi - y0) / icell)
    while True:
        best, best_d2 = -1, cam * cam
        sec_d2 = math.inf                # the second nearest item looked at (in range or not)
        ring_lb = math.inf               # the nearest any item in a ring not searched can be
        for k in range(max(inx, iny)):
            if k >= 1:
                if ((k - 1) * icell) ** 2 >= best_d2 and (k - 1) * icell >= math.sqrt(best_d2) + CAM_SLACK:
                    ring_lb = (k - 1) * icell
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
                            if istate[it] != ITEM_FREE:
                                continue
                            dx, dy = ix[it] - xi, iy[it] - yi
                            d2 = dx * dx + dy * dy
                            if d2 < best_d2 and (not need_los or clear_boxed(walls, wall_on, wbox, los_walls, xi, yi,
                                                                             ix[it], iy[it])):
                                if best >= 0 and best_d2 < sec_d2:
                                    sec_d2 = best_d2
                                best, best_d2 = it, d2
                            elif d2 < sec_d2:
                                sec_d2 = d2
                    gx += 1 if (edge or k == 0) else 2 * k
        if need_los:
            return best, math.nan
        if best < 0 or clear_boxed(walls, wall_on, wbox, los_walls, xi, yi, ix[best], iy[best]):
            return best, min(math.sqrt(sec_d2), ring_lb)
        need_los = True


@njit(**JIT)
def messages(S, walls, wall_on, wbox, los_walls, bbox, xs, ys, ths, active, cstart, citems, msg_off, msg_src,
             msg_dist, msg_bear, pair, counters, nb, nb_f, mode, cos_th, sin_th):
    """Range-and-bearing: active robots within range with line of sight, as a CSR list; at
    most ``max_msgs`` per robot per tick (the host's max_neighbours), the rest counted. The
    bearings (an ``atan2`` each) as ``mode`` says (:data:`MSGS`, :data:`MSGS_NO_BEARING`,
    :data:`MSGS_BEARING_SIGN`; ``cos_th``, ``sin_th``: the receivers' headings' cosines and sines,
    sensing's).

    Line of sight: no wall crosses the segment between the two robots' centres and, with
    ``S_RAB_ROBOTS`` (scenario ``sensors.rab_occluded_by_robots``, the default), no third robot's
    body (a disc of the radius) meets it (:func:`_robots_clear`). The blockers looked at are
    the robots within range of the receiver: for bodies that do not overlap, any disc that meets
    the segment i-j has its centre nearer to i than j is, so none is missed.

    Line of sight is symmetric: robot i tests it for each j > i in range and keeps the answer in
    ``R.los_pair[i, j]``, which j reads at its own turn (j's candidates and i's are found by the
    same grid and the same distance, so the entry is always this tick's). Swarms too large for
    an n x n table (``los_pair`` is 0 x 0) test every pair both ways.

    Both tests decide exactly what testing each wall (robot) in turn does: in large swarms
    (:data:`BLOCKS_FROM`) they test :data:`BLOCK` walls (robots) at a time without branches, by
    the same floating-point operations, which the compiler turns into vector instructions
    (:func:`_walls_clear_blocks`, :func:`_robots_clear_blocks`); below that one at a time, stopping
    at the first that blocks (:func:`clear_boxed`, :func:`_robots_clear`)."""
    n = xs.shape[0]
    rab2 = S[S_RAB] * S[S_RAB]
    shared = pair.shape[0] >= n
    x0, y0 = bbox[0], bbox[1]
    cell = S[S_CCELL]
    nx, ny = int(S[S_CNX]), int(S[S_CNY])
    build_grid(x0, y0, xs, ys, active, cell, nx, ny, cstart, citems)
    max_msgs = int(S[S_MAX_MSGS])
    cap = msg_src.shape[0]
    occlude = S[S_RAB_ROBOTS] != 0.0
    r2 = S[S_RADIUS] * S[S_RADIUS]
    # the receiver's robots in range, in the grid's order (the order of its messages): R's scratch
    nb_x, nb_y, nb_d2 = nb_f[0], nb_f[1], nb_f[2]
    # walls in blocks only for large swarms (at 10 robots one by one was faster, the bounding boxes
    # of short segments missing most walls at once)
    wall_blocks = los_walls.shape[0] >= BLOCK and n >= BLOCKS_FROM
    lw = _los_walls_of(walls, wall_on, los_walls) if wall_blocks else np.empty((8, 0))
    k = 0
    dropped = 0
    msg_off[0] = 0
    for i in range(n):
        if active[i]:
            xi, yi = xs[i], ys[i]
            got = 0
            m = 0
            _, _, gx0, gx1, gy0, gy1 = around(x0, y0, xi, yi, cell, nx, ny)
            for gy in range(gy0, gy1):
                for gx in range(gx0, gx1):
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
                    if wall_blocks:
                        seen = _walls_clear_blocks(lw, xi, yi, xs[j], ys[j])
                    else:
                        seen = clear_boxed(walls, wall_on, wbox, los_walls, xi, yi, xs[j], ys[j])
                    if seen and occlude:
                        if m >= BLOCKS_FROM:
                            seen = _robots_clear_blocks(nb_x, nb_y, nb_d2, m, a, ex, ey, d2, r2)
                        else:
                            seen = _robots_clear(nb_x, nb_y, nb_d2, m, a, ex, ey, d2, r2)
                    if shared:
                        pair[i, j] = 1 if seen else 0
                if seen:
                    if got >= max_msgs or k >= cap:
                        dropped += 1
                        continue
                    msg_src[k] = j
                    dist = math.sqrt(d2)
                    msg_dist[k] = dist * 100.0   # cm
                    if mode == MSGS_NO_BEARING:
                        msg_bear[k] = math.nan
                    elif mode == MSGS_BEARING_SIGN:
                        # the sender's side of the heading (sine of the bearing x distance): far
                        # from 0 it is the bearing's sign (the rounding errors of both are some
                        # 1e-15 of the distance); near it (ahead or behind) the bearing itself
                        side = cos_th[i] * ey - sin_th[i] * ex
                        lim = 1e-9 * dist
                        if side > lim:
                            msg_bear[k] = 1.0
                        elif side < -lim:
                            msg_bear[k] = -1.0
                        else:
                            msg_bear[k] = wrap(math.atan2(ey, ex) - ths[i])
                    else:
                        msg_bear[k] = wrap(math.atan2(ey, ex) - ths[i])
                    k += 1
                    got += 1
        msg_off[i + 1] = k
    counters[CT_DROPPED] += dropped
    counters[CT_NMSG] = k


#: robots (walls) tested at once, without branches, by :func:`_robots_clear_blocks`
#: (:func:`_walls_clear_blocks`): a block of a fixed length the compiler turns into vector
#: instructions; the remainder is tested one by one, stopping at the first blocker
BLOCK = 16
#: the blocks are used from this many robots in range of the receiver on (for the walls: from this many robots
#: in the swarm); below it the one-by-one tests were as fast or faster (benchmarks/messages_micro.py,
#: docs/performance.md)
BLOCKS_FROM = 32


@njit(**JIT)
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


@njit(**JIT)
def _robots_clear_blocks(nb_x, nb_y, nb_d2, m, a, ex, ey, d2, r2):
    """:func:`_robots_clear` for ``m >= BLOCKS_FROM``: blocks of :data:`BLOCK` robots tested without
    branches (its tests as masks, written as its tests and not their converses so that a NaN
    decides alike; a blocker ends the test after its block), then the rest one by one."""
    reach = math.sqrt(d2) + math.sqrt(r2)
    reach *= reach
    lim = r2 * d2
    b0 = 0
    while b0 + BLOCK <= m:
        hits = 0
        for b in range(b0, b0 + BLOCK):
            kx, ky, kd2 = nb_x[b], nb_y[b], nb_d2[b]
            cr = kx * ey - ky * ex
            dot = kx * ex + ky * ey
            fx, fy = kx - ex, ky - ey
            before, past = dot <= 0.0, dot >= d2
            inside = (before & (kd2 < r2)) | ((before ^ True) & past & (fx * fx + fy * fy < r2)) | \
                ((before ^ True) & (past ^ True))
            hits += (b != a) & ((kd2 >= reach) ^ True) & ((cr * cr >= lim) ^ True) & inside
        if hits:
            return False
        b0 += BLOCK
    for b in range(b0, m):
        if b == a or nb_d2[b] >= reach:
            continue
        kx, ky = nb_x[b], nb_y[b]
        cr = kx * ey - ky * ex
        if cr * cr >= lim:
            continue
        dot = kx * ex + ky * ey
        if dot <= 0.0:
            if nb_d2[b] < r2:
                return False
        elif dot >= d2:
            fx, fy = kx - ex, ky - ey
            if fx * fx + fy * fy < r2:
                return False
        else:
            return False
    return True


@njit(**JIT)
def _los_walls_of(walls, wall_on, los_walls):
    """The line-of-sight walls that are on, as rows x1, y1, x2, y2 and their bounding boxes
    (rows 4-7: min x, min y, max x, max y), one column per wall."""
    nl = 0
    for q in range(los_walls.shape[0]):
        if wall_on[los_walls[q]]:
            nl += 1
    out = np.empty((8, nl))
    nl = 0
    for q in range(los_walls.shape[0]):
        w = los_walls[q]
        if wall_on[w]:
            a, b, c, d = walls[w, 0], walls[w, 1], walls[w, 2], walls[w, 3]
            out[0, nl], out[1, nl], out[2, nl], out[3, nl] = a, b, c, d
            out[4, nl], out[5, nl], out[6, nl], out[7, nl] = min(a, c), min(b, d), max(a, c), max(b, d)
            nl += 1
    return out


@njit(**JIT)
def _walls_clear_blocks(lw, ax, ay, bx, by):
    """:func:`clear_boxed` from (ax, ay) to (bx, by) over the walls ``lw`` of :func:`_los_walls_of`:
    no wall crosses the segment. Blocks of :data:`BLOCK` walls are tested without branches by
    the expressions of :func:`segments_cross` (the same floating-point operations, so the same
    answer for every wall), then the rest one by one, as :func:`clear_boxed` does (walls whose
    bounding box misses the segment's skipped)."""
    nl = lw.shape[1]
    q0 = 0
    while q0 + BLOCK <= nl:
        hits = 0
        for q in range(q0, q0 + BLOCK):
            cx, cy, dx, dy = lw[0, q], lw[1, q], lw[2, q], lw[3, q]
            d1 = (dx - cx) * (ay - cy) - (dy - cy) * (ax - cx)
            d2 = (dx - cx) * (by - cy) - (dy - cy) * (bx - cx)
            d3 = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
            d4 = (bx - ax) * (dy - ay) - (by - ay) * (dx - ax)
            hits += (((d1 > 0) & (d2 < 0)) | ((d1 < 0) & (d2 > 0))) & (((d3 > 0) & (d4 < 0)) | ((d3 < 0) & (d4 > 0)))
        if hits:
            return False
        q0 += BLOCK
    lo_x, hi_x = min(ax, bx), max(ax, bx)
    lo_y, hi_y = min(ay, by), max(ay, by)
    for q in range(q0, nl):
        if lw[6, q] < lo_x or lw[4, q] > hi_x or lw[7, q] < lo_y or lw[5, q] > hi_y:
            continue
        if segments_cross(ax, ay, bx, by, lw[0, q], lw[1, q], lw[2, q], lw[3, q]):
            return False
    return True


@njit(**JIT)
def area_demand(S, HX, counters, tick, O, omap):
    """The host input ``area_demand``: Eq. 6.2 for the area each robot's ``target_area`` output
    named on the previous tick, counting only the items taken from that area (Section 6.4.2);
    without that output, the swarm-wide demand."""
    n = HX.shape[1]
    if S[S_DEMAND_T] <= 0:
        for i in range(n):
            HX[I_AREA_DEMAND, i] = 0.0
        return
    t_u = max(tick * S[S_DT], S[S_DT]) / S[S_DEMAND_UT]
    rate = S[S_AREA_SHARE] * S[S_DEMAND_T] / (S[S_ALLOT] / S[S_DEMAND_UTT])
    nareas = int(S[S_NAREAS])
    for i in range(n):
        if omap[O_TARGET_AREA] >= 0:
            a = int(O[omap[O_TARGET_AREA], i])
            got = counters[CT_AREA_DELIVERED + a] if 0 <= a < nareas else 0
        else:
            got = counters[CT_DELIVERED]
        d = rate - (got + 1) / t_u
        HX[I_AREA_DEMAND, i] = max(-100.0, min(100.0, d))


@njit(**JIT)
def gather_inputs(HX, xmap, X):
    """The model's inputs: the rows ``xmap`` of the host inputs ``HX`` (``R.HX``)."""
    for q in range(xmap.shape[0]):
        src = xmap[q]
        for i in range(X.shape[1]):
            X[q, i] = HX[src, i]
