"""Behaviours: one function each, and the registry that dispatches on a behaviour id.

A behaviour looks at what sensing found and returns ``(mode, a, b, wants_to_move)``:

* ``HEADING``: ``(a, b)`` is a heading vector in the robot's frame (x ahead, y to the left),
  its length the wanted speed in m per tick; :func:`sim.engine.physics.wheels_from_heading`
  turns it into wheel speeds with ARGoS's turning mechanism (no turn, soft turn, hard turn);
* ``DIRECT``: ``(a, b)`` are the forward speed (m per tick) and the turn (rad per tick).

Avoidance follows ARGoS's foraging controller (footbot_foraging.cpp): when the diffusion
vector is not "weak and straight ahead" the robot heads away from it; going somewhere (home,
an item, an area) it adds the unit vector towards the goal to that (phototaxis plus
diffusion). Adding a behaviour: a function here, a line in the registry
(:func:`sim.engine.loop.act` dispatches on the behaviour id, the index in
:data:`endocrine.sim.host.BEHAVIOURS`), and its declaration in :mod:`endocrine.sim.host`.
"""
from __future__ import annotations

import math

from numba import njit

from endocrine.sim.engine.core import O_LEFT, O_RIGHT, O_TARGET_AREA, in_nest, nest_depth, nest_target, rand, wrap

HEADING, DIRECT = 0, 1
#: what act() does for a behaviour after it returns (the behaviour functions are leaves)
ACT_NONE, ACT_PICK_UP, ACT_RECORD = 0, 1, 2


@njit(cache=True, nogil=True, error_model='numpy')
def escape_vector(S, vx, vy):
    """(avoiding?, ex, ey): the unit vector away from the diffusion vector (vx, vy), in the
    robot's frame, when the vector is at least ``delta`` long; else (False, 1, 0), straight on.
    (ARGoS also ignores a strong vector within ``straight_angle`` ahead: its 10 cm readings
    are all near 1, ours are graded over 50 cm, so a length threshold plays that part.)"""
    L = math.sqrt(vx * vx + vy * vy)
    if L < S.delta:
        return False, 1.0, 0.0
    return True, -vx / L, -vy / L


@njit(cache=True, nogil=True, error_model='numpy')
def to_frame(x, y, th, tx, ty):
    """(unit x, unit y, distance) of the point (tx, ty) in the frame of a robot at (x, y, th)."""
    ex, ey = tx - x, ty - y
    d = math.sqrt(ex * ex + ey * ey)
    if d == 0.0:
        return 1.0, 0.0, 0.0
    c, s = math.cos(th), math.sin(th)
    return (ex * c + ey * s) / d, (-ex * s + ey * c) / d, d


@njit(cache=True, nogil=True, error_model='numpy')
def goal_heading(S, vx, vy, gx, gy, v_max, obstacles_count):
    """(heading x, heading y, avoiding?) to a goal (unit vector gx, gy in the robot's frame):
    ``goal_weight`` x the goal minus the diffusion vector (ARGoS's ReturnToNest adds the goal
    to the escape direction; ours is graded by distance, so near obstacles push hard and far
    ones only nudge). When the two cancel (an obstacle straight between the robot and its
    goal) a robot without noise would stand for ever: it keeps left of the obstacle instead."""
    if obstacles_count and vx * vx + vy * vy >= S.delta * S.delta:
        g = S.goal_weight
        hx, hy = g * gx - vx, g * gy - vy
        L = math.sqrt(hx * hx + hy * hy)
        if L < 0.2 * g:
            Lv = math.sqrt(vx * vx + vy * vy)
            hx, hy = vy / Lv, -vx / Lv           # the escape direction turned a quarter left
            L = 1.0
        avoiding = abs(wrap(math.atan2(hy, hx) - math.atan2(gy, gx))) > S.no_turn
        return v_max * hx / L, v_max * hy / L, avoiding
    return v_max * gx, v_max * gy, False


# Each behaviour: (W, S, R, i, tick, v_max, O, omap) -> (mode, a, b, wants_to_move, action).
# They only read and write robot i's entries and call functions of scalars (and S): a Numba
# function that passes the world's array tuples on to another function pays reference counts
# for every array in them on each call, which per robot per tick costs more than the work.
@njit(cache=True, nogil=True, error_model='numpy')
def random_walk(W, S, R, i, tick, v_max, O, omap):
    """Straight ahead with random turns in place; away from anything the diffusion vector sees."""
    act, ex, ey = escape_vector(S, R.diff_x[i], R.diff_y[i])
    if act:
        R.turn_left[i] = 0
        R.avoid_flag[i] = abs(math.atan2(ey, ex)) > S.no_turn
        return HEADING, v_max * ex, v_max * ey, True, ACT_NONE
    if R.turn_left[i] > 0:
        R.turn_left[i] -= 1
        return DIRECT, 0.0, R.turn_dir[i], False, ACT_NONE
    if rand(R.seed[0], tick, i, 1) < S.turn_p:
        ang = (rand(R.seed[0], tick, i, 2) * 2 - 1) * S.max_turn
        R.turn_left[i] = int(abs(ang) / S.turn)
        R.turn_dir[i] = S.turn if ang > 0 else -S.turn
        if R.turn_left[i] > 0:
            R.turn_left[i] -= 1
            return DIRECT, 0.0, R.turn_dir[i], False, ACT_NONE
    return HEADING, v_max, 0.0, True, ACT_NONE


