"""Physics: wheel speeds from a heading (ARGoS's turning mechanism), collisions (a move that
would overlap a wall or a robot is not made: :func:`free_in`), picking up and depositing
items. :func:`sim.engine.loop.act` applies them robot by robot."""
from __future__ import annotations

import math

from numba import njit

from .core import JIT, around, rand, ray_crosses, region_in, seg_point
from .data import *  # noqa: F401,F403  (the slot constants)


@njit(inline='always', **JIT)   # one call site (act): inlined, no reference counts
def wheels(S, turn_mech, i, hx, hy, v_max):
    """(forward m/tick, turn rad/tick) for a heading vector in the robot's frame, as ARGoS's
    SetWheelSpeedsFromVector: no turn within ``no_turn``; a hard turn (in place) above
    ``hard_turn``; a soft turn (both wheels forward, one slower) above ``soft_turn`` when
    going straight, kept until within ``no_turn`` again (``turn_mech``: the robots' mechanisms)."""
    if hy == 0.0 and hx > 0.0:
        # straight ahead (the common case): atan2(+-0, x > 0) is +-0 and hypot(x, +-0) is x,
        # exactly (C99 Annex F), and the sign of a zero angle is never read
        ang, base = 0.0, min(hx, v_max)
    else:
        ang = math.atan2(hy, hx)
        base = min(math.hypot(hx, hy), v_max)
    a = abs(ang)
    mech = turn_mech[i]
    no_turn, hard_turn = S[S_NO_TURN], S[S_HARD_TURN]
    if a <= no_turn:
        mech = TURN_NONE
    elif a > hard_turn:
        mech = TURN_HARD
    elif mech == TURN_NONE and a > S[S_SOFT_TURN]:
        mech = TURN_SOFT
    turn_mech[i] = mech
    if mech == TURN_NONE:
        s1, s2 = base, base
    elif mech == TURN_SOFT:
        f = (hard_turn - a) / hard_turn
        s1, s2 = base - base * (1.0 - f), base + base * (1.0 - f)
    else:
        s1, s2 = -v_max, v_max
    if ang > 0:      # turn left: the left wheel is the slow one
        lw, rw = s1, s2
    else:
        lw, rw = s2, s1
    w = (rw - lw) / S[S_AXLE]
    # a tick never turns past the heading: at 0.1 s a tick a fast robot's hard turn (35 cm/s:
    # 29 degrees a tick) would overshoot the no-turn window forever
    if abs(w) > a:
        w = a if w > 0 else -a
    return 0.5 * (lw + rw), w


@njit("boolean(float64[:, ::1], boolean[::1], float64[:, ::1], float64[::1], float64[::1], boolean[::1], int64[::1], "
      "int64[::1], float64, float64, int64, int64, float64, float64, int64, float64, float64, int64)", **JIT)
def free_in(walls, wall_on, wbox, xs, ys, active, rstart, ritems, r, cell, nx, ny, x0, y0, i, x, y, grid_ok):
    """No wall and no active robot other than i closer than the body radius ``r`` at (x, y)
    (``grid_ok`` < 0: without the robot grid, checking every robot). The arrays come one by one:
    a caller in a per-robot loop takes them out of the world tuples once."""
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
    _, _, gx0, gx1, gy0, gy1 = around(x0, y0, x, y, cell, nx, ny)
    for gy in range(gy0, gy1):
        for gx in range(gx0, gx1):
            c = gy * nx + gx
            for q in range(rstart[c], rstart[c + 1]):
                j = ritems[q]
                if j != i and active[j] and (xs[j] - x) ** 2 + (ys[j] - y) ** 2 < r2:
                    return False
    return True


@njit(**JIT)
def pick_up(R, i, it):
    """Robot i takes item ``it`` if it is still free; returns whether it did. Robots act in turn,
    so two that saw the same item at sensing may both reach for it in one tick: the second finds
    it taken (before 2026-12-25 both took it, and the item was delivered twice)."""
    if it < 0 or R.item_i[II_STATE, it] != ITEM_FREE:
        return False
    R.i[RI_CARRY, i] = it
    R.item_i[II_STATE, it] = ITEM_CARRIED
    R.b[RB_PICKED_EV, i] = True
    R.counters[CT_ITEMS_VERSION] += 1
    return True


@njit(**JIT)
def deposit(W, S, R, i, tick):
    """Robot i, carrying, is on the nest floor: its item is deposited (ARGoS's loop functions do
    it whatever the controller's state) and respawns if the scenario says so."""
    it = R.i[RI_CARRY, i]
    R.i[RI_CARRY, i] = -1
    R.b[RB_DELIVERED_EV, i] = True
    R.counters[CT_DELIVERED] += 1
    if R.item_i[II_AREA, it] >= 0:
        R.counters[CT_AREA_DELIVERED + R.item_i[II_AREA, it]] += 1
    if S[S_RESPAWN] != 0.0 and respawn_item(W, S, R, it, tick):
        R.item_i[II_STATE, it] = ITEM_FREE
        R.counters[CT_ITEMS_DIRTY] = 1
        R.counters[CT_ITEMS_VERSION] += 1
    else:
        R.item_i[II_STATE, it] = ITEM_DELIVERED


@njit(**JIT)
def respawn_item(W, S, R, it, tick):
    """Put a delivered item back at a random spot of the area it was picked up in (or, if it
    lay in no area, anywhere outside the nest)."""
    a = R.item_i[II_AREA, it]
    seed = R.seed[0]
    for attempt in range(200):
        if a >= 0:
            x0, y0, x1, y1 = W.area_rect[a, 0], W.area_rect[a, 1], W.area_rect[a, 2], W.area_rect[a, 3]
        else:
            x0, y0, x1, y1 = W.bbox[0], W.bbox[1], W.bbox[2], W.bbox[3]
        x = x0 + rand(seed, tick, it, RS_RESPAWN_X + RS_STRIDE * attempt) * (x1 - x0)
        y = y0 + rand(seed, tick, it, RS_RESPAWN_Y + RS_STRIDE * attempt) * (y1 - y0)
        if region_in(W.reg_rect, W.reg_kind, x, y, REG_NEST) < 0 and inside_arena(W, R.wall_on, x, y):
            R.item_f[IF_X, it], R.item_f[IF_Y, it] = x, y
            return True
    return False


@njit(**JIT)
def inside_arena(W, wall_on, x, y):
    """Away from every wall by 2 cm and inside the outer boundary (the even-odd ray test on it)."""
    walls = W.walls
    inside = False
    for k in range(walls.shape[0]):
        x1, y1, x2, y2 = walls[k, 0], walls[k, 1], walls[k, 2], walls[k, 3]
        d, _, _ = seg_point(x1, y1, x2, y2, x, y)
        if wall_on[k] and d < 0.02:
            return False
        if W.wall_group[k] == WALL_BOUNDARY and ray_crosses(x, y, x1, y1, x2, y2):
            inside = not inside
    return inside
