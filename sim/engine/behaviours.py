"""Behaviours: one function each, and the registry that dispatches on a behaviour id.

A behaviour is ``fn(C, i, tick, v_max) -> (mode, a, b, wants_to_move, action)``: ``C`` the
context bundle :class:`Ctx` (the settings, the robots' tables, the items, the model's outputs),
``i`` the robot, ``v_max`` its speed this tick in m per tick. It reads what sensing found and
may write robot i's own entries only. It returns:

* ``MODE_HEADING``: ``(a, b)`` is a heading vector in the robot's frame (x ahead, y to the
  left), its length the wanted speed in m per tick; :func:`sim.engine.physics.wheels` turns it
  into wheel speeds with ARGoS's turning mechanism (no turn, soft turn, hard turn);
* ``MODE_DIRECT``: ``(a, b)`` are the forward speed (m per tick) and the turn (rad per tick);
* ``action``: ``ACT_NONE``, ``ACT_PICK_UP`` (the visible item) or ``ACT_RECORD`` (a map point).

Avoidance follows ARGoS's foraging controller (footbot_foraging.cpp): when the diffusion
vector is not "weak and straight ahead" the robot heads away from it; going somewhere (home,
an item, an area) it adds the unit vector towards the goal to that (phototaxis plus
diffusion).

Adding a behaviour: a function here (decorated ``@behaviour``) and its declaration in
:mod:`endocrine.sim.host` (``Behaviour(name, doc, profiles)``; ``fn="module:function"`` for one
defined elsewhere). :func:`dispatch_chain` builds the registry from the declarations: the
behaviour id is the index in :data:`endocrine.sim.host.BEHAVIOURS`.
"""
from __future__ import annotations

import importlib
import math
from collections import namedtuple

from numba import njit

from .core import JIT, in_nest, nest_depth, nest_target, rand, wrap
from .data import *  # noqa: F401,F403  (the slot constants)

#: what a behaviour gets besides the robot: the settings vector, the robots' tables (f, i, b),
#: the items (item_f), the areas' centres, the model's outputs O with omap (the O_ slot -> its
#: row, -1 if the model has no such output), the replicate's seed
Ctx = namedtuple("Ctx", "S f i b item_f area_center O omap seed")

#: behaviours are inlined into act() (Numba IR): no call, no reference counts for the context;
#: act() is cached, so they need no cache of their own
behaviour = njit(inline='always', nogil=True, error_model='numpy')
_link = behaviour


@njit(**JIT)
def escape_vector(S, vx, vy):
    """(avoiding?, ex, ey): the unit vector away from the diffusion vector (vx, vy), in the
    robot's frame, when the vector is at least ``delta`` long; else (False, 1, 0), straight on.
    (ARGoS also ignores a strong vector within ``straight_angle`` ahead: its 10 cm readings
    are all near 1, ours are graded over 50 cm, so a length threshold plays that part.)"""
    L = math.sqrt(vx * vx + vy * vy)
    if L < S[S_DELTA]:
        return False, 1.0, 0.0
    return True, -vx / L, -vy / L


@njit(**JIT)
def to_frame(x, y, th, tx, ty):
    """(unit x, unit y, distance) of the point (tx, ty) in the frame of a robot at (x, y, th)."""
    return to_frame_cs(x, y, math.cos(th), math.sin(th), tx, ty)


@njit(**JIT)
def to_frame_cs(x, y, c, s, tx, ty):
    """:func:`to_frame` for a heading given by its cosine and sine (``RF_COS_TH``, ``RF_SIN_TH``:
    sensing's, this tick's heading while the behaviour has not changed it)."""
    ex, ey = tx - x, ty - y
    d = math.sqrt(ex * ex + ey * ey)
    if d == 0.0:
        return 1.0, 0.0, 0.0
    return (ex * c + ey * s) / d, (-ex * s + ey * c) / d, d


@njit("Tuple((float64, float64, boolean))(float64[::1], float64, float64, float64, float64, float64, boolean)", **JIT)
def goal_heading(S, vx, vy, gx, gy, v_max, obstacles_count):
    """(heading x, heading y, avoiding?) to a goal (unit vector gx, gy in the robot's frame):
    ``goal_weight`` x the goal minus the diffusion vector (ARGoS's ReturnToNest adds the goal
    to the escape direction; ours is graded by distance, so near obstacles push hard and far
    ones only nudge). When the two cancel (an obstacle straight between the robot and its
    goal) a robot without noise would stand for ever: it keeps left of the obstacle instead."""
    if obstacles_count and vx * vx + vy * vy >= S[S_DELTA] * S[S_DELTA]:
        g = S[S_GOAL_WEIGHT]
        hx, hy = g * gx - vx, g * gy - vy
        L = math.sqrt(hx * hx + hy * hy)
        if L < 0.2 * g:
            Lv = math.sqrt(vx * vx + vy * vy)
            hx, hy = vy / Lv, -vx / Lv           # the escape direction turned a quarter left
            L = 1.0
        avoiding = abs(wrap(math.atan2(hy, hx) - math.atan2(gy, gx))) > S[S_NO_TURN]
        return v_max * hx / L, v_max * hy / L, avoiding
    return v_max * gx, v_max * gy, False


