"""UV sphere: ``segments`` around the y axis, ``rings`` from pole to pole, centred at the origin."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from .._checks import integer, number
from ..lighting import dot, normalize
from ..mesh import Mesh, vertex_normals
from ._base import Rays, Shape
from ._rays import missed_as_inf, quadratic_roots

if TYPE_CHECKING:
    from .._object import SceneObject


def sphere_triangles(radius: float, segments: int, rings: int) -> tuple[np.ndarray, np.ndarray]:
    """Positions (V, 3) and counter-clockwise (outward) faces (F, 3) of a UV sphere.

    Poles are single vertices on +y and -y; every band between two latitudes is
    a ring of quads split into two triangles, the caps are triangle fans.
    """
    theta = np.linspace(0.0, np.pi, rings + 1)[1:-1]            # polar angle from +y
    phi = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    t, f = np.meshgrid(theta, phi, indexing="ij")
    ring_points = np.stack([np.sin(t) * np.cos(f), np.cos(t), -np.sin(t) * np.sin(f)], axis=-1)
    positions = radius * np.concatenate([[[0.0, 1.0, 0.0]], ring_points.reshape(-1, 3),
                                         [[0.0, -1.0, 0.0]]])
    north, south = 0, len(positions) - 1
    j = np.arange(segments)
    j1 = (j + 1) % segments

    def at(ring: int, k: np.ndarray) -> np.ndarray:
        return 1 + ring * segments + k

    faces = [np.stack([np.full(segments, north), at(0, j), at(0, j1)], axis=1)]
    for ring in range(rings - 2):
        a, b, c, d = at(ring, j), at(ring + 1, j), at(ring + 1, j1), at(ring, j1)
        faces += [np.stack([a, b, c], axis=1), np.stack([a, c, d], axis=1)]
    last = rings - 2
    faces.append(np.stack([at(last, j), np.full(segments, south), at(last, j1)], axis=1))
    return positions, np.concatenate(faces).astype(np.int64)


class Sphere(Shape):
    """``radius`` (1), ``segments`` (48, around +y), ``rings`` (24, pole to pole)."""

    name = "sphere"
    parameters = {"radius": number(0.0, lo_open=True), "segments": integer(3, 4096),
                  "rings": integer(2, 4096)}
    defaults = {"radius": 1.0, "segments": 48, "rings": 24}
    analytic = True
    convex = True

    def triangle_count(self, params: dict[str, Any]) -> int:
        return 2 * params["segments"] * (params["rings"] - 1)

    def tessellate(self, obj: SceneObject, source: str, path: str) -> Mesh:
        p = obj.params
        positions, faces = sphere_triangles(p["radius"], p["segments"], p["rings"])
        return Mesh.single(positions, vertex_normals(positions, faces), faces, obj)

    def intersect(self, params: dict[str, Any], o: np.ndarray, d: np.ndarray) -> Rays:
        """``|o + t d| = radius``."""
        return missed_as_inf(*quadratic_roots(dot(d, d), dot(o, d), dot(o, o) - params["radius"] ** 2))

    def normal(self, params: dict[str, Any], p: np.ndarray) -> np.ndarray:
        return normalize(p)

    def primitive(self, params: dict[str, Any]) -> tuple[str, dict[str, float]]:
        return "sphere", {"radius": params["radius"]}
