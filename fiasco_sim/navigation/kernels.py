"""The navigator's compiled inner loops (numba, ``@njit(cache=True)``; issue 23 decision 2).

Each control step used to run ~150 small numpy calls (a few microseconds each, mostly call
overhead on arrays of a few dozen beams or items). The hot ones are here as plain loops
compiled once (cached on disk beside this module) and called from the public functions
that keep their signatures and checks: the virtual scan of the prior map
(:meth:`~fiasco_sim.navigation.prior_map.PriorMap.virtual_scan`) and its merge with the real
scan, the item and obstacle forces (:mod:`~fiasco_sim.navigation.potential_field`), the
geodesic field's first path steps (:meth:`~fiasco_sim.navigation.geodesic.GeodesicField.
directions`) and the choice of the target (:meth:`~fiasco_sim.navigation.context.ModeContext.
choose_target`).

Each kernel computes what the numpy code it replaced computed, element by element in the
same arithmetic; only the order of a sum (and the last bit of ``cos``/``sin``) may differ.
``tests/test_navigation_kernels.py`` keeps those numpy versions and compares on random
inputs (≤ 1e-9 relative, exact for masks and indices). The callers pass float64 (and int64)
C-contiguous arrays only, so each kernel compiles for one signature.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from fiasco_sim.slab import slab_interval

#: Margin of the bounding-circle cone test, on the cosine of the angle between a beam and a
#: box's centre (cos(θ + δ) ≥ cos θ − δ, so ≥ 1e-6 rad of angle): far above any rounding in
#: the slab test (~1e-15 relative), so a skipped beam-box pair is one it would miss too.
CONE_MARGIN = 1e-6


@njit(cache=True)
def virtual_scan_kernel(
    x: float,
    y: float,
    yaw: float,
    angles: np.ndarray,
    boxes: np.ndarray,
    cos_b: np.ndarray,
    sin_b: np.ndarray,
    radius: np.ndarray,
    max_range: float,
) -> np.ndarray:
    """Distance along each beam (``yaw + angles``) from (x, y) to the nearest rotated box
    (rows cx, cy, half_x, half_y, ...) within ``max_range`` (0 from inside; ``max_range`` if
    none). Boxes whose centre is farther than ``max_range`` + their half diagonal are skipped,
    and so is each beam outside the cone of a box's bounding circle (``radius``, the half
    diagonal) widened by ``CONE_MARGIN``: it cannot hit the box."""
    n = angles.shape[0]
    out = np.full(n, max_range)
    nb = boxes.shape[0]
    near = np.empty(nb, dtype=np.int64)
    m = 0
    for b in range(nb):
        if math.hypot(boxes[b, 0] - x, boxes[b, 1] - y) - radius[b] < max_range:
            near[m] = b
            m += 1
    if m == 0:
        return out
    ox = np.empty(m)
    oy = np.empty(m)
    # the unit direction of each box centre from (x, y) and the cosine of its bounding
    # circle's half-angle, less the margin (−2 from inside the circle: every beam)
    ux = np.empty(m)
    uy = np.empty(m)
    cos_cone = np.empty(m)
    for k in range(m):
        b = near[k]
        ox[k] = (x - boxes[b, 0]) * cos_b[b] + (y - boxes[b, 1]) * sin_b[b]
        oy[k] = -(x - boxes[b, 0]) * sin_b[b] + (y - boxes[b, 1]) * cos_b[b]
        cdx = boxes[b, 0] - x
        cdy = boxes[b, 1] - y
        dc = math.hypot(cdx, cdy)
        if dc <= radius[b] * (1.0 + 1e-9):
            ux[k] = 0.0
            uy[k] = 0.0
            cos_cone[k] = -2.0
        else:
            ux[k] = cdx / dc
            uy[k] = cdy / dc
            r = radius[b] / dc
            cos_cone[k] = math.sqrt(1.0 - r * r) - CONE_MARGIN
    for i in range(n):
        world = yaw + angles[i]
        dx = math.cos(world)
        dy = math.sin(world)
        best = np.inf
        for k in range(m):
            if dx * ux[k] + dy * uy[k] < cos_cone[k]:
                continue  # outside the bounding circle's cone
            b = near[k]
            lx = dx * cos_b[b] + dy * sin_b[b]
            ly = -dx * sin_b[b] + dy * cos_b[b]
            tmin, tmax = slab_interval(ox[k], oy[k], lx, ly, boxes[b, 2], boxes[b, 3])
            entry = max(tmin, 0.0)
            if tmax >= entry and entry < best:
                best = entry
        if best < out[i]:
            out[i] = best
    return out


@njit(cache=True)
def merge_scans_kernel(real: np.ndarray, virtual: np.ndarray) -> np.ndarray:
    """Per beam: min(real, virtual) where the real reading is finite and ≥ 0, else virtual."""
    n = real.shape[0]
    out = np.empty(n)
    for i in range(n):
        r = real[i]
        v = virtual[i]
        if np.isfinite(r) and r >= 0.0:
            out[i] = r if r < v else v  # np.minimum: a NaN ``virtual`` propagates
        else:
            out[i] = v
    return out


@njit(cache=True)
def item_force_kernel(
    px: float, py: float, pts: np.ndarray, values: np.ndarray, d_far: float, eps: float
) -> np.ndarray:
    """Σ over items within ``d_far`` (at a distance > 0, value ≠ 0) of −value/max(d, eps) times
    the unit vector from (px, py) to the item."""
    fx = 0.0
    fy = 0.0
    for i in range(pts.shape[0]):
        ddx = pts[i, 0] - px
        ddy = pts[i, 1] - py
        d = math.hypot(ddx, ddy)
        v = values[i]
        if d <= d_far and d > 0.0 and v != 0.0:
            mag = -v / max(d, eps)
            fx += mag * (ddx / d)
            fy += mag * (ddy / d)
    out = np.empty(2)
    out[0] = fx
    out[1] = fy
    return out


@njit(cache=True)
def obstacle_force_kernel(
    yaw: float,
    d: np.ndarray,
    a: np.ndarray,
    gain: float,
    influence: float,
    offset: float,
    eps: float,
) -> np.ndarray:
    """The range-scan repulsion of :func:`~fiasco_sim.navigation.potential_field.obstacle_force`
    (its docstring) for non-empty ``d``, ``a`` of one length."""
    spacing = 2.0 * math.pi / d.shape[0]
    fx = 0.0
    fy = 0.0
    out = np.zeros(2)
    used = 0
    for i in range(d.shape[0]):
        di = d[i]
        clearance = di - offset
        if np.isfinite(di) and di > 0.0 and clearance < influence:
            c = max(clearance, eps)
            mag = gain * (1.0 / c - 1.0 / influence) * spacing
            world = a[i] + yaw
            fx += mag * math.cos(world)
            fy += mag * math.sin(world)
            used += 1
    if used:  # none: +0.0 (not -0.0), as before
        out[0] = -fx
        out[1] = -fy
    return out


@njit(cache=True)
def best_target_kernel(
    px: float,
    py: float,
    pts: np.ndarray,
    values: np.ndarray,
    ids: np.ndarray,
    d_far: float,
    eps: float,
    skip: int,
    use_skip: bool,
) -> int:
    """Index of the item with the largest −value/max(d, eps) among those with value < 0 within
    ``d_far`` (and id ≠ ``skip`` if ``use_skip``), the first on ties; −1 if none."""
    best = -np.inf
    k = -1
    for i in range(pts.shape[0]):
        d = math.hypot(pts[i, 0] - px, pts[i, 1] - py)
        v = values[i]
        if v < 0.0 and d <= d_far and not (use_skip and ids[i] == skip):
            s = -v / max(d, eps)
            if s > best or (k < 0 and s == best):
                best = s
                k = i
    if k >= 0 and not np.isfinite(best):
        return -1
    return k


@njit(cache=True)
def stale_fields_kernel(
    slots: np.ndarray, stack_pos: np.ndarray, positions: np.ndarray, tolerance: float
) -> np.ndarray:
    """True where an item has no field yet (slot < 0) or its field was built more than
    ``tolerance`` from its position now."""
    n = slots.shape[0]
    out = np.empty(n, dtype=np.bool_)
    for i in range(n):
        s = slots[i]
        if s < 0:
            out[i] = True
        else:
            d = math.hypot(stack_pos[s, 0] - positions[i, 0], stack_pos[s, 1] - positions[i, 1])
            out[i] = not (d <= tolerance)
    return out


@njit(cache=True)
def straight_directions_kernel(
    px: float, py: float, pts: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors (n, 2) from (px, py) to each point (÷ max(d, 1e-9)) and the distances."""
    n = pts.shape[0]
    unit = np.empty((n, 2))
    dist = np.empty(n)
    for i in range(n):
        ddx = pts[i, 0] - px
        ddy = pts[i, 1] - py
        d = math.hypot(ddx, ddy)
        m = max(d, 1e-9)
        unit[i, 0] = ddx / m
        unit[i, 1] = ddy / m
        dist[i] = d
    return unit, dist


