"""Timed events (``EV_*``): walls removed, floors swapped, robots added or removed."""
from __future__ import annotations

import math

from numba import njit

from .core import JIT, rand
from .data import *  # noqa: F401,F403  (the slot constants)
from .physics import free_in


@njit(**JIT)
def place_robot(W, S, R, i, tick, start_rect):
    """Put robot i at a free random spot of the start rectangle (tries 1000 times)."""
    r = S[S_RADIUS]
    seed = R.seed[0]
    xs, ys, active = R.f[RF_X], R.f[RF_Y], R.b[RB_ACTIVE]
    for attempt in range(1000):
        x = start_rect[0] + r + rand(seed, tick, i, RS_PLACE_X + RS_STRIDE * attempt) * (start_rect[2] - start_rect[0] - 2 * r)
        y = start_rect[1] + r + rand(seed, tick, i, RS_PLACE_Y + RS_STRIDE * attempt) * (start_rect[3] - start_rect[1] - 2 * r)
        if free_in(W.walls, R.wall_on, W.wall_box, xs, ys, active, R.rcell_start, R.rcell_items, r, 1.0, 1, 1,
                   0.0, 0.0, i, x, y, -1):
            R.f[RF_X, i], R.f[RF_Y, i] = x, y
            R.f[RF_TH, i] = (rand(seed, tick, i, RS_PLACE_HEADING) * 2 - 1) * math.pi
            return True
    return False


@njit(**JIT)
def apply_events(W, S, R, tick, ev, start_rect):
    """The events of this tick (``ev``: rows of (tick, EV_ kind, a, b))."""
    fired = False
    active, carry = R.b[RB_ACTIVE], R.i[RI_CARRY]
    n = active.shape[0]
    for e in range(ev.shape[0]):
        if ev[e, 0] != tick:
            continue
        fired = True
        k, ev_a, ev_b = ev[e, 1], ev[e, 2], ev[e, 3]
        if k == EV_REMOVE_WALL:
            for w in range(W.walls.shape[0]):
                if W.wall_group[w] == ev_a:
                    R.wall_on[w] = False
                    R.counters[CT_ITEMS_VERSION] += 1
        elif k == EV_SWAP_FLOORS:
            for a in range(R.area_floor.shape[0]):
                if R.area_floor[a] == ev_a:
                    R.area_floor[a] = ev_b
                elif R.area_floor[a] == ev_b:
                    R.area_floor[a] = ev_a
        elif k == EV_ADD_ROBOTS:     # activate inactive ones, placed in the start region
            left = ev_a
            for i in range(n):
                if left == 0:
                    break
                if not active[i]:
                    active[i] = True
                    if place_robot(W, S, R, i, tick, start_rect):
                        left -= 1
                    else:
                        active[i] = False
        elif k == EV_REMOVE_ROBOTS:  # the highest-numbered active ones; a carried item drops
            left = ev_a
            for i in range(n - 1, -1, -1):
                if left == 0:
                    break
                if active[i]:
                    active[i] = False
                    if carry[i] >= 0:
                        it = carry[i]
                        R.item_i[II_STATE, it] = ITEM_FREE
                        R.item_f[IF_X, it], R.item_f[IF_Y, it] = R.f[RF_X, i], R.f[RF_Y, i]
                        carry[i] = -1
                        R.counters[CT_ITEMS_DIRTY] = 1
                        R.counters[CT_ITEMS_VERSION] += 1
                    left -= 1
    if not fired:
        return
    n_act = 0
    for i in range(n):
        if active[i]:
            n_act += 1
    R.counters[CT_ACTIVE] = n_act