@behaviour
def random_walk(C, i, tick, v_max):
    """Straight ahead with random turns in place; away from anything the diffusion vector sees."""
    S, f, ri, rb = C.S, C.f, C.i, C.b
    act, ex, ey = escape_vector(S, f[RF_DIFF_X, i], f[RF_DIFF_Y, i])
    if act:
        ri[RI_TURN_LEFT, i] = 0
        rb[RB_AVOID_FLAG, i] = abs(math.atan2(ey, ex)) > S[S_NO_TURN]
        return MODE_HEADING, v_max * ex, v_max * ey, True, ACT_NONE
    if ri[RI_TURN_LEFT, i] > 0:
        ri[RI_TURN_LEFT, i] -= 1
        return MODE_DIRECT, 0.0, f[RF_TURN_DIR, i], False, ACT_NONE
    if rand(C.seed, tick, i, RS_WALK_TURN) < S[S_TURN_P]:
        ang = (rand(C.seed, tick, i, RS_WALK_ANGLE) * 2 - 1) * S[S_MAX_TURN]
        turn = S[S_TURN]
        ri[RI_TURN_LEFT, i] = int(abs(ang) / turn)
        f[RF_TURN_DIR, i] = turn if ang > 0 else -turn
        if ri[RI_TURN_LEFT, i] > 0:
            ri[RI_TURN_LEFT, i] -= 1
            return MODE_DIRECT, 0.0, f[RF_TURN_DIR, i], False, ACT_NONE
    return MODE_HEADING, v_max, 0.0, True, ACT_NONE


@behaviour
def approach_item(C, i, tick, v_max):
    """Drive to the visible item and pick it up within ``pickup`` of the body; obstacles farther
    than the item are ignored."""
    S, f, ri = C.S, C.f, C.i
    it = ri[RI_VIS_ITEM, i]
    if it < 0 or ri[RI_CARRY, i] >= 0:
        return MODE_DIRECT, 0.0, 0.0, False, ACT_NONE
    gx, gy, d = to_frame_cs(f[RF_X, i], f[RF_Y, i], f[RF_COS_TH, i], f[RF_SIN_TH, i], C.item_f[IF_X, it],
                            C.item_f[IF_Y, it])
    radius = S[S_RADIUS]
    if d <= radius + S[S_PICKUP]:
        return MODE_DIRECT, 0.0, 0.0, False, ACT_PICK_UP
    v = min(v_max, max(d - radius, 0.25 * v_max))
    hx, hy, av = goal_heading(S, f[RF_DIFF_X, i], f[RF_DIFF_Y, i], gx, gy, v, f[RF_NEAR_OBST_D, i] < d - radius)
    C.b[RB_AVOID_FLAG, i] = av
    return MODE_HEADING, hx, hy, True, ACT_NONE


@behaviour
def go_home(C, i, tick, v_max):
    """Phototaxis to the nest region: towards the nearest point ``home_depth`` inside it (not
    to one point), with avoidance. An item is deposited on the nest floor (physics)."""
    S, f = C.S, C.f
    x, y = f[RF_X, i], f[RF_Y, i]
    tx, ty = nest_target(S, x, y, S[S_HOME_DEPTH])
    gx, gy, d = to_frame_cs(x, y, f[RF_COS_TH, i], f[RF_SIN_TH, i], tx, ty)
    if d < 0.5 * v_max:
        return MODE_DIRECT, 0.0, 0.0, False, ACT_NONE
    hx, hy, av = goal_heading(S, f[RF_DIFF_X, i], f[RF_DIFF_Y, i], gx, gy, min(v_max, d), True)
    C.b[RB_AVOID_FLAG, i] = av
    return MODE_HEADING, hx, hy, True, ACT_NONE


@behaviour
def idle(C, i, tick, v_max):
    """Rest. In the nest, a robot first drives on, away from the entrance, until it is
    ``rest_depth`` inside (or ``settle_ticks`` have passed), so that it does not block it."""
    S, f, ri = C.S, C.f, C.i
    x, y = f[RF_X, i], f[RF_Y, i]
    rest_depth = S[S_REST_DEPTH]
    if ri[RI_SETTLE, i] < S[S_SETTLE_TICKS] and in_nest(S, x, y) and nest_depth(S, x, y) < rest_depth:
        ri[RI_SETTLE, i] += 1
        tx, ty = nest_target(S, x, y, rest_depth)
        gx, gy, d = to_frame_cs(x, y, f[RF_COS_TH, i], f[RF_SIN_TH, i], tx, ty)
        hx, hy, av = goal_heading(S, f[RF_DIFF_X, i], f[RF_DIFF_Y, i], gx, gy, min(v_max, max(d, 0.5 * v_max)), True)
        C.b[RB_AVOID_FLAG, i] = av
        return MODE_HEADING, hx, hy, True, ACT_NONE
    ri[RI_SETTLE, i] = int(S[S_SETTLE_TICKS])
    return MODE_DIRECT, 0.0, 0.0, False, ACT_NONE


