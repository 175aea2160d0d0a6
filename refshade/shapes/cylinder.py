"""A capped cylinder about the +y axis, centred at the origin.

Its side is one smooth surface (radial normals, shared around the circumference);
each cap is flat with its own vertices, so the edges between caps and side stay sharp,
as a machined part's do.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from .._checks import integer, number
from ..mesh import Mesh
from ._base import Rays, Shape
from ._rays import quadratic_roots

if TYPE_CHECKING:
    from .._object import SceneObject

SEGMENTS_FOR_PEERS = 1024


def cylinder_triangles(radius: float, height: float,
                       segments: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Positions, normals and counter-clockwise (outward) faces: side, top cap, bottom cap.

    Ring point k sits at angle ``phi = 2 pi k / segments`` at ``(r cos phi, y, -r sin phi)``,
    so k increases counter-clockwise seen from +y.
    """
    phi = 2.0 * np.pi * np.arange(segments) / segments
    rim = np.stack([np.cos(phi), np.zeros(segments), -np.sin(phi)], axis=1)
    half = height / 2.0
    k = np.arange(segments)
    k1 = (k + 1) % segments
    bottom_ring, top_ring = radius * rim + [0.0, -half, 0.0], radius * rim + [0.0, half, 0.0]
    # side: bottom ring 0..s-1, top ring s..2s-1; normals radial
    side_p = np.concatenate([bottom_ring, top_ring])
    side_n = np.concatenate([rim, rim])
    side_f = np.concatenate([np.stack([k, k1, segments + k1], 1), np.stack([k, segments + k1,
                                                                             segments + k], 1)])
    # caps: a centre and a ring of their own, fans
    top_p = np.concatenate([[[0.0, half, 0.0]], top_ring])
    bottom_p = np.concatenate([[[0.0, -half, 0.0]], bottom_ring])
    top_f = np.stack([np.zeros(segments, dtype=np.int64), 1 + k, 1 + k1], 1) + len(side_p)
    bottom_f = np.stack([np.zeros(segments, dtype=np.int64), 1 + k1, 1 + k], 1) + len(side_p) \
        + len(top_p)
    positions = np.concatenate([side_p, top_p, bottom_p])
    normals = np.concatenate([side_n, np.tile([0.0, 1.0, 0.0], (segments + 1, 1)),
                              np.tile([0.0, -1.0, 0.0], (segments + 1, 1))])
    faces = np.concatenate([side_f, top_f, bottom_f]).astype(np.int64)
    return positions, normals, faces


class Cylinder(Shape):
    """``radius`` (1), ``height`` (2), ``segments`` (48 around the axis)."""

    name = "cylinder"
    parameters = {"radius": number(0.0, lo_open=True), "height": number(0.0, lo_open=True),
                  "segments": integer(3, 65536)}
    defaults = {"radius": 1.0, "height": 2.0, "segments": 48}
    analytic = True
    convex = True

    def triangle_count(self, params: dict[str, Any]) -> int:
        return 4 * params["segments"]

    def tessellate(self, obj: SceneObject, source: str, path: str) -> Mesh:
        p = obj.params
        positions, normals, faces = cylinder_triangles(p["radius"], p["height"], p["segments"])
        return Mesh.single(positions, normals, faces, obj)

    def fine_params(self, params: dict[str, Any]) -> dict[str, Any]:
        return {**params, "segments": max(params["segments"], SEGMENTS_FOR_PEERS)}

    def intersect(self, params: dict[str, Any], o: np.ndarray, d: np.ndarray) -> Rays:
        """The side ``x^2 + z^2 = r^2`` within ``|y| <= h/2`` and the caps ``y = +-h/2``
        within ``x^2 + z^2 <= r^2``; entry and exit are the nearest and farthest valid hits."""
        r, half = params["radius"], params["height"] / 2.0
        eps = 1e-12 * (r + half)
        candidates = []
        with np.errstate(divide="ignore", invalid="ignore"):
            for t in quadratic_roots(d[:, 0]**2 + d[:, 2]**2, o[:, 0] * d[:, 0] + o[:, 2] * d[:, 2],
                                     o[:, 0]**2 + o[:, 2]**2 - r * r):
                y = o[:, 1] + t * d[:, 1]
                candidates.append(np.where(np.abs(y) <= half + eps, t, np.nan))
            for s in (-half, half):
                t = (s - o[:, 1]) / d[:, 1]
                x, z = o[:, 0] + t * d[:, 0], o[:, 2] + t * d[:, 2]
                candidates.append(np.where(np.isfinite(t) & (x * x + z * z <= (r + eps)**2), t,
                                           np.nan))
        stack = np.stack(candidates, axis=1)
        entry = np.min(np.where(np.isnan(stack), np.inf, stack), axis=1)
        exit_ = np.max(np.where(np.isnan(stack), -np.inf, stack), axis=1)
        hit = np.isfinite(entry)
        return np.where(hit, entry, np.inf), np.where(hit, exit_, np.inf)

    def normal(self, params: dict[str, Any], p: np.ndarray) -> np.ndarray:
        """Radial on the side, +-y on the caps (whichever surface the point is nearer)."""
        r, half = params["radius"], params["height"] / 2.0
        rho = np.hypot(p[:, 0], p[:, 2])
        on_cap = np.abs(np.abs(p[:, 1]) - half) < np.abs(rho - r)
        radial = np.stack([p[:, 0], np.zeros(len(p)), p[:, 2]], axis=1) / np.where(
            rho > 0, rho, 1.0)[:, None]
        cap = np.zeros_like(p)
        cap[:, 1] = np.sign(p[:, 1])
        return np.where(on_cap[:, None], cap, radial)

    def primitive(self, params: dict[str, Any]) -> tuple[str, dict[str, float]]:
        return "cylinder", {"radius": params["radius"], "height": params["height"]}
