"""Random numbers, the compiled geometry, regions, the nest and grids (Numba).

A replicate's world is ``W`` (the static arena, :class:`~sim.engine.data.World`), ``S`` (the
settings vector, :data:`~sim.engine.data.SETTINGS`) and ``R`` (the replicate's arrays,
:class:`~sim.engine.data.Rep`); every field and slot is declared in :mod:`sim.engine.data`.
Geometry is in metres, one tick is ``TICK_S``. Random numbers come from a counter-based hash
of the replicate seed, the tick, the robot and a call site (``RS_*``), so a replicate's numbers
never depend on other replicates, threads or batch sizes.
"""
from __future__ import annotations

import math
import types

import numpy as np
from numba import njit, types as nbtypes
from numba.core import cgutils
from numba.extending import intrinsic

from . import _cache  # noqa: F401  (first: where the engine's compiled code is cached)
from . import geometry as _g
from .data import *  # noqa: F401,F403  (the slot constants)
from .data import S_HAS_NEST, S_NEST_OPEN_B, S_NEST_OPEN_L, S_NEST_OPEN_R, S_NEST_OPEN_T, S_NEST_X0, S_NEST_X1, \
    S_NEST_Y0, S_NEST_Y1

JIT = dict(cache=True, nogil=True, error_model='numpy')

GOLDEN = np.uint64(0x9E3779B97F4A7C15)



def _compiled(fn, *sig):
    """A function of :mod:`sim.engine.geometry` compiled (for ``sig`` if given), its globals this
    module's (so that the geometry functions it calls are the compiled ones)."""
    return njit(*sig, **JIT)(types.FunctionType(fn.__code__, globals(), fn.__name__, fn.__defaults__, fn.__closure__))


# the geometry of sim.engine.geometry, compiled
seg_point = _compiled(_g.seg_point)
segments_cross = _compiled(_g.segments_cross)
ray_crosses = _compiled(_g.ray_crosses)
clear_boxed = _compiled(_g.clear_boxed)
# one signature each for the helpers called with constant arguments (a constant is typed as a
# literal, and each literal would compile a copy of its own)
around = _compiled(_g.around, "UniTuple(int64, 6)(float64, float64, float64, float64, float64, int64, int64)")


@intrinsic
def borrowed(typingctx, x):
    """``x`` (an array, or a tuple of arrays and numbers, nested) with every array's memory
    record (``meminfo``) set to null: views that carry no reference counts. Numba counts a
    reference whenever an array is bound, read from a tuple or passed to a function it does
    not inline; on a null record the count is a call that returns at once instead of an atomic
    increment or decrement. The tick loop borrows its arguments once per call (their owner, the
    caller, holds them for the whole call); nothing borrowed may outlive the call (no borrowed
    array is returned or stored)."""
    def strip(context, builder, ty, val):
        if isinstance(ty, nbtypes.Array):
            ary = context.make_array(ty)(context, builder, val)
            ary.meminfo = cgutils.get_null_value(ary.meminfo.type)
            return ary._getvalue()
        if isinstance(ty, nbtypes.BaseTuple):
            for k, t in enumerate(ty.types):
                val = builder.insert_value(val, strip(context, builder, t, builder.extract_value(val, k)), k)
        return val

    def codegen(context, builder, sig, args):
        return strip(context, builder, sig.args[0], args[0])
    return x(x), codegen


