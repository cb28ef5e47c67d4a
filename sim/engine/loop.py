"""The tick loop, compiled once for every model.

    events -> sense -> the model's kernel -> act (behaviours, physics, deposits, energy, jam
    figures) -> record

The model's kernel arrives as a first-class function (Numba ``FunctionType`` of the kernel
signature every target shares, :mod:`endocrine.backend.runtime`), so this loop is compiled once, cached
on disk, and a new model costs only its own kernel. Everything else arrives in one bundle,
:class:`Args`. :func:`run` advances a replicate from tick ``t0`` to ``t1``: its state stays in
its arrays, so ``sim.runner`` runs a whole replicate in one call and the viewer
(``endocrine view``) steps the same compiled loop a frame at a time.
"""
from __future__ import annotations

import math
import threading
from collections import namedtuple

import numpy as np
from numba import njit, typeof, types

from ..host import BEHAVIOUR_DECLS
from .behaviours import Ctx, dispatch_chain
from .core import JIT, borrowed, dist_to_nest, in_nest, region_in, wrap
from .data import *  # noqa: F401,F403  (the slot constants)
from .energy import charge
from .events import apply_events
from .metrics import finished, record, record_point
from .physics import deposit, free_in, pick_up, wheels
from .sensing import area_demand, gather_inputs, sense

#: the behaviour registry (sim/host.py's declarations, in their order)
dispatch = dispatch_chain(BEHAVIOUR_DECLS)

#: what the loop needs besides the kernel and the world (W, S, R): the model's arrays, the
#: events, what to record. ``status``: int64 [why the last call stopped (LOOP_*), samples taken]
ARGS = (
    ("F", "the model's float state (rows x robots)"), ("I", "its int state (row state_row: the state)"),
    ("X", "its inputs"), ("O", "its outputs"), ("EP", "emissions read this tick"), ("EN", "emissions written"),
    ("off", "the layout's row offsets"), ("fam", "family sizes"), ("P", "the parameter vector"),
    ("xmap", "input row -> its HOST_INPUTS row"), ("omap", "O_ slot -> the output's row, or -1"),
    ("bmap", "state -> behaviour id (B_ slot)"), ("state_row", "the row of I holding the state"),
    ("n_states", "states"), ("need_msgs", "the messages' mode: 0 none, or MSGS, MSGS_NO_BEARING, MSGS_BEARING_SIGN"),
    ("err", "the kernel's error record"),
    ("ev", "events: rows of (tick, EV_ kind, a, b)"), ("start_rect", "where added robots are placed"),
    ("sample_every", "ticks per sample"), ("samples", "sample rows (METRICS, then occupancy)"),
    ("trace_ids", "robots traced"), ("trace", "(ticks, traced, columns)"),
    ("path_every", "ticks per path point, 0 none"), ("paths", "(points, robots, (x, y, state))"),
    ("snap_src", "the reporters' sources (sim.reporters)"), ("snap", "(samples, sources, robots)"),
    ("hist", "float32 (ring, F rows, robots): F after each tick (the viewer's charts), ring 0: none"),
    ("hist_t", "the tick of each ring slot"), ("status", "int64 (2,): LOOP_* of the last call, samples taken"),
)
Args = namedtuple("Args", [a[0] for a in ARGS])
LOOP_TICKS, LOOP_STOP_RULE, LOOP_MODEL_ERROR = 0, 1, 2
#: m: the clearance left after a move, beyond which act() takes free_in's answer as given (the
#: distances' rounding errors are some 1e-15 m in arenas of metres)
CLEAR_MARGIN = 1e-9


