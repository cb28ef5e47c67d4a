"""The range-and-bearing message pass alone (``sensing.messages``), timed on the robots' positions
of a real run: the run is stopped after TICKS ticks, and ``messages`` is called REPS times on that
tick's positions in a compiled loop (the same positions each time, so the same work).

    python benchmarks/messages_micro.py [CASE] [TICKS] [REPS]      # e.g. ch3 1000 20000

CASE: ch3 (System 1, maze, 10 robots), office (System 1, office, 10), obstacles and obstacles55
(System 2, obstacles, 10 and 55), hibas (two_area, 20), hibas50 (two_area, 50). Prints microseconds of CPU per call of each and whether
they gave the same messages.
"""
import math
import sys
import time
import zlib

import numpy as np
from numba import njit

from endocrine._resources import models_dir
from endocrine.lab.experiment import _simulation
from endocrine.sim import engine as E
from endocrine.sim.engine import sensing
from endocrine.sim.engine.core import around, build_grid, clear_boxed, wrap
from endocrine.sim.engine.data import CT_DROPPED, CT_NMSG, S_CCELL, S_CNX, S_CNY, S_MAX_MSGS, S_RAB, S_RAB_ROBOTS, S_RADIUS

CASES = {"ch3": ("ch3/system1.endo", "ch3/maze", None), "office": ("ch3/system1.endo", "ch3/office", None),
         "obstacles55": ("ch3/system2.endo", "ch3/obstacles", 55),
         "obstacles": ("ch3/system2.endo", "ch3/obstacles", None), "hibas": ("ch5/hibas.endo", "ch5/two_area", 20),
         "hibas50": ("ch5/hibas.endo", "ch5/two_area", 50)}


# ---- main's message pass (e81ff43), verbatim but for the names, to time against in one process ----
@njit(cache=False, nogil=True, error_model='numpy')
def messages_main(S, walls, wall_on, wbox, los_walls, bbox, xs, ys, ths, active, cstart, citems, msg_off, msg_src,
             msg_dist, msg_bear, pair, counters):
    """Range-and-bearing: active robots within range with line of sight, as a CSR list; at
    most ``max_msgs`` per robot per tick (the host's max_neighbours), the rest counted.

    Line of sight: no wall crosses the segment between the two robots' centres and, with
    ``S_RAB_ROBOTS`` (scenario ``sensors.rab_occluded_by_robots``, the default), no third robot's
    body (a disc of the radius) meets it (:func:`_robots_clear`). The blockers looked at are
    the robots within range of the receiver: for bodies that do not overlap, any disc that meets
    the segment i-j has its centre nearer to i than j is, so none is missed.

    Line of sight is symmetric: robot i tests it for each j > i in range and keeps the answer in
    ``R.los_pair[i, j]``, which j reads at its own turn (j's candidates and i's are found by the
    same grid and the same distance, so the entry is always this tick's). Swarms too large for
    an n x n table (``los_pair`` is 0 x 0) test every pair both ways."""
    n = xs.shape[0]
    rab2 = S[S_RAB] * S[S_RAB]
    shared = pair.shape[0] >= n
    x0, y0 = bbox[0], bbox[1]
    cell = S[S_CCELL]
    nx, ny = int(S[S_CNX]), int(S[S_CNY])
    build_grid(x0, y0, xs, ys, active, cell, nx, ny, cstart, citems)
    max_msgs = int(S[S_MAX_MSGS])
    cap = msg_src.shape[0]
    occlude = S[S_RAB_ROBOTS] != 0.0
    r2 = S[S_RADIUS] * S[S_RADIUS]
    # the receiver's robots in range, in the grid's order (the order of its messages)
    nb = np.empty(n, dtype=np.int64)
    nb_x = np.empty(n)
    nb_y = np.empty(n)
    nb_d2 = np.empty(n)
    k = 0
    dropped = 0
    msg_off[0] = 0
    for i in range(n):
        if active[i]:
            xi, yi = xs[i], ys[i]
            got = 0
            m = 0
            _, _, gx0, gx1, gy0, gy1 = around(x0, y0, xi, yi, cell, nx, ny)
            for gy in range(gy0, gy1):
                for gx in range(gx0, gx1):
                    c = gy * nx + gx
                    for q in range(cstart[c], cstart[c + 1]):
                        j = citems[q]
                        if j == i:
                            continue
                        ex, ey = xs[j] - xi, ys[j] - yi
                        d2 = ex * ex + ey * ey
                        if d2 > rab2:
                            continue
                        nb[m], nb_x[m], nb_y[m], nb_d2[m] = j, ex, ey, d2
                        m += 1
            for a in range(m):
                j = nb[a]
                ex, ey, d2 = nb_x[a], nb_y[a], nb_d2[a]
                if shared and j < i:
                    seen = pair[j, i] == 1          # found at j's turn
                else:
                    seen = clear_boxed(walls, wall_on, wbox, los_walls, xi, yi, xs[j], ys[j])
                    if seen and occlude:
                        seen = _robots_clear_main(nb_x, nb_y, nb_d2, m, a, ex, ey, d2, r2)
                    if shared:
                        pair[i, j] = 1 if seen else 0
                if seen:
                    if got >= max_msgs or k >= cap:
                        dropped += 1
                        continue
                    msg_src[k] = j
                    msg_dist[k] = math.sqrt(d2) * 100.0   # cm
                    msg_bear[k] = wrap(math.atan2(ey, ex) - ths[i])
                    k += 1
                    got += 1
        msg_off[i + 1] = k
    counters[CT_DROPPED] += dropped
    counters[CT_NMSG] = k