@njit(cache=True, nogil=True, error_model='numpy')
def approach_item(W, S, R, i, tick, v_max, O, omap):
    """Drive to the visible item and pick it up within ``pickup`` of the body; obstacles farther
    than the item are ignored."""
    it = R.vis_item[i]
    if it < 0 or R.carry[i] >= 0:
        return DIRECT, 0.0, 0.0, False, ACT_NONE
    gx, gy, d = to_frame(R.x[i], R.y[i], R.th[i], R.item_x[it], R.item_y[it])
    if d <= S.radius + S.pickup:
        return DIRECT, 0.0, 0.0, False, ACT_PICK_UP
    v = min(v_max, max(d - S.radius, 0.25 * v_max))
    hx, hy, av = goal_heading(S, R.diff_x[i], R.diff_y[i], gx, gy, v, R.near_obst_d[i] < d - S.radius)
    R.avoid_flag[i] = av
    return HEADING, hx, hy, True, ACT_NONE


@njit(cache=True, nogil=True, error_model='numpy')
def go_home(W, S, R, i, tick, v_max, O, omap):
    """Phototaxis to the nest region: towards the nearest point ``home_depth`` inside it (not
    to one point), with avoidance. An item is deposited on the nest floor (physics)."""
    tx, ty = nest_target(S, R.x[i], R.y[i], S.home_depth)
    gx, gy, d = to_frame(R.x[i], R.y[i], R.th[i], tx, ty)
    if d < 0.5 * v_max:
        return DIRECT, 0.0, 0.0, False, ACT_NONE
    hx, hy, av = goal_heading(S, R.diff_x[i], R.diff_y[i], gx, gy, min(v_max, d), True)
    R.avoid_flag[i] = av
    return HEADING, hx, hy, True, ACT_NONE


@njit(cache=True, nogil=True, error_model='numpy')
def idle(W, S, R, i, tick, v_max, O, omap):
    """Rest. In the nest, a robot first drives on, away from the entrance, until it is
    ``rest_depth`` inside (or ``settle_ticks`` have passed), so that it does not block it."""
    x, y = R.x[i], R.y[i]
    if R.settle[i] < S.settle_ticks and in_nest(S, x, y) and nest_depth(S, x, y) < S.rest_depth:
        R.settle[i] += 1
        tx, ty = nest_target(S, x, y, S.rest_depth)
        gx, gy, d = to_frame(x, y, R.th[i], tx, ty)
        hx, hy, av = goal_heading(S, R.diff_x[i], R.diff_y[i], gx, gy, min(v_max, max(d, 0.5 * v_max)), True)
        R.avoid_flag[i] = av
        return HEADING, hx, hy, True, ACT_NONE
    R.settle[i] = S.settle_ticks
    return DIRECT, 0.0, 0.0, False, ACT_NONE


@njit(cache=True, nogil=True, error_model='numpy')
def go_to_area(W, S, R, i, tick, v_max, O, omap):
    """Drive to the centre of the area the model's ``target_area`` output names."""
    if W.area_center.shape[0] == 0:
        return DIRECT, 0.0, 0.0, False, ACT_NONE
    a = int(O[omap[O_TARGET_AREA], i]) if omap[O_TARGET_AREA] >= 0 else 0
    a = max(0, min(a, W.area_center.shape[0] - 1))
    gx, gy, d = to_frame(R.x[i], R.y[i], R.th[i], W.area_center[a, 0], W.area_center[a, 1])
    hx, hy, av = goal_heading(S, R.diff_x[i], R.diff_y[i], gx, gy, v_max, True)
    R.avoid_flag[i] = av
    return HEADING, hx, hy, True, ACT_NONE


@njit(cache=True, nogil=True, error_model='numpy')
def hormone_steer(W, S, R, i, tick, v_max, O, omap):
    """Each wheel at the model's left_wheel / right_wheel fraction of full speed."""
    lw = O[omap[O_LEFT], i] if omap[O_LEFT] >= 0 else 0.0
    rw = O[omap[O_RIGHT], i] if omap[O_RIGHT] >= 0 else 0.0
    lw = max(0.0, min(1.0, lw)) * v_max
    rw = max(0.0, min(1.0, rw)) * v_max
    return DIRECT, (lw + rw) / 2, (rw - lw) / S.axle, lw + rw > 0, ACT_NONE


@njit(cache=True, nogil=True, error_model='numpy')
def wall_follow(W, S, R, i, tick, v_max, O, omap):
    """Keep the nearest wall on the right at half the avoidance range, recording map points."""
    if R.near_wall_d[i] < S.avoid_range:
        wa = math.atan2(R.near_wall_y[i] - R.y[i], R.near_wall_x[i] - R.x[i])
        err = R.near_wall_d[i] - S.avoid_range / 2
        desired = wa + math.pi / 2 + max(-0.8, min(0.8, -3.0 * err))
        ang = wrap(desired - R.th[i])
        return DIRECT, (v_max if abs(ang) < 0.6 else 0.0), max(-S.turn, min(S.turn, ang)), True, ACT_RECORD
    return DIRECT, v_max, 0.0, True, ACT_NONE


@njit(cache=True, nogil=True, error_model='numpy')
def avoid(W, S, R, i, tick, v_max, O, omap):
    """Move away from whatever the diffusion vector sees (straight on when nothing is near)."""
    act, ex, ey = escape_vector(S, R.diff_x[i], R.diff_y[i])
    R.avoid_flag[i] = act and abs(math.atan2(ey, ex)) > S.no_turn
    return HEADING, v_max * ex, v_max * ey, True, ACT_NONE
