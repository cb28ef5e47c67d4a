"""Metrics: the sampled series (sim.engine.METRICS, then state occupancy), the Chapter 3 map
points, the stop rules. The jam figures (blocked ticks, furthest distance from the nest, time
per state) are accumulated per robot while acting and summarised by sim.runner."""
from __future__ import annotations

import math

from numba import njit

from endocrine.sim.engine.core import CT_ACTIVE, CT_DELIVERED, CT_NMAP, MAP_CELL, O_TARGET_AREA, region_at

METRICS = ("tick", "items_delivered", "energy", "energy_efficiency", "food_per_energy", "target_pct",
           "mapped_points", "correct_pct")

#: every sampled metric: (formula, unit, higher is better, source); rendered into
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


@njit(cache=True, nogil=True, error_model='numpy')
def record_point(S, x0, y0, map_head, map_next, map_x, map_y, counters, px, py):
    """Count a mapped point unless a counted one is within 15 cm (the Chapter 3 metric); the map
    grid's origin (x0, y0) is ``W.bbox``'s corner, the arrays are R's ``map_*`` and ``counters``
    (passed one by one: see :func:`sim.engine.sensing.messages`)."""
    nx, ny = S.mnx, S.mny
    cx = int((px - x0) / MAP_CELL)
    cy = int((py - y0) / MAP_CELL)
    for gy in range(max(cy - 1, 0), min(cy + 2, ny)):
        for gx in range(max(cx - 1, 0), min(cx + 2, nx)):
            q = map_head[gy * nx + gx]
            while q >= 0:
                if math.hypot(map_x[q] - px, map_y[q] - py) < MAP_CELL:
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


@njit(cache=True, nogil=True, error_model='numpy')
def record(W, S, R, tick, out_row, state, n_states, O, omap):
    n = R.x.shape[0]
    e = 0.0
    for i in range(n):
        e += R.energy[i]
    delivered = R.counters[CT_DELIVERED]
    total = S.items_total
    out_row[0] = tick
    out_row[1] = delivered
    out_row[2] = e
    e_a = total * S.item_value
    out_row[3] = (delivered * S.item_value - e) / e_a if e_a > 0 else 0.0
    out_row[4] = delivered / e if e > 0 else 0.0
    target = S.demand_t if S.demand_t > 0 else float(total)
    out_row[5] = 100.0 * delivered / target if target > 0 else 0.0
    out_row[6] = R.counters[CT_NMAP]
    # correctly categorised: working in, or heading to, an area whose floor the robot's wheel
    # type suits (the type that is fastest there, spec section 3)
    good, counted = 0, 0
    for i in range(n):
        if not R.active[i]:
            continue
        counted += 1
        a = -1
        reg = region_at(W, R.x[i], R.y[i], 1)
        if reg >= 0:
            a = W.reg_area[reg]
        elif omap[O_TARGET_AREA] >= 0:
            a = int(O[omap[O_TARGET_AREA], i])
        if a >= 0 and a < R.area_floor.shape[0] and W.type_best[R.typ[i], R.area_floor[a]]:
            good += 1
    out_row[7] = 100.0 * good / counted if counted > 0 else 0.0
    for s in range(n_states):
        c = 0
        for i in range(n):
            if R.active[i] and state[i] == s:
                c += 1
        out_row[len(METRICS) + s] = c / max(1, R.counters[CT_ACTIVE])


@njit(cache=True, nogil=True, error_model='numpy')
def finished(S, counters):
    """Has the run met its stop rule (``counters``: ``R.counters``)?"""
    if S.stop == 1:
        return counters[CT_DELIVERED] >= S.items_total and S.items_total > 0
    if S.stop == 2:
        return S.demand_t > 0 and counters[CT_DELIVERED] >= S.demand_t
    return False
