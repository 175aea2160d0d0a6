"""Ray intersections shared by the analytic shapes (object space, rays ``o + t d``)."""

from __future__ import annotations

import numpy as np


def quadratic_roots(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Both roots of ``a t^2 + 2 b t + c = 0`` (nan where none), smaller first.

    The stable form ``q = -(b + sign(b) sqrt(b^2 - a c))``, ``t = q / a, c / q``
    avoids the cancellation of the textbook formula (Numerical Recipes, 5.6).
    """
    disc = b * b - a * c
    ok = disc >= 0.0
    root = np.sqrt(np.where(ok, disc, 0.0))
    q = -(b + np.copysign(root, b))
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = q / a, c / q
    t1 = np.where(ok, t1, np.nan)
    t2 = np.where(ok & (q != 0), t2, np.where(ok, t1, np.nan))
    return np.fmin(t1, t2), np.fmax(t1, t2)


def missed_as_inf(t0: np.ndarray, t1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return np.where(np.isnan(t0), np.inf, t0), np.where(np.isnan(t1), np.inf, t1)


def intersect_box(o: np.ndarray, d: np.ndarray, half: float) -> tuple[np.ndarray, np.ndarray]:
    """The slab method (Kay and Kajiya 1986) for ``|x|, |y|, |z| <= half``."""
    with np.errstate(divide="ignore", invalid="ignore"):
        lo = (-half - o) / d
        hi = (half - o) / d
    near = np.nanmax(np.fmin(lo, hi), axis=1)
    far = np.nanmin(np.fmax(lo, hi), axis=1)
    hit = near <= far
    return np.where(hit, near, np.inf), np.where(hit, far, np.inf)


def box_normal(p: np.ndarray) -> np.ndarray:
    """The outward normal of an axis-aligned box centred at the origin: the dominant axis."""
    axis = np.argmax(np.abs(p), axis=1)
    n = np.zeros_like(p)
    rows = np.arange(len(p))
    n[rows, axis] = np.sign(p[rows, axis])
    return n
