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

import numpy as np

from .cube import grid_quads

DEFAULTS = {"size": 2.0, "bevel": 0.16, "pip_radius": 0.17, "subdivisions": 4}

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


def _pip_cell(u0: float, v0: float, u1: float, v1: float, centre, radius: float,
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


def die_triangles(size: float, bevel: float, pip_radius: float, subdivisions: int):
    """All six faces: positions (V, 3), faces (F, 3), face number 1..6 (F,), pip flags (F,).

    Vertices are not yet shared between faces (see :func:`refshade._mesh.weld`).
    """
    positions, faces, numbers, pips = [], [], [], []
    offset = 0
    for count, (normal, du, dv) in FACE_FRAMES.items():
        normal, du, dv = (np.array(x, dtype=np.float64) for x in (normal, du, dv))
        uv, f, pip = die_face_triangles(count, size, bevel, pip_radius, subdivisions)
        p = (size / 2.0) * normal + uv[:, :1] * du + uv[:, 1:] * dv
        positions.append(round_box(p, size, bevel)[0])
        faces.append(f + offset)
        numbers.append(np.full(len(f), count))
        pips.append(pip)
        offset += len(p)
    return (np.concatenate(positions), np.concatenate(faces), np.concatenate(numbers),
            np.concatenate(pips))
