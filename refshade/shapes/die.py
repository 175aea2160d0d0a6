"""The lecture's exercise: a standard right-handed die with painted pips and rounded edges.

Layout: opposite faces sum to 7 and the faces with 1, 2 and 3 pips meet
counter-clockwise (seen from outside) around their shared corner:
1 on +z, 2 on +x, 3 on +y, hence 6 on -z, 5 on -x, 4 on -y.

Construction: every face is a grid on the face of the outer cube of edge
``size``; each grid point ``p`` is moved to ``c + bevel * normalize(p - c)``,
with ``c`` the nearest point of the inner box of half-width ``size/2 - bevel``.
That point lies on the rounded box (the set of points at distance ``bevel``
from the inner box): flat on the faces, cylindrical along the edges, spherical
at the corners. The grid spacing in the bevel band follows ``tan`` so that the
arc is cut into equal angles. The flat part of a face is a 3 x 3 arrangement of
cells; a cell holding a pip is a disc (pip material) inside a ring that meets
the cell's square boundary on the same points as its neighbours, so the surface
has no cracks and no T-junctions.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from .._checks import MAX_SUBDIVISIONS, Context, SceneError, instance_of, integer, join, number, tuple_of
from ..lighting import dot, normalize
from ..material import Material, read_material
from ..mesh import Mesh, weld
from ._base import Rays, Shape
from ._rays import box_normal, intersect_box, quadratic_roots
from .cube import grid_quads

if TYPE_CHECKING:
    from .._object import SceneObject

DEFAULT_PIP_MATERIAL = Material(ambient=(0.02, 0.02, 0.02, 1.0), diffuse=(0.02, 0.02, 0.02, 1.0))
SUBDIVISIONS_FOR_PEERS = 24

# face pip count -> (normal, u, v) with u x v = normal
FACE_FRAMES = {
    1: ((0, 0, 1), (1, 0, 0), (0, 1, 0)),
    2: ((1, 0, 0), (0, 0, -1), (0, 1, 0)),
    3: ((0, 1, 0), (1, 0, 0), (0, 0, -1)),
    4: ((0, -1, 0), (1, 0, 0), (0, 0, 1)),
    5: ((-1, 0, 0), (0, 0, 1), (0, 1, 0)),
    6: ((0, 0, -1), (-1, 0, 0), (0, 1, 0)),
}

# pip cells (i, j) of the 3 x 3 grid, i along u, j along v
PIP_CELLS = {
    1: [(1, 1)],
    2: [(0, 0), (2, 2)],
    3: [(2, 0), (1, 1), (0, 2)],
    4: [(0, 0), (2, 0), (0, 2), (2, 2)],
    5: [(0, 0), (2, 0), (0, 2), (2, 2), (1, 1)],
    6: [(0, 0), (0, 1), (0, 2), (2, 0), (2, 1), (2, 2)],
}


def flat_half_width(size: float, bevel: float) -> float:
    return size / 2.0 - bevel


def max_pip_radius(size: float, bevel: float) -> float:
    """A pip must fit inside its cell: radius below a sixth of the flat width."""
    return flat_half_width(size, bevel) / 3.0


def pip_centres(count: int, size: float, bevel: float) -> np.ndarray:
    """(count, 2) pip centres in the face's (u, v) coordinates."""
    cell = 2.0 * flat_half_width(size, bevel) / 3.0
    return np.array([((i - 1) * cell, (j - 1) * cell) for i, j in PIP_CELLS[count]])


def axis_grid(size: float, bevel: float, subdivisions: int) -> tuple[np.ndarray, int]:
    """1-D grid along a face axis and the index of the flat region's first point.

    Flat part: 3 cells of ``subdivisions`` segments each; bevel band on each side:
    ``subdivisions`` segments of equal angle up to 45 degrees (the other half of
    the quarter arc belongs to the neighbouring face).
    """
    h = flat_half_width(size, bevel)
    flat = np.linspace(-h, h, 3 * subdivisions + 1)
    if bevel == 0.0:
        return flat, 0
    angles = np.linspace(0.0, np.pi / 4.0, subdivisions + 1)[1:]
    band = h + bevel * np.tan(angles)
    band[-1] = size / 2.0
    return np.concatenate([-band[::-1], flat, band]), subdivisions