@njit(**JIT)
def act(W, S, R, tick, O, omap, state, bmap):
    """Every robot, in index order: its behaviour, wheels, the move (refused if it would overlap),
    pick-up or deposit, energy and wear, and the jam figures."""
    f, ri, rb = R.f, R.i, R.b
    r_x, r_y, r_th = f[RF_X], f[RF_Y], f[RF_TH]
    r_cos_th, r_sin_th, r_trig_th = f[RF_COS_TH], f[RF_SIN_TH], f[RF_TRIG_TH]
    r_active = rb[RB_ACTIVE]
    n = r_x.shape[0]
    dt = S[S_DT]
    r_delivered_ev, r_picked_ev = rb[RB_DELIVERED_EV], rb[RB_PICKED_EV]
    for i in range(n):
        r_delivered_ev[i] = False
        r_picked_ev[i] = False
    st_ticks, st_blocked, st_turning = R.state_t[ST_TICKS], R.state_t[ST_BLOCKED], R.state_t[ST_TURNING]
    n_st = st_ticks.shape[0]
    r_area_floor = R.area_floor
    r_avoid_flag = rb[RB_AVOID_FLAG]
    r_beh = ri[RI_BEH]
    r_blocked_ticks, r_turning_ticks, r_moving_ticks = ri[RI_BLOCKED_TICKS], ri[RI_TURNING_TICKS], ri[RI_MOVING_TICKS]
    r_carry = ri[RI_CARRY]
    item_x, item_y = R.item_f[IF_X], R.item_f[IF_Y]
    r_max_dist = f[RF_MAX_DIST]
    r_near_wall_x, r_near_wall_y = f[RF_NEAR_WALL_X], f[RF_NEAR_WALL_Y]
    r_settle = ri[RI_SETTLE]
    r_speed_now = f[RF_SPEED_NOW]
    r_diff_y = f[RF_DIFF_Y]
    r_typ = ri[RI_TYP]
    r_vis_item = ri[RI_VIS_ITEM]
    r_wear = f[RF_WEAR]
    r_energy = f[RF_ENERGY]
    r_turn_mech = ri[RI_TURN_MECH]
    r_wall_on = R.wall_on
    r_rcell_start = R.rcell_start
    r_rcell_items = R.rcell_items
    r_map_head, r_map_next, r_map_x, r_map_y, r_counters = R.map_head, R.map_next, R.map_x, R.map_y, R.counters
    w_walls = W.walls
    w_wall_box = W.wall_box
    w_reg_rect = W.reg_rect
    w_reg_kind = W.reg_kind
    w_reg_area = W.reg_area
    w_floor_factor = W.floor_factor
    bx0, by0 = W.bbox[0], W.bbox[1]
    radius, fcell, fnx, fny = S[S_RADIUS], S[S_FCELL], int(S[S_FNX]), int(S[S_FNY])
    speed = S[S_SPEED]
    nareas = int(S[S_NAREAS])
    C = Ctx(S, f, ri, rb, R.item_f, W.area_center, O, omap, R.seed[0])
    r_near_obst_d = f[RF_NEAR_OBST_D]
    avoid_range = S[S_AVOID_RANGE]
    # the longest step a robot has made so far this tick (the robots after i have not moved yet)
    max_step = 0.0
    for i in range(n):
        if not r_active[i]:
            continue
        st = state[i]
        th_sensed = r_th[i]
        beh = bmap[st]
        if beh != B_IDLE:
            r_settle[i] = 0
        r_beh[i] = beh
        r_avoid_flag[i] = False
        # the commanded speed, cm/s: the model's speed output, else the nominal speed
        cmd = speed
        if omap[O_SPEED] >= 0 and O[omap[O_SPEED], i] > 0:
            cmd = O[omap[O_SPEED], i]
        factor = 1.0
        if nareas > 0:
            area_reg = region_in(w_reg_rect, w_reg_kind, r_x[i], r_y[i], REG_AREA)
            if area_reg >= 0:
                factor = w_floor_factor[r_typ[i], r_area_floor[w_reg_area[area_reg]]]
        v_max = cmd * factor * r_wear[i] * 0.01 * dt          # m per tick
        # the behaviour registry (sim/host.py's declarations): behaviour id -> its function
        mode, a, b, wants, action = dispatch(beh, C, i, tick, v_max)
        if action == ACT_PICK_UP:
            pick_up(R, i, r_vis_item[i])
        elif action == ACT_RECORD:
            record_point(S, bx0, by0, r_map_head, r_map_next, r_map_x, r_map_y, r_counters, r_near_wall_x[i],
                         r_near_wall_y[i])
        if mode == MODE_HEADING:
            v, w = wheels(S, r_turn_mech, i, a, b, v_max)
        else:
            v, w = a, b
        # turn, then drive unless that overlaps a wall or a robot
        th = wrap(r_th[i] + w)
        r_th[i] = th
        # no turn (and a heading the behaviour left alone, not 0, so that th + 0 is th bit for bit):
        # the straight move's cosine and sine are sensing's
        straight = w == 0.0 and th == th_sensed and th != 0.0
        tried = v > 0
        moved = False
        if v > 0:
            # straight on; if that overlaps, slide: 30 then 60 degrees away from the side the
            # obstacles are on, at the speed's component along that way (bodies pushed along
            # each other, as a physics engine would; without it two touching robots can stand
            # for ever, one trying to pass the other)
            side = -1.0 if r_diff_y[i] > 0 else 1.0
            # sensing's clearance (body to body, exact below the avoidance range and at least it
            # above) less this step and the longest step another robot has made since: if that
            # leaves a margin, no wall and no robot can be within reach of the new place, and
            # free_in would say so (its answer, without its tests)
            clear = min(r_near_obst_d[i], avoid_range) - v - max_step
            for k in range(3):
                a_k = k * 0.5235987755982988
                step = v * math.cos(a_k)
                if k == 0 and straight:
                    c_k, s_k = r_cos_th[i], r_sin_th[i]
                else:
                    c_k, s_k = math.cos(th + side * a_k), math.sin(th + side * a_k)
                    if k == 0:
                        # th + 0 is th: the next tick's sensing takes these (trig_th)
                        r_cos_th[i], r_sin_th[i], r_trig_th[i] = c_k, s_k, th
                nxp = r_x[i] + step * c_k
                nyp = r_y[i] + step * s_k
                if (k == 0 and clear > CLEAR_MARGIN) or \
                        free_in(w_walls, r_wall_on, w_wall_box, r_x, r_y, r_active, r_rcell_start, r_rcell_items,
                                radius, fcell, fnx, fny, bx0, by0, i, nxp, nyp, 1):
                    r_x[i], r_y[i] = nxp, nyp
                    moved = True
                    v = step
                    if step > max_step:
                        max_step = step
                    if r_carry[i] >= 0:
                        item_x[r_carry[i]], item_y[r_carry[i]] = nxp, nyp
                    break
        if r_carry[i] >= 0 and in_nest(S, r_x[i], r_y[i]):
            deposit(W, S, R, i, tick)
        r_speed_now[i] = (v / (0.01 * dt)) if moved else 0.0
        charge(S, r_energy, r_carry, r_wear, i, v, w, cmd)
        # jam figures: wanted to drive and did not: a refused move (blocked by a wall or a robot)
        # or a turn in place (the behaviour chose to turn on the spot)
        if wants:
            r_moving_ticks[i] += 1
            if not moved:
                if tried:
                    r_blocked_ticks[i] += 1
                    if 0 <= st < n_st:
                        st_blocked[st] += 1
                else:
                    r_turning_ticks[i] += 1
                    if 0 <= st < n_st:
                        st_turning[st] += 1
        d = dist_to_nest(S, r_x[i], r_y[i])
        if d > r_max_dist[i]:
            r_max_dist[i] = d
        if 0 <= st < n_st:
            st_ticks[st] += 1


