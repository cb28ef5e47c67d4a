"""Geometry, written once: the distance from a point to a segment, segments crossing, the
even-odd ray test of point in polygon, line of sight past walls, and the 3 x 3 cell walk of
the grids. Plain Python that Numba compiles: :mod:`sim.engine.core` compiles each function
for the engine (``core.seg_point`` ...), and the scenario checks (:mod:`sim.scenario`) call
the same functions uncompiled, so loading a scenario needs no Numba. (The engine's package
imports its compiled modules lazily for the same reason.)

>>> ray_crosses(0.5, 0.5, 1.0, 0.0, 1.0, 1.0), ray_crosses(2.0, 0.5, 1.0, 0.0, 1.0, 1.0)
(True, False)
>>> seg_point(0.0, 0.0, 2.0, 0.0, 1.0, 1.0)
(1.0, 1.0, 0.0)
"""
from __future__ import annotations

import math


def seg_point(x1, y1, x2, y2, px, py):
    """(distance, closest x, closest y) from a point to a segment."""
    dx, dy = x2 - x1, y2 - y1
    L = dx * dx + dy * dy
    t = 0.0 if L == 0.0 else ((px - x1) * dx + (py - y1) * dy) / L
    if t < 0.0:
        t = 0.0
    elif t > 1.0:
        t = 1.0
    cx, cy = x1 + t * dx, y1 + t * dy
    ex, ey = px - cx, py - cy
    return math.sqrt(ex * ex + ey * ey), cx, cy


def segments_cross(ax, ay, bx, by, cx, cy, dx, dy):
    """Do segments AB and CD cross (a proper crossing: touching does not count)?"""
    d1 = (dx - cx) * (ay - cy) - (dy - cy) * (ax - cx)
    d2 = (dx - cx) * (by - cy) - (dy - cy) * (bx - cx)
    d3 = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    d4 = (bx - ax) * (dy - ay) - (by - ay) * (dx - ax)
    if ((d1 > 0 and d2 < 0) or (d1 < 0 and d2 > 0)) and ((d3 > 0 and d4 < 0) or (d3 < 0 and d4 > 0)):
        return True
    return False


def ray_crosses(x, y, x1, y1, x2, y2):
    """Does the ray from (x, y) towards +x cross the edge (x1, y1)-(x2, y2)? A point is inside a
    polygon when an odd number of its edges do (the even-odd rule)."""
    return (y1 > y) != (y2 > y) and x < (x2 - x1) * (y - y1) / (y2 - y1) + x1


def clear_boxed(walls, wall_on, wbox, los_walls, x1, y1, x2, y2):
    """Line of sight between two points in the arena: no wall that is on, of those in
    ``los_walls``, crosses the segment; walls whose bounding box misses the segment's are
    skipped (the same answer, fewer tests)."""
    lo_x, hi_x = min(x1, x2), max(x1, x2)
    lo_y, hi_y = min(y1, y2), max(y1, y2)
    for q in range(los_walls.shape[0]):
        k = los_walls[q]
        if wbox[k, 2] < lo_x or wbox[k, 0] > hi_x or wbox[k, 3] < lo_y or wbox[k, 1] > hi_y:
            continue
        if wall_on[k] and segments_cross(x1, y1, x2, y2, walls[k, 0], walls[k, 1], walls[k, 2], walls[k, 3]):
            return False
    return True


def around(x0, y0, x, y, cell, nx, ny):
    """The grid walk: (cx, cy, gx0, gx1, gy0, gy1), the cell of (x, y) in a grid of ``cell``
    sized cells from (x0, y0), nx by ny, and the ranges of the 3 x 3 cells about it
    (``range(gy0, gy1)``, ``range(gx0, gx1)``; cell index ``gy * nx + gx``)."""
    cx = int((x - x0) / cell)
    cy = int((y - y0) / cell)
    return cx, cy, max(cx - 1, 0), min(cx + 2, nx), max(cy - 1, 0), min(cy + 2, ny)
