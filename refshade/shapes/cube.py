"""Axis-aligned cube centred at the origin, each face an n x n grid, sharp edges."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from .._checks import MAX_SUBDIVISIONS, integer, number
from ..mesh import Mesh
from ._base import Rays, Shape
from ._rays import box_normal, intersect_box

if TYPE_CHECKING:
    from .._object import SceneObject

# (normal, u, v) with u x v = normal, so that (u, v)-counter-clockwise quads face outwards
FACE_FRAMES = (
    ((1, 0, 0), (0, 0, -1), (0, 1, 0)),
    ((-1, 0, 0), (0, 0, 1), (0, 1, 0)),
    ((0, 1, 0), (1, 0, 0), (0, 0, -1)),
    ((0, -1, 0), (1, 0, 0), (0, 0, 1)),
    ((0, 0, 1), (1, 0, 0), (0, 1, 0)),
    ((0, 0, -1), (-1, 0, 0), (0, 1, 0)),
)


def grid_quads(nu: int, nv: int) -> np.ndarray:
    """Counter-clockwise triangles (2 per cell) of an (nu+1) x (nv+1) point grid, u fastest."""
    i, j = np.meshgrid(np.arange(nu), np.arange(nv), indexing="xy")
    a = (j * (nu + 1) + i).ravel()
    b, c, d = a + 1, a + nu + 2, a + nu + 1
    return np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)]).astype(np.int64)


def cube_triangles(size: float, subdivisions: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Positions, normals (the face normal at every vertex: edges stay sharp) and faces."""
    half = size / 2.0
    t = np.linspace(-half, half, subdivisions + 1)
    u, v = np.meshgrid(t, t, indexing="xy")
    cells = grid_quads(subdivisions, subdivisions)
    positions: list[np.ndarray] = []
    normals: list[np.ndarray] = []
    faces: list[np.ndarray] = []
    for frame in FACE_FRAMES:
        normal, du, dv = (np.array(x, dtype=np.float64) for x in frame)
        p = half * normal + u.reshape(-1, 1) * du + v.reshape(-1, 1) * dv
        faces.append(cells + sum(len(q) for q in positions))
        positions.append(p)
        normals.append(np.broadcast_to(normal, p.shape))
    return np.concatenate(positions), np.concatenate(normals), np.concatenate(faces)


class Cube(Shape):
    """``size`` (edge length, 2), ``subdivisions`` (each face n x n quads, 1)."""

    name = "cube"
    parameters = {"size": number(0.0, lo_open=True), "subdivisions": integer(1, MAX_SUBDIVISIONS)}
    defaults = {"size": 2.0, "subdivisions": 1}
    analytic = True
    convex = True

    def triangle_count(self, params: dict[str, Any]) -> int:
        return 12 * params["subdivisions"] ** 2

    def tessellate(self, obj: SceneObject, source: str, path: str) -> Mesh:
        positions, normals, faces = cube_triangles(obj.params["size"], obj.params["subdivisions"])
        return Mesh.single(positions, normals, faces, obj)

    def intersect(self, params: dict[str, Any], o: np.ndarray, d: np.ndarray) -> Rays:
        return intersect_box(o, d, params["size"] / 2.0)

    def normal(self, params: dict[str, Any], p: np.ndarray) -> np.ndarray:
        return box_normal(p)

    def primitive(self, params: dict[str, Any]) -> tuple[str, dict[str, float]]:
        return "box", {"half": params["size"] / 2.0}