@njit(**JIT)
def snapshot(snap, si, snap_src, F, I, HX, O, active):
    """The per-robot values the declared reporters need, at sample ``si`` (sim.reporters):
    row q of ``snap[si]`` is row ``snap_src[q, 1]`` of F (kind 0), I (1), the host inputs HX (2),
    the outputs O (3), or whether each robot is active (kind 4)."""
    n = F.shape[1]
    for q in range(snap_src.shape[0]):
        kind, row = snap_src[q, 0], snap_src[q, 1]
        for i in range(n):
            if kind == 0:
                snap[si, q, i] = F[row, i]
            elif kind == 1:
                snap[si, q, i] = I[row, i]
            elif kind == 2:
                snap[si, q, i] = HX[row, i]
            elif kind == 3:
                snap[si, q, i] = O[row, i]
            else:
                snap[si, q, i] = 1.0 if active[i] else 0.0


def _run(kernel, W, S, R, A, t0, t1):
    """Ticks t0 .. t1 - 1 of a replicate; returns the tick it stopped at (``A.status[0]`` says
    why: LOOP_TICKS at t1, LOOP_STOP_RULE, LOOP_MODEL_ERROR at the tick the kernel failed)."""
    # every array borrowed (core.borrowed): the caller holds them for the call, and the per-robot
    # code binds and passes them without atomic reference counts
    W, S, R, A = borrowed(W), borrowed(S), borrowed(R), borrowed(A)
    F, I, X, O, EP, EN = A.F, A.I, A.X, A.O, A.EP, A.EN
    off, fam, P, xmap, omap, bmap = A.off, A.fam, A.P, A.xmap, A.omap, A.bmap
    state_row, n_states, need_msgs, err = A.state_row, A.n_states, A.need_msgs, A.err
    ev, start_rect, sample_every, samples = A.ev, A.start_rect, A.sample_every, A.samples
    trace_ids, trace, path_every, paths = A.trace_ids, A.trace, A.path_every, A.paths
    snap_src, snap, hist, hist_t, status = A.snap_src, A.snap, A.hist, A.hist_t, A.status
    n = F.shape[1]
    si = status[1]
    status[0] = LOOP_TICKS
    # R's arrays read once: a tuple's array read inside the loop costs atomic reference counts
    HX, counters = R.HX, R.counters
    msg_off, msg_src, msg_dist, msg_bear = R.msg_off, R.msg_src, R.msg_dist, R.msg_bear
    xs, ys, active = R.f[RF_X], R.f[RF_Y], R.b[RB_ACTIVE]
    nareas = int(S[S_NAREAS])
    for t in range(t0, t1):
        # a call that takes R costs reference counts for every array in it however little it
        # does, so apply_events is entered only on a tick with an event
        for e in range(ev.shape[0]):
            if ev[e, 0] == t:
                apply_events(W, S, R, t, ev, start_rect)
                break
        sense(W, S, R, t, need_msgs)
        if nareas > 0:
            area_demand(S, HX, counters, t, O, omap)
        gather_inputs(HX, xmap, X)
        kernel(n, t, P, F, I, X, O, EP, EN, off, fam, msg_off, msg_src, msg_dist, msg_bear, err)
        if err[KE_KIND] != KERR_NONE:
            status[0] = LOOP_MODEL_ERROR
            status[1] = si
            return t
        for row in range(EP.shape[0]):
            for i in range(EP.shape[1]):
                EP[row, i] = EN[row, i]
        state = I[state_row]
        act(W, S, R, t, O, omap, state, bmap)
        for q in range(trace_ids.shape[0]):
            i = trace_ids[q]
            c = 0
            for row in range(F.shape[0]):
                trace[t, q, c] = F[row, i]
                c += 1
            for row in range(X.shape[0]):
                trace[t, q, c] = X[row, i]
                c += 1
            for row in range(O.shape[0]):
                trace[t, q, c] = O[row, i]
                c += 1
            trace[t, q, c] = state[i]
        if path_every > 0 and t % path_every == 0 and t // path_every < paths.shape[0]:
            k = t // path_every
            for i in range(n):
                paths[k, i, 0] = xs[i] if active[i] else np.nan
                paths[k, i, 1] = ys[i] if active[i] else np.nan
                paths[k, i, 2] = state[i]
        if hist.shape[0] > 0:
            k = (t + 1) % hist.shape[0]
            for row in range(F.shape[0]):
                for i in range(n):
                    hist[k, row, i] = F[row, i]
            hist_t[k] = t + 1
        if (t + 1) % sample_every == 0 and si < samples.shape[0]:
            record(W, S, R, t + 1, samples[si], state, n_states, O, omap)
            if snap_src.shape[0] > 0:
                snapshot(snap, si, snap_src, F, I, HX, O, active)
            si += 1
        if finished(S, counters):
            if si < samples.shape[0]:
                record(W, S, R, t + 1, samples[si], state, n_states, O, omap)
                if snap_src.shape[0] > 0:
                    snapshot(snap, si, snap_src, F, I, HX, O, active)
                si += 1
            status[0] = LOOP_STOP_RULE
            status[1] = si
            return t + 1
    status[1] = si
    return t1