@njit(cache=True)
def geodesic_steps_kernel(
    px: float,
    py: float,
    far: np.ndarray,
    slots: np.ndarray,
    stack: np.ndarray,
    ci: int,
    cj: int,
    win_i: np.ndarray,
    win_j: np.ndarray,
    cx: np.ndarray,
    cy: np.ndarray,
    cell: float,
    reach: float,
    unit: np.ndarray,
    dist: np.ndarray,
) -> None:
    """For the items ``far`` (indices into ``unit``/``dist``, their fields in ``stack[slots]``)
    farther than one cell from their reach region at the robot's cell (ci, cj): the unit
    direction to the cell of the window (ci, cj) + (``win_i``, ``win_j``) on the grid with the
    shortest path (field + the straight step from the robot to the cell centre, ``cx``, ``cy``)
    and the path length + ``reach``, in place (module docstring of ``geodesic``)."""
    nx, ny = cx.shape
    # the window's cells on the grid and the straight step to each
    wi = np.empty(win_i.shape[0], dtype=np.int64)
    wj = np.empty(win_i.shape[0], dtype=np.int64)
    step = np.empty(win_i.shape[0])
    nw = 0
    for t in range(win_i.shape[0]):
        i = win_i[t] + ci
        j = win_j[t] + cj
        if i >= 0 and i < nx and j >= 0 and j < ny:
            wi[nw] = i
            wj[nw] = j
            step[nw] = math.hypot(cx[i, j] - px, cy[i, j] - py)
            nw += 1
    for k in range(far.shape[0]):
        s = slots[k]
        here = np.float64(stack[s, ci, cj])
        if not (here > cell):
            continue
        i = far[k]
        best = np.inf
        j = -1
        for t in range(nw):
            c = np.float64(stack[s, wi[t], wj[t]]) + step[t]
            if j < 0 or c < best:
                best = c
                j = t
        if not np.isfinite(best):
            dist[i] = here + reach if np.isfinite(here) else np.inf
            continue
        tx = cx[wi[j], wj[j]] - px
        ty = cy[wi[j], wj[j]] - py
        m = max(math.hypot(tx, ty), 1e-9)
        unit[i, 0] = tx / m
        unit[i, 1] = ty / m
        dist[i] = (min(best, here) if np.isfinite(here) else best) + reach