@njit(**JIT)
def _mix(z):
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@njit("float64(uint64, int64, int64, int64)", **JIT)
def rand(seed, tick, robot, site):
    """Uniform [0, 1) for (replicate seed, tick, robot, call site)."""
    k = np.uint64(tick) * GOLDEN + np.uint64(robot) * np.uint64(0xD6E8FEB86659FD93) + np.uint64(site) * np.uint64(0xA0761D6478BD642F)
    z = _mix(np.uint64(seed) ^ _mix(k))
    return float(z >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@njit(**JIT)
def wrap(a):
    while a > math.pi:
        a -= 2 * math.pi
    while a <= -math.pi:
        a += 2 * math.pi
    return a


@njit("int64(float64[:, ::1], int64[::1], float64, float64, int64)", **JIT)
def region_in(rr, rk, x, y, kind):
    """Index of the first region of a kind (REG_NEST, REG_AREA) containing the point, or -1
    (``rr``, ``rk``: the world's ``reg_rect`` and ``reg_kind``)."""
    for k in range(rr.shape[0]):
        if rk[k] == kind and rr[k, 0] <= x <= rr[k, 2] and rr[k, 1] <= y <= rr[k, 3]:
            return k
    return -1


# The nest lives in the settings, so that per-robot functions take it with the settings vector.
@njit(**JIT)
def in_nest(S, x, y):
    return S[S_HAS_NEST] != 0.0 and S[S_NEST_X0] <= x <= S[S_NEST_X1] and S[S_NEST_Y0] <= y <= S[S_NEST_Y1]


@njit(**JIT)
def nest_target(S, x, y, depth):
    """The point of the nest nearest to (x, y) that lies ``depth`` m inside it from every side
    open to the arena (sides that are walls need no margin): where homing heads."""
    x0, y0, x1, y1 = S[S_NEST_X0], S[S_NEST_Y0], S[S_NEST_X1], S[S_NEST_Y1]
    hw, hh = 0.5 * (x1 - x0), 0.5 * (y1 - y0)
    lo_x = x0 + (min(depth, hw) if S[S_NEST_OPEN_L] != 0.0 else 0.0)
    hi_x = x1 - (min(depth, hw) if S[S_NEST_OPEN_R] != 0.0 else 0.0)
    lo_y = y0 + (min(depth, hh) if S[S_NEST_OPEN_B] != 0.0 else 0.0)
    hi_y = y1 - (min(depth, hh) if S[S_NEST_OPEN_T] != 0.0 else 0.0)
    return min(max(x, lo_x), hi_x), min(max(y, lo_y), hi_y)


@njit(**JIT)
def nest_depth(S, x, y):
    """How far inside the nest the point lies, from its nearest side open to the arena (m);
    negative outside; large when no side is open."""
    if not in_nest(S, x, y):
        return -1.0
    d = 1e9
    if S[S_NEST_OPEN_B] != 0.0:
        d = min(d, y - S[S_NEST_Y0])
    if S[S_NEST_OPEN_R] != 0.0:
        d = min(d, S[S_NEST_X1] - x)
    if S[S_NEST_OPEN_T] != 0.0:
        d = min(d, S[S_NEST_Y1] - y)
    if S[S_NEST_OPEN_L] != 0.0:
        d = min(d, x - S[S_NEST_X0])
    return d


@njit(**JIT)
def dist_to_nest(S, x, y):
    if S[S_HAS_NEST] == 0.0:
        return 0.0
    dx = max(S[S_NEST_X0] - x, 0.0, x - S[S_NEST_X1])
    dy = max(S[S_NEST_Y0] - y, 0.0, y - S[S_NEST_Y1])
    return math.sqrt(dx * dx + dy * dy)


# ---- grids (counting sort into cells) ------------------------------------------------------
@njit(**JIT)
def cell_of(x0, y0, x, y, cell, nx, ny):
    cx = int((x - x0) / cell)
    cy = int((y - y0) / cell)
    cx = 0 if cx < 0 else (nx - 1 if cx >= nx else cx)
    cy = 0 if cy < 0 else (ny - 1 if cy >= ny else cy)
    return cy * nx + cx


@njit(**JIT)
def build_grid(x0, y0, xs, ys, use, cell, nx, ny, start, items):
    """Counting sort of the points that ``use`` into cells of a grid with origin (x0, y0)."""
    for c in range(start.shape[0]):
        start[c] = 0
    for i in range(xs.shape[0]):
        if use[i]:
            start[cell_of(x0, y0, xs[i], ys[i], cell, nx, ny) + 1] += 1
    for c in range(nx * ny):
        start[c + 1] += start[c]
    # each point at its cell's next free place, start[c] counting up as the cell fills (no scratch
    # array to allocate every tick); start[c] ends at the next cell's start, so shift them back
    for i in range(xs.shape[0]):
        if use[i]:
            c = cell_of(x0, y0, xs[i], ys[i], cell, nx, ny)
            items[start[c]] = i
            start[c] += 1
    for c in range(nx * ny, 0, -1):
        start[c] = start[c - 1]
    start[0] = 0