@njit(cache=False, nogil=True, error_model='numpy')
def _robots_clear_main(nb_x, nb_y, nb_d2, m, a, ex, ey, d2, r2):
    """No robot of the receiver's ``m`` in range but the sender ``a`` has its body (radius
    ``sqrt(r2)``) on the segment from the receiver (the origin) to (ex, ey), ``d2`` its squared
    length. Coordinates are relative to the receiver."""
    reach = math.sqrt(d2) + math.sqrt(r2)
    reach *= reach
    for b in range(m):
        if b == a or nb_d2[b] >= reach:
            continue                  # the sender itself, or too far to reach the segment
        kx, ky = nb_x[b], nb_y[b]
        cr = kx * ey - ky * ex        # |cr| / |e|: its distance from the line
        if cr * cr >= r2 * d2:
            continue
        dot = kx * ex + ky * ey       # where along the segment (0 .. d2) its nearest point lies
        if dot <= 0.0:
            if nb_d2[b] < r2:         # beside the receiver's centre
                return False
        elif dot >= d2:
            fx, fy = kx - ex, ky - ey
            if fx * fx + fy * fy < r2:
                return False
        else:
            return False
    return True



@njit(cache=False)
def _repeat_main(reps, S, walls, wall_on, wbox, los_walls, bbox, xs, ys, ths, active, cstart, citems, msg_off, msg_src,
                 msg_dist, msg_bear, pair, counters, nb, nb_f, mode, cos_th, sin_th):
    for _ in range(reps):
        messages_main(S, walls, wall_on, wbox, los_walls, bbox, xs, ys, ths, active, cstart, citems, msg_off,
                      msg_src, msg_dist, msg_bear, pair, counters)


@njit(cache=False)
def _repeat(reps, S, walls, wall_on, wbox, los_walls, bbox, xs, ys, ths, active, cstart, citems, msg_off, msg_src,
            msg_dist, msg_bear, pair, counters, nb, nb_f, mode, cos_th, sin_th):
    for _ in range(reps):
        sensing.messages(S, walls, wall_on, wbox, los_walls, bbox, xs, ys, ths, active, cstart, citems, msg_off,
                         msg_src, msg_dist, msg_bear, pair, counters, nb, nb_f, mode, cos_th, sin_th)


def state_after(case, ticks):
    """(W, S, R) of replicate 0, seed 1, after ``ticks`` ticks."""
    model, scenario, robots = CASES[case]
    sim = _simulation(str(models_dir() / model), scenario, robots, ticks)
    got = {}
    run = E.run

    def keep(kernel, W, S, R, A, t0, t1):
        got.update(W=W, S=S, R=R)
        return run(kernel, W, S, R, A, t0, t1)
    E.run = keep
    try:
        sim.run_replicate(0, 1)
    finally:
        E.run = run
    return got["W"], got["S"], got["R"]


def digest(R):
    k = int(R.counters[CT_NMSG])
    return zlib.crc32(R.msg_off.tobytes() + R.msg_src[:k].tobytes() + R.msg_dist[:k].tobytes()
                      + R.msg_bear[:k].tobytes() + R.los_pair.tobytes())


def main(argv):
    case = argv[0] if argv else "ch3"
    ticks = int(argv[1]) if len(argv) > 1 else 1000
    reps = int(argv[2]) if len(argv) > 2 else 2000
    W, S, R = state_after(case, ticks)
    f = R.f
    from endocrine.sim.engine.data import RF_COS_TH, RF_SIN_TH, RF_TH, RF_X, RF_Y, RB_ACTIVE
    args = (S, W.walls, R.wall_on, W.wall_box, W.los_walls, W.bbox, f[RF_X], f[RF_Y], f[RF_TH], R.b[RB_ACTIVE],
            R.ccell_start, R.ccell_items, R.msg_off, R.msg_src, R.msg_dist, R.msg_bear, R.los_pair, R.counters, R.nb_j, R.nb_f, 1, R.f[RF_COS_TH], R.f[RF_SIN_TH])
    dig, best = {}, {}
    for name, fn in (("main", _repeat_main), ("this", _repeat)):
        fn(1, *args)
        dig[name] = digest(R)
        best[name] = 1e9
    for _ in range(5):                      # alternating, best of 5 each
        for name, fn in (("main", _repeat_main), ("this", _repeat)):
            c0 = time.thread_time()
            fn(reps, *args)
            best[name] = min(best[name], (time.thread_time() - c0) / reps)
    k = int(R.counters[CT_NMSG])
    same = "the same messages" if dig["main"] == dig["this"] else "DIFFERENT MESSAGES"
    print(f"{case} at tick {ticks}: {int(R.b[RB_ACTIVE].sum())} robots, {k} messages, {len(W.los_walls)} line-of-sight "
          f"walls; us of CPU per call (best of 5 x {reps}, alternating): main {best['main'] * 1e6:.2f}, this "
          f"{best['this'] * 1e6:.2f} ({best['main'] / best['this']:.2f}x); {same}")


if __name__ == "__main__":
    main(sys.argv[1:])
