"""The compiled engine's ray cast (numba): the exact method's analytic intersections, one
ray per iteration, in parallel.

Each kernel is the twin of a NumPy intersection in :mod:`refshade.shapes` (the oracle) and
repeats its floating-point operations in the same order, so both give the same entry and
exit ``t`` to the last bit and make the same hit decisions on the seams and the silhouette
(``tests/core/test_engines.py``). A shape is chosen by its
:meth:`refshade.shapes.Shape.primitive`: the sphere, the box, the capped cylinder and the
rounded box (the bevelled die). Divisions by a zero direction component give infinities or
NaN as in NumPy (``error_model="numpy"``), which the slab test and the candidates' validity
checks read as NumPy's ``fmin`` / ``nanmax`` do.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba import prange


@numba.njit(inline="always", cache=True, nogil=True, error_model="numpy")
def _fmin(a: float, b: float) -> float:  # pragma: no cover - compiled
    """``np.fmin``: the other operand where one is NaN."""
    if a != a:
        return b
    if b != b:
        return a
    return min(a, b)


@numba.njit(inline="always", cache=True, nogil=True, error_model="numpy")
def _fmax(a: float, b: float) -> float:  # pragma: no cover - compiled
    if a != a:
        return b
    if b != b:
        return a
    return max(a, b)


@numba.njit(inline="always", cache=True, nogil=True, error_model="numpy")
def _roots(a: float, b: float, c: float) -> tuple[float, float]:  # pragma: no cover - compiled
    """:func:`refshade.shapes._rays.quadratic_roots` for one ray: both roots of
    ``a t^2 + 2 b t + c = 0`` in the stable form (Numerical Recipes 5.6), NaN where none."""
    disc = b * b - a * c
    if not disc >= 0.0:
        return np.nan, np.nan
    q = -(b + math.copysign(math.sqrt(disc), b))
    t1 = q / a
    t2 = c / q if q != 0.0 else t1
    return _fmin(t1, t2), _fmax(t1, t2)


@numba.njit(inline="always", cache=True, nogil=True, error_model="numpy")
def _slab(o0: float, o1: float, o2: float, d0: float, d1: float, d2: float,
          half: float) -> tuple[float, float]:  # pragma: no cover - compiled
    """:func:`refshade.shapes._rays.intersect_box` for one ray (Kay and Kajiya's slabs):
    entry and exit, both inf on a miss."""
    near = np.nan
    far = np.nan
    for k in range(3):
        o = o0 if k == 0 else (o1 if k == 1 else o2)
        d = d0 if k == 0 else (d1 if k == 1 else d2)
        lo = (-half - o) / d
        hi = (half - o) / d
        entering = _fmin(lo, hi)
        leaving = _fmax(lo, hi)
        if entering == entering:
            near = entering if near != near else max(near, entering)
        if leaving == leaving:
            far = leaving if far != far else min(far, leaving)
    if near <= far:
        return near, far
    return np.inf, np.inf


@numba.njit(parallel=True, cache=True, nogil=True, error_model="numpy")
def _box(o: np.ndarray, d: np.ndarray, half: float) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover
    """:func:`refshade.shapes._rays.intersect_box` (the cube, the sharp die)."""
    count = len(o)
    entry = np.empty(count)
    exit_ = np.empty(count)
    for r in prange(count):
        entry[r], exit_[r] = _slab(o[r, 0], o[r, 1], o[r, 2], d[r, 0], d[r, 1], d[r, 2], half)
    return entry, exit_


@numba.njit(parallel=True, cache=True, nogil=True, error_model="numpy")
def _sphere(o: np.ndarray, d: np.ndarray,
            radius_sq: float) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - compiled
    """:meth:`refshade.shapes.sphere.Sphere.intersect`: ``|o + t d| = radius``."""
    count = len(o)
    entry = np.empty(count)
    exit_ = np.empty(count)
    for r in prange(count):
        o0, o1, o2, d0, d1, d2 = o[r, 0], o[r, 1], o[r, 2], d[r, 0], d[r, 1], d[r, 2]
        t0, t1 = _roots(d0 * d0 + d1 * d1 + d2 * d2, o0 * d0 + o1 * d1 + o2 * d2,
                        (o0 * o0 + o1 * o1 + o2 * o2) - radius_sq)
        entry[r] = np.inf if t0 != t0 else t0
        exit_[r] = np.inf if t1 != t1 else t1
    return entry, exit_


@numba.njit(parallel=True, cache=True, nogil=True, error_model="numpy")
def _cylinder(o: np.ndarray, d: np.ndarray, radius: float, half: float, eps: float,
              cap_radius_sq: float) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - compiled
    """:meth:`refshade.shapes.cylinder.Cylinder.intersect`: the side within the height, the
    caps within the radius; ``cap_radius_sq`` is ``(radius + eps)**2`` as Python computes it."""
    count = len(o)
    entry = np.empty(count)
    exit_ = np.empty(count)
    for r in prange(count):
        o0, o1, o2, d0, d1, d2 = o[r, 0], o[r, 1], o[r, 2], d[r, 0], d[r, 1], d[r, 2]
        lo = np.inf
        hi = -np.inf
        roots = _roots(d0 * d0 + d2 * d2, o0 * d0 + o2 * d2, (o0 * o0 + o2 * o2) - radius * radius)
        for t in roots:
            if abs(o1 + t * d1) <= half + eps:
                lo = min(lo, t)
                hi = max(hi, t)
        for s in (-half, half):
            t = (s - o1) / d1
            x = o0 + t * d0
            z = o2 + t * d2
            if math.isfinite(t) and x * x + z * z <= cap_radius_sq:
                lo = min(lo, t)
                hi = max(hi, t)
        hit = math.isfinite(lo)
        entry[r] = lo if hit else np.inf
        exit_[r] = hi if hit else np.inf
    return entry, exit_


@numba.njit(parallel=True, cache=True, nogil=True, error_model="numpy")
def _rounded_box(o: np.ndarray, d: np.ndarray, half: float, radius: float,
                 radius_sq: float) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - compiled
    """:func:`refshade.shapes.die.intersect_rounded_box`: the 6 flat faces, the 12 edge
    cylinders and the 8 corner spheres, each valid on its own piece (tolerance ``eps``),
    for the rays that meet the bounding box."""
    eps = 1e-9 * (half + radius)
    outer = half + radius
    count = len(o)
    entry = np.empty(count)
    exit_ = np.empty(count)
    for r in prange(count):
        p_o = (o[r, 0], o[r, 1], o[r, 2])
        p_d = (d[r, 0], d[r, 1], d[r, 2])
        lo = np.inf
        hi = -np.inf
        if math.isfinite(_slab(p_o[0], p_o[1], p_o[2], p_d[0], p_d[1], p_d[2], outer)[0]):
            for k in range(3):
                i = 1 if k == 0 else 0
                j = 1 if k == 2 else 2
                ok, ik, jk = p_o[k], p_o[i], p_o[j]
                dk, di, dj = p_d[k], p_d[i], p_d[j]
                for s in (-1.0, 1.0):
                    t = (s * outer - ok) / dk
                    if (math.isfinite(t) and abs(ik + t * di) <= half + eps
                            and abs(jk + t * dj) <= half + eps):
                        lo = min(lo, t)
                        hi = max(hi, t)
                for si in (-1.0, 1.0):
                    for sj in (-1.0, 1.0):
                        oi = ik - si * half
                        oj = jk - sj * half
                        for t in _roots(di * di + dj * dj, oi * di + oj * dj,
                                        (oi * oi + oj * oj) - radius_sq):
                            if (math.isfinite(t) and abs(ok + t * dk) <= half + eps
                                    and ((ik + t * di) - si * half) * si >= -eps
                                    and ((jk + t * dj) - sj * half) * sj >= -eps):
                                lo = min(lo, t)
                                hi = max(hi, t)
            a = p_d[0] * p_d[0] + p_d[1] * p_d[1] + p_d[2] * p_d[2]
            for sx in (-1.0, 1.0):
                for sy in (-1.0, 1.0):
                    for sz in (-1.0, 1.0):
                        cx = p_o[0] - sx * half
                        cy = p_o[1] - sy * half
                        cz = p_o[2] - sz * half
                        for t in _roots(a, cx * p_d[0] + cy * p_d[1] + cz * p_d[2],
                                        (cx * cx + cy * cy + cz * cz) - radius_sq):
                            if (math.isfinite(t)
                                    and ((p_o[0] + t * p_d[0]) - sx * half) * sx >= -eps
                                    and ((p_o[1] + t * p_d[1]) - sy * half) * sy >= -eps
                                    and ((p_o[2] + t * p_d[2]) - sz * half) * sz >= -eps):
                                lo = min(lo, t)
                                hi = max(hi, t)
        hit = math.isfinite(lo)
        entry[r] = lo if hit else np.inf
        exit_[r] = hi if hit else np.inf
    return entry, exit_
