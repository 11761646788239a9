"""The ray–box slab test, compiled (numba): the one place the navigator's virtual scan and the
line of sight intersect a ray with a box.

The ray starts at ``(ox, oy)`` and runs along ``(dx, dy)``, both in the box's own frame (its
centre at the origin, its axes the coordinate axes); the box is ``|x| <= hx, |y| <= hy``.
"""

from __future__ import annotations

from numba import njit

#: Direction components smaller than this are replaced by it (the slab test's division).
TINY = 1e-12


@njit(cache=True)
def slab_interval(
    ox: float, oy: float, dx: float, dy: float, hx: float, hy: float
) -> tuple[float, float]:
    """``(t_enter, t_leave)`` of the ray's line through the box, in units of ``(dx, dy)``: the
    ray meets the box when ``t_leave >= max(t_enter, 0)``."""
    if abs(dx) < TINY:
        dx = TINY
    if abs(dy) < TINY:
        dy = TINY
    t1x = (-hx - ox) / dx
    t2x = (hx - ox) / dx
    t1y = (-hy - oy) / dy
    t2y = (hy - oy) / dy
    return max(min(t1x, t2x), min(t1y, t2y)), min(max(t1x, t2x), max(t1y, t2y))