def _pip_cell(u0: float, v0: float, u1: float, v1: float, centre: np.ndarray, radius: float,
              subdivisions: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points (P, 2), faces (F, 3) and pip flags (F,) of one cell holding a pip.

    The square boundary carries ``subdivisions`` points per side, matching the
    neighbouring grid; the circle carries the same count at the same angles.
    """
    n = subdivisions
    s = np.linspace(0.0, 1.0, n + 1)[:-1]
    boundary = np.concatenate([
        np.stack([u0 + s * (u1 - u0), np.full(n, v0)], 1),
        np.stack([np.full(n, u1), v0 + s * (v1 - v0)], 1),
        np.stack([u1 - s * (u1 - u0), np.full(n, v1)], 1),
        np.stack([np.full(n, u0), v1 - s * (v1 - v0)], 1),
    ])
    centre = np.asarray(centre, dtype=np.float64)
    offset = boundary - centre
    direction = offset / np.linalg.norm(offset, axis=1, keepdims=True)
    circle = centre + radius * direction
    ring_steps = max(1, n // 2)
    disc_steps = max(1, n // 2)
    rings = [circle + (k / ring_steps) * (boundary - circle) for k in range(ring_steps + 1)]
    discs = [centre + (radius * k / disc_steps) * direction for k in range(1, disc_steps + 1)]
    loops = discs + rings[1:]          # radius increasing; discs[-1] is the circle
    m = len(boundary)
    points = np.concatenate([[centre], *loops])
    faces, is_pip = [], []
    i = np.arange(m)
    i1 = (i + 1) % m
    faces.append(np.stack([np.zeros(m, dtype=np.int64), 1 + i, 1 + i1], 1))
    is_pip.append(np.ones(m, dtype=bool))
    for k in range(len(loops) - 1):
        inner, outer = 1 + k * m, 1 + (k + 1) * m
        faces += [np.stack([inner + i, outer + i, outer + i1], 1),
                  np.stack([inner + i, outer + i1, inner + i1], 1)]
        pip = k < disc_steps - 1
        is_pip += [np.full(m, pip), np.full(m, pip)]
    return points, np.concatenate(faces), np.concatenate(is_pip)


def die_face_triangles(count: int, size: float, bevel: float, pip_radius: float,
                       subdivisions: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One face in (u, v): points (P, 2), faces (F, 3), pip flags (F,)."""
    t, first_flat = axis_grid(size, bevel, subdivisions)
    n = subdivisions
    nu = len(t) - 1
    u, v = np.meshgrid(t, t, indexing="xy")
    points = [np.stack([u.ravel(), v.ravel()], 1)]
    quads = grid_quads(nu, nu).reshape(2, nu, nu, 3)       # (triangle half, row j, column i)
    keep = np.ones((nu, nu), dtype=bool)
    faces, flags, offset = [], [], len(points[0])
    for (ci, cj), centre in zip(PIP_CELLS[count], pip_centres(count, size, bevel)):
        i0, j0 = first_flat + ci * n, first_flat + cj * n
        keep[j0:j0 + n, i0:i0 + n] = False
        p, f, pip = _pip_cell(t[i0], t[j0], t[i0 + n], t[j0 + n], centre, pip_radius, n)
        points.append(p)
        faces.append(f + offset)
        flags.append(pip)
        offset += len(p)
    grid_faces = quads[:, keep].reshape(-1, 3)
    faces.insert(0, grid_faces)
    flags.insert(0, np.zeros(len(grid_faces), dtype=bool))
    return np.concatenate(points), np.concatenate(faces), np.concatenate(flags)


def round_box(p: np.ndarray, size: float, bevel: float) -> tuple[np.ndarray, np.ndarray]:
    """Map points of the outer cube's surface to the rounded box; returns positions and normals.

    ``c = clip(p, -h, h)`` is the nearest point of the inner box, the exact
    surface normal there is ``normalize(p - c)`` and the surface point is
    ``c + bevel * normal`` (the rounded box is the set at distance ``bevel``
    from the inner box).
    """
    h = flat_half_width(size, bevel)
    c = np.clip(p, -h, h)
    d = p - c
    length = np.linalg.norm(d, axis=1, keepdims=True)
    normal = d / np.where(length > 0, length, 1.0)
    return c + bevel * normal, normal


def die_triangles(size: float, bevel: float, pip_radius: float, subdivisions: int
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """All six faces: positions (V, 3), faces (F, 3), face number 1..6 (F,), pip flags (F,).

    Vertices are not yet shared between faces (see :func:`refshade.mesh.weld`).
    """
    positions: list[np.ndarray] = []
    faces: list[np.ndarray] = []
    numbers: list[np.ndarray] = []
    pips: list[np.ndarray] = []
    offset = 0
    for count, frame in FACE_FRAMES.items():
        normal, du, dv = (np.array(x, dtype=np.float64) for x in frame)
        uv, f, pip = die_face_triangles(count, size, bevel, pip_radius, subdivisions)
        p = (size / 2.0) * normal + uv[:, :1] * du + uv[:, 1:] * dv
        positions.append(round_box(p, size, bevel)[0])
        faces.append(f + offset)
        numbers.append(np.full(len(f), count))
        pips.append(pip)
        offset += len(p)
    return (np.concatenate(positions), np.concatenate(faces), np.concatenate(numbers),
            np.concatenate(pips))


def _six_materials(value: Any, key: str, source: str) -> tuple[Material, ...]:
    if not isinstance(value, (list, tuple)) or len(value) != 6:
        got = f"{len(value)} entries" if isinstance(value, (list, tuple)) else type(value).__name__
        raise SceneError(source, key, f"must be an array of 6 material tables (faces 1..6), got {got}")
    return tuple_of(instance_of(Material, read_material))(value, key, source)


def _weld_per_face(raw: np.ndarray, faces: np.ndarray, ids: np.ndarray, numbers: np.ndarray,
                   size: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Weld within each die face only (sharp die): no vertex is shared across an edge.

    ``die_triangles`` lists the faces 1..6 in order, so the concatenation keeps
    the drawing order.
    """
    positions, normals, out_faces = [], [], []
    offset = 0
    for face_number in range(1, 7):
        mask = numbers == face_number
        p, n, f = weld(raw, faces[mask], ids[mask], tolerance=size * 1e-9)
        positions.append(p)
        normals.append(n)
        out_faces.append(f + offset)
        offset += len(p)
    return np.concatenate(positions), np.concatenate(normals), np.concatenate(out_faces)


def intersect_rounded_box(o: np.ndarray, d: np.ndarray, half: float, radius: float) -> Rays:
    """The set at distance ``radius`` from the box of half-width ``half``.

    Candidates: the 6 face planes (valid over the flat square), both roots of the
    12 edge cylinders (valid along the edge, in its quadrant) and of the 8 corner
    spheres (valid in their octant); entry and exit are the nearest and farthest
    valid ones. A tolerance of 1e-9 of the size closes the seams between pieces.
    """
    entry = np.full(len(o), np.inf)
    exit_ = np.full(len(o), np.inf)
    outer = np.isfinite(intersect_box(o, d, half + radius)[0])     # only rays that can hit
    if np.any(outer):
        entry[outer], exit_[outer] = _rounded_box_hits(o[outer], d[outer], half, radius)
    return entry, exit_


def _rounded_box_hits(o: np.ndarray, d: np.ndarray, half: float, radius: float) -> Rays:
    eps = 1e-9 * (half + radius)
    candidates = []

    def keep(t: np.ndarray, valid: np.ndarray) -> None:
        candidates.append(np.where(valid & np.isfinite(t), t, np.nan))

    with np.errstate(divide="ignore", invalid="ignore"):
        for k in range(3):
            i, j = [a for a in range(3) if a != k]
            for s in (-1.0, 1.0):
                t = (s * (half + radius) - o[:, k]) / d[:, k]
                p = o + t[:, None] * d
                keep(t, (np.abs(p[:, i]) <= half + eps) & (np.abs(p[:, j]) <= half + eps))
            for si in (-1.0, 1.0):
                for sj in (-1.0, 1.0):
                    oi, oj = o[:, i] - si * half, o[:, j] - sj * half
                    roots = quadratic_roots(d[:, i]**2 + d[:, j]**2, oi * d[:, i] + oj * d[:, j],
                                            oi * oi + oj * oj - radius**2)
                    for t in roots:
                        p = o + t[:, None] * d
                        keep(t, (np.abs(p[:, k]) <= half + eps) & ((p[:, i] - si * half) * si >= -eps)
                             & ((p[:, j] - sj * half) * sj >= -eps))
        for corner in np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).T.reshape(-1, 3):
            oc = o - corner * half
            for t in quadratic_roots(dot(d, d), dot(oc, d), dot(oc, oc) - radius**2):
                p = o + t[:, None] * d
                keep(t, np.all((p - corner * half) * corner >= -eps, axis=1))
    stack = np.stack(candidates, axis=1)
    entry = np.min(np.where(np.isnan(stack), np.inf, stack), axis=1)
    exit_ = np.max(np.where(np.isnan(stack), -np.inf, stack), axis=1)
    hit = np.isfinite(entry)
    return np.where(hit, entry, np.inf), np.where(hit, exit_, np.inf)


class Die(Shape):
    """The lecture's die: ``size`` (2), ``bevel`` (0.16, 0 = sharp), ``pip_radius`` (0.17),
    ``subdivisions`` (4), ``pip_material``, optional ``face_materials`` (faces 1..6)."""

    name = "die"
    parameters = {"size": number(0.0, lo_open=True), "bevel": number(0.0),
                  "pip_radius": number(0.0, lo_open=True),
                  "subdivisions": integer(1, MAX_SUBDIVISIONS),
                  "pip_material": instance_of(Material, read_material),
                  "face_materials": _six_materials}
    defaults = {"size": 2.0, "bevel": 0.16, "pip_radius": 0.17, "subdivisions": 4,
                "pip_material": DEFAULT_PIP_MATERIAL}
    analytic = True
    convex = True

    def check(self, params: dict[str, Any], path: str, context: Context) -> None:
        size, bevel = params["size"], params["bevel"]
        if bevel >= size / 2.0:
            raise SceneError(context.source, join(path, "bevel"),
                             f"must be below size/2 = {size / 2:g}, got {bevel:g}")
        limit = max_pip_radius(size, bevel)
        if params["pip_radius"] >= limit:
            raise SceneError(context.source, join(path, "pip_radius"),
                             f"must be below (size/2 - bevel)/3 = {limit:g} so pips fit, "
                             f"got {params['pip_radius']:g}")

    def materials(self, obj: SceneObject) -> list[Material]:
        """The body (or the six face materials, faces 1..6), then the pips."""
        p = obj.params
        body = list(p["face_materials"]) if "face_materials" in p else [obj.material]
        return [*body, p["pip_material"]]

    def triangle_count(self, params: dict[str, Any]) -> int:
        """Per face: the grid's quads (3n flat cells a side, n more in each bevel band) less
        the pip cells' n^2 quads each, plus each pip cell's fan and rings of 4n triangles."""
        n = params["subdivisions"]
        per_axis = 5 * n if params["bevel"] > 0 else 3 * n
        ring_steps = disc_steps = max(1, n // 2)
        per_pip_cell = 4 * n * (1 + 2 * (disc_steps - 1 + ring_steps))
        pips = 21
        return 6 * 2 * per_axis**2 + pips * (per_pip_cell - 2 * n * n)

    def tessellate(self, obj: SceneObject, source: str, path: str) -> Mesh:
        p = obj.params
        raw, faces, numbers, pips = die_triangles(p["size"], p["bevel"], p["pip_radius"],
                                                  p["subdivisions"])
        ids = np.where(pips, 6, numbers - 1) if "face_materials" in p else pips.astype(np.int64)
        if p["bevel"] > 0.0:
            # one smooth surface: shared seams, normals averaged across faces and bevels
            positions, normals, faces = weld(raw, faces, ids, tolerance=p["size"] * 1e-9)
        else:
            # sharp edges: each face keeps its own vertices, so its own normals
            positions, normals, faces = _weld_per_face(raw, faces, ids, numbers, p["size"])
        return Mesh.of_object(positions, normals, faces, ids, self.materials(obj), obj)

    def fine_params(self, params: dict[str, Any]) -> dict[str, Any]:
        return {**params, "subdivisions": max(params["subdivisions"], SUBDIVISIONS_FOR_PEERS)}

    def primitive(self, params: dict[str, Any]) -> tuple[str, dict[str, float]]:
        size, bevel = params["size"], params["bevel"]
        if bevel == 0.0:
            return "box", {"half": size / 2.0}
        return "rounded_box", {"half": flat_half_width(size, bevel), "radius": bevel}

    def material_regions(self, obj: SceneObject) -> list[tuple[int, dict[str, Any]]] | None:
        """The pips, as discs on the flat faces (the body is the first material); a die with
        six face materials has no such layout."""
        p = obj.params
        if "face_materials" in p:
            return None
        regions: list[tuple[int, dict[str, Any]]] = []
        for count, (normal, u, v) in FACE_FRAMES.items():
            n, du, dv = (np.array(x, dtype=np.float64) for x in (normal, u, v))
            for cu, cv in pip_centres(count, p["size"], p["bevel"]):
                centre = (p["size"] / 2.0) * n + cu * du + cv * dv
                regions.append((1, {"disc": tuple(centre), "normal": tuple(n),
                                    "radius": p["pip_radius"]}))
        return regions

    def intersect(self, params: dict[str, Any], o: np.ndarray, d: np.ndarray) -> Rays:
        size, bevel = params["size"], params["bevel"]
        if bevel == 0.0:
            return intersect_box(o, d, size / 2.0)
        return intersect_rounded_box(o, d, flat_half_width(size, bevel), bevel)

    def normal(self, params: dict[str, Any], p: np.ndarray) -> np.ndarray:
        if params["bevel"] == 0.0:
            return box_normal(p)
        h = flat_half_width(params["size"], params["bevel"])
        return normalize(p - np.clip(p, -h, h))

    def material_index(self, obj: SceneObject, p: np.ndarray, n: np.ndarray) -> np.ndarray:
        """The face is the one the normal points to most (as in the tessellation, where each
        face owns the bevel up to 45 degrees); a point within ``pip_radius`` of one of that
        face's pip centres is a pip."""
        q = obj.params
        axis = np.argmax(np.abs(n), axis=1)
        sign = np.sign(n[np.arange(len(n)), axis])
        face_number = np.zeros(len(p), dtype=np.int64)
        is_pip = np.zeros(len(p), dtype=bool)
        for count, (normal, u, v) in FACE_FRAMES.items():
            normal_axis = np.array(normal)
            on_face = (axis == np.argmax(np.abs(normal_axis))) & (sign == normal_axis.sum())
            face_number[on_face] = count
            uv = np.stack([dot(p[on_face], np.array(u, float)), dot(p[on_face], np.array(v, float))],
                          axis=1)
            centres = pip_centres(count, q["size"], q["bevel"])
            distance = np.linalg.norm(uv[:, None, :] - centres[None], axis=2).min(axis=1)
            is_pip[np.flatnonzero(on_face)] = distance < q["pip_radius"]
        pip_id = len(self.materials(obj)) - 1
        if "face_materials" in q:
            return np.where(is_pip, pip_id, face_number - 1)
        return np.where(is_pip, pip_id, 0)