@behaviour
def go_to_area(C, i, tick, v_max):
    """Drive to the centre of the area the model's ``target_area`` output names."""
    centre = C.area_center
    if centre.shape[0] == 0:
        return MODE_DIRECT, 0.0, 0.0, False, ACT_NONE
    f = C.f
    a = int(C.O[C.omap[O_TARGET_AREA], i]) if C.omap[O_TARGET_AREA] >= 0 else 0
    a = max(0, min(a, centre.shape[0] - 1))
    gx, gy, d = to_frame_cs(f[RF_X, i], f[RF_Y, i], f[RF_COS_TH, i], f[RF_SIN_TH, i], centre[a, 0], centre[a, 1])
    hx, hy, av = goal_heading(C.S, f[RF_DIFF_X, i], f[RF_DIFF_Y, i], gx, gy, v_max, True)
    C.b[RB_AVOID_FLAG, i] = av
    return MODE_HEADING, hx, hy, True, ACT_NONE


@behaviour
def hormone_steer(C, i, tick, v_max):
    """Each wheel at the model's left_wheel / right_wheel fraction of full speed."""
    O, omap = C.O, C.omap
    lw = O[omap[O_LEFT_WHEEL], i] if omap[O_LEFT_WHEEL] >= 0 else 0.0
    rw = O[omap[O_RIGHT_WHEEL], i] if omap[O_RIGHT_WHEEL] >= 0 else 0.0
    lw = max(0.0, min(1.0, lw)) * v_max
    rw = max(0.0, min(1.0, rw)) * v_max
    return MODE_DIRECT, (lw + rw) / 2, (rw - lw) / C.S[S_AXLE], lw + rw > 0, ACT_NONE


@behaviour
def wall_follow(C, i, tick, v_max):
    """Keep the nearest wall on the right at half the avoidance range, recording map points."""
    S, f = C.S, C.f
    wd = f[RF_NEAR_WALL_D, i]
    rng = S[S_AVOID_RANGE]
    if wd < rng:
        wa = math.atan2(f[RF_NEAR_WALL_Y, i] - f[RF_Y, i], f[RF_NEAR_WALL_X, i] - f[RF_X, i])
        err = wd - rng / 2
        desired = wa + math.pi / 2 + max(-0.8, min(0.8, -3.0 * err))
        ang = wrap(desired - f[RF_TH, i])
        turn = S[S_TURN]
        return MODE_DIRECT, (v_max if abs(ang) < 0.6 else 0.0), max(-turn, min(turn, ang)), True, ACT_RECORD
    return MODE_DIRECT, v_max, 0.0, True, ACT_NONE


@behaviour
def avoid(C, i, tick, v_max):
    """Move away from whatever the diffusion vector sees (straight on when nothing is near)."""
    S = C.S
    act, ex, ey = escape_vector(S, C.f[RF_DIFF_X, i], C.f[RF_DIFF_Y, i])
    C.b[RB_AVOID_FLAG, i] = act and abs(math.atan2(ey, ex)) > S[S_NO_TURN]
    return MODE_HEADING, v_max * ex, v_max * ey, True, ACT_NONE


# ---- the registry ------------------------------------------------------------------------------
def behaviour_function(decl):
    """The function of a behaviour declared in :mod:`endocrine.sim.host`: ``decl.fn``
    ("module:function"), or the function of its name in this module."""
    if decl.fn:
        mod, _, name = decl.fn.partition(":")
        fn = getattr(importlib.import_module(mod), name, None)
    else:
        fn = globals().get(decl.name)
    if fn is None or not hasattr(fn, "py_func"):
        raise LookupError(f"behaviour '{decl.name}' (sim/host.py) has no compiled function "
                          f"'{decl.fn or __name__ + ':' + decl.name}' (decorate it with @behaviour)")
    return fn


def dispatch_chain(decls):
    """``dispatch(beh, C, i, tick, v_max)``: the behaviour with id ``beh`` (its index in
    ``decls``), one flat chain of tests written from the declarations (no list to keep in step
    with them) and inlined, with every behaviour, into its caller; an unknown id stands still."""
    fns = [behaviour_function(d) for d in decls]
    env = {f"_b{k}": fn for k, fn in enumerate(fns)}
    env.update(MODE_DIRECT=MODE_DIRECT, ACT_NONE=ACT_NONE)
    src = ["def dispatch(beh, C, i, tick, v_max):"]
    src += [f"    if beh == {k}:\n        return _b{k}(C, i, tick, v_max)" for k in range(len(fns))]
    src += ["    return MODE_DIRECT, 0.0, 0.0, False, ACT_NONE"]
    exec(compile("\n".join(src), f"<dispatch of {len(fns)} behaviours>", "exec"), env)
    return _link(env["dispatch"])