@njit(cache=True)
def split_sources_kernel(
    px: float, py: float, pts: np.ndarray, values: np.ndarray, d_far: float, eps: float
) -> tuple[np.ndarray, np.ndarray]:
    """The geodesic field's first split of the sources: the straight-line force of the
    non-attracting ones (``not value < 0``; as :func:`item_force_kernel`) and the indices of
    the attracting ones within ``d_far`` (straight line)."""
    fx = 0.0
    fy = 0.0
    n = pts.shape[0]
    use = np.empty(n, dtype=np.int64)
    m = 0
    for i in range(n):
        ddx = pts[i, 0] - px
        ddy = pts[i, 1] - py
        d = math.hypot(ddx, ddy)
        v = values[i]
        if v < 0.0:
            if d <= d_far:
                use[m] = i
                m += 1
        elif d <= d_far and d > 0.0 and v != 0.0:
            mag = -v / max(d, eps)
            fx += mag * (ddx / d)
            fy += mag * (ddy / d)
    force = np.empty(2)
    force[0] = fx
    force[1] = fy
    return force, use[:m].copy()


@njit(cache=True)
def geodesic_pull_kernel(
    force: np.ndarray,
    values: np.ndarray,
    unit: np.ndarray,
    dist: np.ndarray,
    strongest: bool,
    saturation: float,
    eps: float,
) -> np.ndarray:
    """``force`` (the repulsion) plus the attracting sources' pull along their paths, each
    −value/max(path, eps) (unreachable ones, path inf, add nothing): the strongest one's alone
    with ``strongest`` (then the repulsion is scaled by the pull over the summed strength), else
    the sum; a pull weaker than ``saturation`` is raised to it (``ModeContext``'s docstring)."""
    gx = 0.0
    gy = 0.0
    total = 0.0
    best = -np.inf
    k = -1
    for i in range(values.shape[0]):
        if not np.isfinite(dist[i]):
            continue
        s = -values[i] / max(dist[i], eps)
        total += s
        if strongest:
            if k < 0 or s > best:
                best = s
                k = i
        else:
            gx += s * unit[i, 0]
            gy += s * unit[i, 1]
    if strongest and k >= 0:
        gx = best * unit[k, 0]
        gy = best * unit[k, 1]
    norm = math.hypot(gx, gy)
    if 1e-9 < norm < saturation:
        gx *= saturation / norm
        gy *= saturation / norm
    out = np.empty(2)
    out[0] = force[0]
    out[1] = force[1]
    if strongest and k >= 0 and (force[0] != 0.0 or force[1] != 0.0):
        scale = max(norm, saturation) / total
        out[0] = force[0] * scale
        out[1] = force[1] * scale
    out[0] += gx
    out[1] += gy
    return out


