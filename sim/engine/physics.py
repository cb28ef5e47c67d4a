"""Physics: wheel speeds from a heading (ARGoS's turning mechanism), collisions (a move that
would overlap a wall or a robot is not made: :func:`free_spot`), picking up and depositing
items. :func:`sim.engine.loop.act` applies them robot by robot."""
from __future__ import annotations

import math

from numba import njit

from endocrine.sim.engine.core import CT_AREA_DELIVERED, CT_DELIVERED, CT_ITEMS_DIRTY, CT_ITEMS_VERSION, rand, region_at, seg_point

NO_TURN, SOFT_TURN, HARD_TURN = 0, 1, 2


@njit(cache=True, nogil=True, error_model='numpy')
def wheels_from_heading(S, R, i, hx, hy, v_max):
    """(forward m/tick, turn rad/tick) for a heading vector in the robot's frame, as ARGoS's
    SetWheelSpeedsFromVector: no turn within ``no_turn``; a hard turn (in place) above
    ``hard_turn``; a soft turn (both wheels forward, one slower) above ``soft_turn`` when
    going straight, kept until within ``no_turn`` again."""
    return wheels(S, R.turn_mech, i, hx, hy, v_max)


@njit(cache=True, nogil=True, error_model='numpy')
def wheels(S, turn_mech, i, hx, hy, v_max):
    """:func:`wheels_from_heading` with the robots' turn mechanisms as an array."""
    ang = math.atan2(hy, hx)
    a = abs(ang)
    base = min(math.hypot(hx, hy), v_max)
    mech = turn_mech[i]
    if a <= S.no_turn:
        mech = NO_TURN
    elif a > S.hard_turn:
        mech = HARD_TURN
    elif mech == NO_TURN and a > S.soft_turn:
        mech = SOFT_TURN
    turn_mech[i] = mech
    if mech == NO_TURN:
        s1, s2 = base, base
    elif mech == SOFT_TURN:
        f = (S.hard_turn - a) / S.hard_turn
        s1, s2 = base - base * (1.0 - f), base + base * (1.0 - f)
    else:
        s1, s2 = -v_max, v_max
    if ang > 0:      # turn left: the left wheel is the slow one
        lw, rw = s1, s2
    else:
        lw, rw = s2, s1
    w = (rw - lw) / S.axle
    # a tick never turns past the heading: at 0.1 s a tick a fast robot's hard turn (35 cm/s:
    # 29 degrees a tick) would overshoot the no-turn window forever
    if abs(w) > a:
        w = a if w > 0 else -a
    return 0.5 * (lw + rw), w


@njit(cache=True, nogil=True, error_model='numpy')
def free_spot(W, S, R, i, x, y, grid_ok):
    """No wall and no active robot other than i closer than the body radius (``grid_ok`` < 0:
    without the robot grid, checking every robot)."""
    return free_in(W.walls, R.wall_on, W.wall_box, R.x, R.y, R.active, R.rcell_start, R.rcell_items, S.radius,
                   S.fcell, S.fnx, S.fny, W.bbox[0], W.bbox[1], i, x, y, grid_ok)


@njit(cache=True, nogil=True, error_model='numpy')
def free_in(walls, wall_on, wbox, xs, ys, active, rstart, ritems, r, cell, nx, ny, x0, y0, i, x, y, grid_ok):
    """:func:`free_spot` on arrays: a caller in a per-robot loop takes them out of the world
    tuples once (an array read from a tuple costs an atomic reference-count pair per read)."""
    for k in range(walls.shape[0]):
        if wall_on[k] and wbox[k, 0] - r <= x <= wbox[k, 2] + r and wbox[k, 1] - r <= y <= wbox[k, 3] + r:
            d, _, _ = seg_point(walls[k, 0], walls[k, 1], walls[k, 2], walls[k, 3], x, y)
            if d < r:
                return False
    r2 = 4 * r * r
    if grid_ok < 0:
        for j in range(xs.shape[0]):
            if j != i and active[j] and (xs[j] - x) ** 2 + (ys[j] - y) ** 2 < r2:
                return False
        return True
    cx = int((x - x0) / cell)
    cy = int((y - y0) / cell)
    for gy in range(max(cy - 1, 0), min(cy + 2, ny)):
        for gx in range(max(cx - 1, 0), min(cx + 2, nx)):
            c = gy * nx + gx
            for q in range(rstart[c], rstart[c + 1]):
                j = ritems[q]
                if j != i and active[j] and (xs[j] - x) ** 2 + (ys[j] - y) ** 2 < r2:
                    return False
    return True


@njit(cache=True, nogil=True, error_model='numpy')
def pick_up(R, i, it):
    R.carry[i] = it
    R.item_state[it] = 1
    R.picked_ev[i] = True
    R.counters[CT_ITEMS_VERSION] += 1


@njit(cache=True, nogil=True, error_model='numpy')
def deposit(W, S, R, i, tick):
    """Robot i, carrying, is on the nest floor: its item is deposited (ARGoS's loop functions do
    it whatever the controller's state) and respawns if the scenario says so."""
    it = R.carry[i]
    R.carry[i] = -1
    R.delivered_ev[i] = True
    R.counters[CT_DELIVERED] += 1
    if R.item_area[it] >= 0:
        R.counters[CT_AREA_DELIVERED + R.item_area[it]] += 1
    if S.respawn and respawn_item(W, S, R, it, tick):
        R.item_state[it] = 0
        R.counters[CT_ITEMS_DIRTY] = 1
        R.counters[CT_ITEMS_VERSION] += 1
    else:
        R.item_state[it] = 2


@njit(cache=True, nogil=True, error_model='numpy')
def respawn_item(W, S, R, it, tick):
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


@njit(cache=True, nogil=True, error_model='numpy')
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