_LOOPS: dict = {}
_BY_SHAPE: dict = {}
_LOCK = threading.Lock()


def _shape_key(x):
    """What Numba's type of an argument depends on, cheaply: an array's dtype, dimensions, layout,
    writability and alignment; a tuple's class and members; a number's class (and for a Python
    int whether it fits int64)."""
    if isinstance(x, np.ndarray):
        fl = x.flags
        return x.dtype, x.ndim, fl.c_contiguous, fl.f_contiguous, fl.writeable, fl.aligned
    if isinstance(x, tuple):
        return (type(x),) + tuple(_shape_key(v) for v in x)
    if type(x) is int:
        return int, -2 ** 63 <= x < 2 ** 63
    return type(x)


def compiled_loop(kernel, args):
    """The loop compiled for the kernel's signature and the types of the other arguments
    (the same for every model and scenario, the runner's and the viewer's, so one cached
    compilation serves them all). The signature (``typeof`` of every array, some milliseconds)
    is worked out once per kernel signature and :func:`_shape_key` of the arguments."""
    ksig = kernel.nopython_signatures[0]
    key = (ksig, tuple(_shape_key(a) for a in args))
    fn = _BY_SHAPE.get(key)
    if fn is not None:
        return fn
    sig = types.int64(types.FunctionType(ksig), *[typeof(a) for a in args])
    with _LOCK:
        fn = _LOOPS.get(sig)
        if fn is None:
            fn = _LOOPS[sig] = njit(sig, **JIT)(_run)
        _BY_SHAPE[key] = fn
    return fn


def run(kernel, W, S, R, A, t0, t1):
    """Ticks t0 .. t1 - 1 of the replicate (W, S, R) with the bundle ``A`` (:class:`Args`);
    returns the tick it stopped at (see :func:`_run`)."""
    args = (W, S, R, A, np.int64(t0), np.int64(t1))
    return compiled_loop(kernel, args)(kernel, *args)
