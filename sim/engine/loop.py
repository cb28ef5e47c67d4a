"""The tick loop, compiled once for every model.

    events -> sense -> the model's kernel -> act (behaviours, physics, deposits, energy, jam
    figures) -> record

The model's kernel arrives as a first-class function (Numba ``FunctionType`` of the kernel
signature every target shares, :mod:`endocrine.backend.runtime`), so this loop is compiled once, cached
on disk, and a new model costs only its own kernel.
"""
from __future__ import annotations

import math
import threading

import numpy as np
from numba import njit, typeof, types

from endocrine.sim.engine.behaviours import (ACT_NONE, ACT_PICK_UP, ACT_RECORD, DIRECT, HEADING, approach_item, avoid, go_home,
                         go_to_area, hormone_steer, idle, random_walk, wall_follow)
from endocrine.sim.engine.core import (B_APPROACH, B_AVOID, B_GO_HOME, B_GO_TO_AREA, B_IDLE, B_RANDOM_WALK, B_STEER, B_WALL_FOLLOW,
                   O_SPEED, dist_to_nest, in_nest, region_in, wrap)
from endocrine.sim.engine.energy import charge_in
from endocrine.sim.engine.events import apply_events
from endocrine.sim.engine.metrics import finished, record, record_point
from endocrine.sim.engine.physics import deposit, free_in, pick_up, wheels
from endocrine.sim.engine.sensing import area_demand, gather_inputs, sense


@njit(cache=True, nogil=True, error_model='numpy')
def act(W, S, R, tick, O, omap, state, bmap):
    """Every robot, in index order: its behaviour, wheels, the move (refused if it would overlap),
    pick-up or deposit, energy and wear, and the jam figures."""
    n = R.x.shape[0]
    dt = S.dt
    for i in range(n):
        R.delivered_ev[i] = False
        R.picked_ev[i] = False
    n_st = R.state_ticks.shape[0]
    # arrays taken out of R once (see docs/simulator.md, "The engine")
    r_active = R.active
    r_area_floor = R.area_floor
    r_avoid_flag = R.avoid_flag
    r_beh = R.beh
    r_blocked_ticks = R.blocked_ticks
    r_turning_ticks = R.turning_ticks
    r_carry = R.carry
    r_item_x = R.item_x
    r_item_y = R.item_y
    r_max_dist = R.max_dist
    r_moving_ticks = R.moving_ticks
    r_near_wall_x = R.near_wall_x
    r_near_wall_y = R.near_wall_y
    r_settle = R.settle
    r_speed_now = R.speed_now
    r_state_ticks = R.state_ticks
    r_state_blocked = R.state_blocked
    r_state_turning = R.state_turning
    r_diff_y = R.diff_y
    r_th = R.th
    r_typ = R.typ
    r_vis_item = R.vis_item
    r_wear = R.wear
    r_x = R.x
    r_y = R.y
    r_energy = R.energy
    r_turn_mech = R.turn_mech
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
    radius, fcell, fnx, fny = S.radius, S.fcell, S.fnx, S.fny
    for i in range(n):
        if not r_active[i]:
            continue
        st = state[i]
        beh = bmap[st]
        if beh != B_IDLE:
            r_settle[i] = 0
        r_beh[i] = beh
        r_avoid_flag[i] = False
        # the commanded speed, cm/s: the model's speed output, else the nominal speed
        cmd = S.speed
        if omap[O_SPEED] >= 0 and O[omap[O_SPEED], i] > 0:
            cmd = O[omap[O_SPEED], i]
        factor = 1.0
        if S.nareas > 0:
            area_reg = region_in(w_reg_rect, w_reg_kind, r_x[i], r_y[i], 1)
            if area_reg >= 0:
                factor = w_floor_factor[r_typ[i], r_area_floor[w_reg_area[area_reg]]]
        v_max = cmd * factor * r_wear[i] * 0.01 * dt          # m per tick
        # the behaviour registry: behaviour id (the index in sim.host.BEHAVIOURS) -> its function
        # (dispatched here, not in a function of its own: see docs/simulator.md, "The engine")
        if beh == B_RANDOM_WALK:
            mode, a, b, wants, action = random_walk(W, S, R, i, tick, v_max, O, omap)
        elif beh == B_APPROACH:
            mode, a, b, wants, action = approach_item(W, S, R, i, tick, v_max, O, omap)
        elif beh == B_GO_HOME:
            mode, a, b, wants, action = go_home(W, S, R, i, tick, v_max, O, omap)
        elif beh == B_IDLE:
            mode, a, b, wants, action = idle(W, S, R, i, tick, v_max, O, omap)
        elif beh == B_GO_TO_AREA:
            mode, a, b, wants, action = go_to_area(W, S, R, i, tick, v_max, O, omap)
        elif beh == B_STEER:
            mode, a, b, wants, action = hormone_steer(W, S, R, i, tick, v_max, O, omap)
        elif beh == B_WALL_FOLLOW:
            mode, a, b, wants, action = wall_follow(W, S, R, i, tick, v_max, O, omap)
        elif beh == B_AVOID:
            mode, a, b, wants, action = avoid(W, S, R, i, tick, v_max, O, omap)
        else:
            mode, a, b, wants, action = DIRECT, 0.0, 0.0, False, ACT_NONE
        if action == ACT_PICK_UP:
            pick_up(R, i, r_vis_item[i])
        elif action == ACT_RECORD:
            record_point(S, bx0, by0, r_map_head, r_map_next, r_map_x, r_map_y, r_counters, r_near_wall_x[i],
                         r_near_wall_y[i])
        if mode == HEADING:
            v, w = wheels(S, r_turn_mech, i, a, b, v_max)
        else:
            v, w = a, b
        # turn, then drive unless that overlaps a wall or a robot
        th = wrap(r_th[i] + w)
        r_th[i] = th
        tried = v > 0
        moved = False
        if v > 0:
            # straight on; if that overlaps, slide: 30 then 60 degrees away from the side the
            # obstacles are on, at the speed's component along that way (bodies pushed along
            # each other, as a physics engine would; without it two touching robots can stand
            # for ever, one trying to pass the other)
            side = -1.0 if r_diff_y[i] > 0 else 1.0
            for k in range(3):
                a_k = k * 0.5235987755982988
                step = v * math.cos(a_k)
                nxp = r_x[i] + step * math.cos(th + side * a_k)
                nyp = r_y[i] + step * math.sin(th + side * a_k)
                if free_in(w_walls, r_wall_on, w_wall_box, r_x, r_y, r_active, r_rcell_start, r_rcell_items, radius,
                           fcell, fnx, fny, bx0, by0, i, nxp, nyp, 1):
                    r_x[i], r_y[i] = nxp, nyp
                    moved = True
                    v = step
                    if r_carry[i] >= 0:
                        r_item_x[r_carry[i]], r_item_y[r_carry[i]] = nxp, nyp
                    break
        if r_carry[i] >= 0 and in_nest(S, r_x[i], r_y[i]):
            deposit(W, S, R, i, tick)
        r_speed_now[i] = (v / (0.01 * dt)) if moved else 0.0
        charge_in(S, r_energy, r_carry, r_wear, i, v, w, cmd)
        # jam figures: wanted to drive and did not: a refused move (blocked by a wall or a robot)
        # or a turn in place (the behaviour chose to turn on the spot)
        if wants:
            r_moving_ticks[i] += 1
            if not moved:
                if tried:
                    r_blocked_ticks[i] += 1
                    if 0 <= st < n_st:
                        r_state_blocked[st] += 1
                else:
                    r_turning_ticks[i] += 1
                    if 0 <= st < n_st:
                        r_state_turning[st] += 1
        d = dist_to_nest(S, r_x[i], r_y[i])
        if d > r_max_dist[i]:
            r_max_dist[i] = d
        if 0 <= st < n_st:
            r_state_ticks[st] += 1


