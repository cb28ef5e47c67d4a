"""Metrics: the sampled series (sim.engine.METRICS, then state occupancy), the Chapter 3 map
points, the stop rules. The jam figures (blocked ticks, furthest distance from the nest, time
per state) are accumulated per robot while acting and summarised by sim.runner."""
from __future__ import annotations

import math

from numba import njit

from .core import JIT, around, region_in
from .data import *  # noqa: F401,F403  (the slot constants)
from .data import METRICS

#: every sampled metric (the columns are declared in sim.engine.data.METRICS): (formula, unit, higher is better, source); rendered into
#: docs/experiments.md and each reproduction report by :func:`metrics_markdown`
METRIC_INFO = {
    "tick": ("the tick of the sample", "ticks of 0.1 s", None, "-"),
    "items_delivered": ("I_c: items deposited at the nest so far", "items", True, "spec sections 2-4"),
    "energy": ("E_C: energy consumed by the swarm so far (the scenario's table per second, or Eq. 6.1 per wheel)",
               "energy units (table) or J (Eq. 6.1)", False, "spec section 2; Eq. 6.1"),
    "energy_efficiency": ("(E_F - E_C) / E_A with E_F = items delivered x item value, E_A = all items x item value; "
                          "negative while the swarm has spent more than it has gathered", "-", True, "Eq. 4.6"),
    "food_per_energy": ("items delivered / E_C", "items per energy unit", True, "Chapter 6, FPE"),
    "target_pct": ("100 x items delivered / the item target (the scenario's demand.target_items; else all items)",
                   "%", True, "Chapter 6"),
    "mapped_points": ("wall points recorded while wall following, none within 15 cm of another", "points", True,
                      "Chapter 3"),
    "correct_pct": ("100 x active robots working in, or heading to, an area whose floor their wheel type is the "
                    "fastest type on / active robots", "%", True, "Chapter 5 (spec section 3, revised Decision)"),
}


def metrics_markdown() -> str:
    """The table of metric definitions, as markdown."""
    rows = ["| metric | definition | unit | better | source |", "|---|---|---|---|---|"]
    for name, (formula, unit, higher, source) in METRIC_INFO.items():
        better = "-" if higher is None else ("higher" if higher else "lower")
        rows.append(f"| `{name}` | {formula} | {unit} | {better} | {source} |")
    return "\n".join(rows)


#: MAP_CELL squared, less and plus a relative 1e-9 (the squared distance's rounding error is a
#: few 1e-16 of it, hypot's one unit in the last place)
MAP_CELL2_LO = MAP_CELL * MAP_CELL * (1.0 - 1e-9)
MAP_CELL2_HI = MAP_CELL * MAP_CELL * (1.0 + 1e-9)


@njit(**JIT)
def record_point(S, x0, y0, map_head, map_next, map_x, map_y, counters, px, py):
    """Count a mapped point unless a counted one is within 15 cm (the Chapter 3 metric); the map
    grid's origin (x0, y0) is ``W.bbox``'s corner, the arrays are R's ``map_*`` and ``counters``."""
    nx, ny = int(S[S_MNX]), int(S[S_MNY])
    cx, cy, gx0, gx1, gy0, gy1 = around(x0, y0, px, py, MAP_CELL, nx, ny)
    for gy in range(gy0, gy1):
        for gx in range(gx0, gx1):
            q = map_head[gy * nx + gx]
            while q >= 0:
                # hypot(dx, dy) < MAP_CELL, its answer: the squared distance decides it but within
                # a relative 1e-9 of the limit, where hypot itself is asked
                dx, dy = map_x[q] - px, map_y[q] - py
                d2 = dx * dx + dy * dy
                if d2 < MAP_CELL2_LO or (d2 <= MAP_CELL2_HI and math.hypot(dx, dy) < MAP_CELL):
                    return False
                q = map_next[q]
    k = counters[CT_NMAP]
    if k >= map_x.shape[0] or not (0 <= cx < nx and 0 <= cy < ny):
        return False
    map_x[k], map_y[k] = px, py
    c = cy * nx + cx
    map_next[k] = map_head[c]
    map_head[c] = k
    counters[CT_NMAP] = k + 1
    return True


@njit(**JIT)
def record(W, S, R, tick, out_row, state, n_states, O, omap):
    """One sample row: the METRICS columns, then the share of active robots in each state."""
    xs, ys, energy = R.f[RF_X], R.f[RF_Y], R.f[RF_ENERGY]
    active, typ = R.b[RB_ACTIVE], R.i[RI_TYP]
    n = xs.shape[0]
    e = 0.0
    for i in range(n):
        e += energy[i]
    delivered = R.counters[CT_DELIVERED]
    total = S[S_ITEMS_TOTAL]
    item_value = S[S_ITEM_VALUE]
    out_row[M_TICK] = tick
    out_row[M_ITEMS_DELIVERED] = delivered
    out_row[M_ENERGY] = e
    e_a = total * item_value
    out_row[M_ENERGY_EFFICIENCY] = (delivered * item_value - e) / e_a if e_a > 0 else 0.0
    out_row[M_FOOD_PER_ENERGY] = delivered / e if e > 0 else 0.0
    target = S[S_DEMAND_T] if S[S_DEMAND_T] > 0 else total
    out_row[M_TARGET_PCT] = 100.0 * delivered / target if target > 0 else 0.0
    out_row[M_MAPPED_POINTS] = R.counters[CT_NMAP]
    # correctly categorised: working in, or heading to, an area whose floor the robot's wheel
    # type suits (the type that is fastest there, spec section 3)
    good, counted = 0, 0
    for i in range(n):
        if not active[i]:
            continue
        counted += 1
        a = -1
        reg = region_in(W.reg_rect, W.reg_kind, xs[i], ys[i], REG_AREA)
        if reg >= 0:
            a = W.reg_area[reg]
        elif omap[O_TARGET_AREA] >= 0:
            a = int(O[omap[O_TARGET_AREA], i])
        if a >= 0 and a < R.area_floor.shape[0] and W.type_best[typ[i], R.area_floor[a]]:
            good += 1
    out_row[M_CORRECT_PCT] = 100.0 * good / counted if counted > 0 else 0.0
    for s in range(n_states):
        c = 0
        for i in range(n):
            if active[i] and state[i] == s:
                c += 1
        out_row[len(METRICS) + s] = c / max(1, R.counters[CT_ACTIVE])


@njit(**JIT)
def finished(S, counters):
    """Has the run met its stop rule (``counters``: ``R.counters``)?"""
    stop = S[S_STOP]
    total = S[S_ITEMS_TOTAL]
    if stop == STOP_ALL_ITEMS:
        return counters[CT_DELIVERED] >= total and total > 0
    if stop == STOP_TARGET:
        return S[S_DEMAND_T] > 0 and counters[CT_DELIVERED] >= S[S_DEMAND_T]
    return False
