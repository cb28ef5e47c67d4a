"""Timed events: walls removed, floors swapped, robots added or removed."""
from __future__ import annotations

import math

from numba import njit

from endocrine.sim.engine.core import CT_ACTIVE, CT_ITEMS_DIRTY, CT_ITEMS_VERSION, rand
from endocrine.sim.engine.physics import free_spot


@njit(cache=True, nogil=True, error_model='numpy')
def place_robot(W, S, R, i, tick, start_rect):
    """Put robot i at a free random spot of the start rectangle (tries 1000 times)."""
    r = S.radius
    for attempt in range(1000):
        x = start_rect[0] + r + rand(R.seed[0], tick, i, 1000 + 2 * attempt) * (start_rect[2] - start_rect[0] - 2 * r)
        y = start_rect[1] + r + rand(R.seed[0], tick, i, 1001 + 2 * attempt) * (start_rect[3] - start_rect[1] - 2 * r)
        if free_spot(W, S, R, i, x, y, -1):
            R.x[i], R.y[i] = x, y
            R.th[i] = (rand(R.seed[0], tick, i, 999) * 2 - 1) * math.pi
            return True
    return False


@njit(cache=True, nogil=True, error_model='numpy')
def apply_events(W, S, R, tick, ev_tick, ev_kind, ev_a, ev_b, start_rect):
    fired = False
    for e in range(ev_tick.shape[0]):
        if ev_tick[e] != tick:
            continue
        fired = True
        k = ev_kind[e]
        if k == 0:      # remove the walls of a group
            for w in range(W.walls.shape[0]):
                if W.wall_group[w] == ev_a[e]:
                    R.wall_on[w] = False
                    R.counters[CT_ITEMS_VERSION] += 1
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
                    if place_robot(W, S, R, i, tick, start_rect):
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
                        R.counters[CT_ITEMS_DIRTY] = 1
                        R.counters[CT_ITEMS_VERSION] += 1
                    left -= 1
    if not fired:
        return
    n_act = 0
    for i in range(R.x.shape[0]):
        if R.active[i]:
            n_act += 1
    R.counters[CT_ACTIVE] = n_act