@njit(cache=True, nogil=True, error_model='numpy')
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


def _run(kernel, W, S, R, F, I, X, O, EP, EN, off, fam, P, xmap, omap, bmap, ev_tick, ev_kind, ev_a, ev_b,
         start_rect, ticks, sample_every, samples, trace_ids, trace, path_every, paths, state_row, n_states,
         need_msgs, err, snap_src, snap):
    n = F.shape[1]
    si = 0
    # R's arrays read once: a tuple's array read inside the loop costs atomic reference counts
    HX, counters = R.HX, R.counters
    msg_off, msg_src, msg_dist, msg_bear = R.msg_off, R.msg_src, R.msg_dist, R.msg_bear
    for t in range(ticks):
        # a call that takes R costs about 0.6 us however little it does (the reference counts of
        # every array in it), so apply_events is entered only on a tick with an event
        for e in range(ev_tick.shape[0]):
            if ev_tick[e] == t:
                apply_events(W, S, R, t, ev_tick, ev_kind, ev_a, ev_b, start_rect)
                break
        sense(W, S, R, t, need_msgs)
        if S.nareas > 0:
            area_demand(S, HX, counters, t, O, omap)
        gather_inputs(HX, xmap, X)
        kernel(n, t, P, F, I, X, O, EP, EN, off, fam, msg_off, msg_src, msg_dist, msg_bear, err)
        if err[3] != 0:
            return t
        EP[:, :] = EN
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
                paths[k, i, 0] = R.x[i] if R.active[i] else np.nan
                paths[k, i, 1] = R.y[i] if R.active[i] else np.nan
                paths[k, i, 2] = state[i]
        if (t + 1) % sample_every == 0 and si < samples.shape[0]:
            record(W, S, R, t + 1, samples[si], state, n_states, O, omap)
            if snap_src.shape[0] > 0:
                snapshot(snap, si, snap_src, F, I, HX, O, R.active)
            si += 1
        if finished(S, counters):
            if si < samples.shape[0]:
                record(W, S, R, t + 1, samples[si], state, n_states, O, omap)
                if snap_src.shape[0] > 0:
                    snapshot(snap, si, snap_src, F, I, HX, O, R.active)
                si += 1
            return t + 1
    return ticks


_LOOPS: dict = {}
_LOCK = threading.Lock()


def compiled_loop(kernel, args):
    """The loop compiled for the kernel's signature and the types of the other arguments
    (the same for every model and scenario, so one cached compilation serves them all)."""
    ksig = kernel.nopython_signatures[0]
    sig = types.int64(types.FunctionType(ksig), *[typeof(a) for a in args])
    with _LOCK:
        fn = _LOOPS.get(sig)
        if fn is None:
            fn = _LOOPS[sig] = njit(sig, cache=True, nogil=True, error_model='numpy')(_run)
    return fn


def run(kernel, *args):
    """Run the loop (see :func:`_run` for the arguments); returns the tick it stopped at."""
    return compiled_loop(kernel, args)(kernel, *args)