@njit(cache=True)
def force_lookup_kernel(
    keys: np.ndarray, vals: np.ndarray, classes: np.ndarray, default: float
) -> np.ndarray:
    """``vals`` of each class id in the sorted ``keys`` (``default`` where it is missing)."""
    n = classes.shape[0]
    out = np.full(n, default)
    m = keys.shape[0]
    if m == 0:
        return out
    for i in range(n):
        c = classes[i]
        lo = 0
        hi = m
        while lo < hi:  # np.searchsorted(keys, c, side="left")
            mid = (lo + hi) // 2
            if keys[mid] < c:
                lo = mid + 1
            else:
                hi = mid
        if lo < m and keys[lo] == c:
            out[i] = vals[lo]
    return out


@njit(cache=True)
def visit_add_kernel(
    counts: np.ndarray, disc: np.ndarray, ci: int, cj: int, r: int, seconds: float
) -> None:
    """Add ``disc * seconds`` to the window of ``counts`` centred on cell (ci, cj) (the disc
    is (2r + 1)² cells; the window is clipped to the grid), in place."""
    nx, ny = counts.shape
    i0 = max(ci - r, 0)
    i1 = min(ci + r + 1, nx)
    j0 = max(cj - r, 0)
    j1 = min(cj + r + 1, ny)
    for i in range(i0, i1):
        for j in range(j0, j1):
            counts[i, j] += disc[i - (ci - r), j - (cj - r)] * seconds


@njit(cache=True)
def project_on_path_kernel(
    px: float,
    py: float,
    path: np.ndarray,
    cum: np.ndarray,
    seg_len: np.ndarray,
    k0: int,
    k1: int,
    lo: float,
    hi: float,
) -> float:
    """Arc length of the point of segments k0..k1−1 of ``path`` closest to (px, py) whose arc
    length lies in [lo, hi] (the first on ties); NaN if none does."""
    best = np.inf
    s_best = np.nan
    found = False
    for k in range(k0, k1):
        ax = path[k, 0]
        ay = path[k, 1]
        dx = path[k + 1, 0] - ax
        dy = path[k + 1, 1] - ay
        t = ((px - ax) * dx + (py - ay) * dy) / max(seg_len[k] ** 2, 1e-18)
        t = min(max(t, 0.0), 1.0)
        d = math.hypot(ax + t * dx - px, ay + t * dy - py)
        s = cum[k] + t * seg_len[k]
        if s >= lo and s <= hi and (not found or d < best):
            best = d
            s_best = s
            found = True
    return s_best


@njit(cache=True)
def odometry_frame_kernel(
    tx: float, ty: float, tyaw: float, ox: float, oy: float, oyaw: float, pts: np.ndarray
) -> np.ndarray:
    """World points (n, 2) relative to the true pose (tx, ty, tyaw), placed at the odometry
    pose (ox, oy, oyaw) (:func:`~fiasco_sim.navigation.command.items_in_odometry_frame`)."""
    c1 = math.cos(-tyaw)
    s1 = math.sin(-tyaw)
    c2 = math.cos(oyaw)
    s2 = math.sin(oyaw)
    n = pts.shape[0]
    out = np.empty((n, 2))
    for i in range(n):
        rx = pts[i, 0] - tx
        ry = pts[i, 1] - ty
        lx = rx * c1 + ry * -s1
        ly = rx * s1 + ry * c1
        out[i, 0] = (lx * c2 + ly * -s2) + ox
        out[i, 1] = (lx * s2 + ly * c2) + oy
    return out
