"""Triangle meshes: the record :func:`refshade.tessellate` returns, and vertex normals."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from .lighting import normalize
from .material import ColorMaterial, Material

if TYPE_CHECKING:
    from ._object import SceneObject


@dataclass
class Mesh:
    """One object's triangles in world coordinates.

    Attributes
    ----------
    positions : (V, 3) float
    normals : (V, 3) float
        Unit vertex normals as used by Gouraud and Phong shading (zero where the
        adjacent polygon normals cancel).
    faces : (F, 3) int
        Counter-clockwise seen from the front, in drawing order.
    material_ids : (F,) int
        Index into ``materials`` (front) and ``back_materials`` per face.
    materials, back_materials : list of Material
    colors : (V, 4) float or None
        Per-vertex RGBA, used when ``color_material`` is set (GL_COLOR_MATERIAL).
    """

    positions: np.ndarray
    normals: np.ndarray
    faces: np.ndarray
    material_ids: np.ndarray
    materials: list[Material]
    back_materials: list[Material] = field(default_factory=list)
    colors: np.ndarray | None = None
    color_material: ColorMaterial | None = None
    name: str = ""

    def __post_init__(self) -> None:
        if not self.back_materials:
            self.back_materials = [Material()] * len(self.materials)

    @classmethod
    def of_object(cls, positions: np.ndarray, normals: np.ndarray, faces: np.ndarray,
                  material_ids: np.ndarray, materials: list[Material], obj: SceneObject,
                  colors: np.ndarray | None = None) -> Mesh:
        """A mesh carrying ``obj``'s back material, colour material and name."""
        return cls(positions=positions, normals=normals, faces=faces, material_ids=material_ids,
                   materials=materials, back_materials=[obj.back_material] * len(materials),
                   colors=colors, color_material=obj.color_material, name=obj.name)

    @classmethod
    def single(cls, positions: np.ndarray, normals: np.ndarray, faces: np.ndarray,
               obj: SceneObject, colors: np.ndarray | None = None) -> Mesh:
        """A mesh of one material, ``obj.material``."""
        return cls.of_object(positions, normals, faces, np.zeros(len(faces), dtype=np.int64),
                             [obj.material], obj, colors)


def corner_angles(positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Interior angle of each triangle at each of its corners, (F, 3), in radians.

    ``atan2(|a x b|, a . b)`` stays accurate for slivers where ``acos`` would not.
    """
    p = positions[faces]
    angles = np.empty(faces.shape, dtype=np.float64)
    for k in range(3):
        a = p[:, (k + 1) % 3] - p[:, k]
        b = p[:, (k + 2) % 3] - p[:, k]
        angles[:, k] = np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), np.sum(a * b, axis=-1))
    return angles


def vertex_normals(positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Vertex normals as the average of the adjacent polygons' normals.

    The lecture (Gouraud shading, step 1) averages the normals of the polygons
    meeting at a vertex. Each triangle's unit normal is weighted by its angle at
    the vertex, so that a quad split into two triangles counts once, whatever
    its diagonal; degenerate triangles contribute nothing. A vertex whose
    normals cancel gets the zero vector (lit by ambient and emission only).

    Parameters
    ----------
    positions : (V, 3) float
    faces : (F, 3) int

    Returns
    -------
    (V, 3) float, unit or zero.
    """
    p = positions[faces]
    unit_face = normalize(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]))
    weights = corner_angles(positions, faces)
    n = np.zeros((len(positions), 3))
    corners = faces.ravel()
    contributions = (unit_face[:, None, :] * weights[:, :, None]).reshape(-1, 3)
    for axis in range(3):
        n[:, axis] = np.bincount(corners, contributions[:, axis], minlength=len(positions))
    # a sum whose length is a rounding residue of cancelling normals is no direction
    scale = np.bincount(corners, weights.ravel(), minlength=len(positions))
    length = np.linalg.norm(n, axis=-1)
    n[length <= 1e-9 * np.maximum(scale, 1e-300)] = 0.0
    return normalize(n)


def weld(positions: np.ndarray, faces: np.ndarray, material_ids: np.ndarray,
         tolerance: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Merge coincident vertices, average normals over the merged surface, split by material.

    Vertices closer than ``tolerance`` (on a grid of that size) become one for
    the normal average, so a smooth surface built from patches is smooth across
    the seams; afterwards each vertex is duplicated once per material touching
    it, because OpenGL lights a vertex with the material of the primitive that
    carries it (Gouraud needs one colour per vertex and material).

    Returns
    -------
    positions (V', 3), normals (V', 3), faces (F, 3)
    """
    keys = np.round(positions / tolerance).astype(np.int64)
    _, first, geometric = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    geometric = geometric.ravel()
    welded_positions = positions[first]
    welded_faces = geometric[faces]
    normals = vertex_normals(welded_positions, welded_faces)
    corner_material = np.broadcast_to(material_ids[:, None], faces.shape)
    pair = welded_faces.astype(np.int64) * (int(material_ids.max(initial=0)) + 1) + corner_material
    unique_pairs, final = np.unique(pair.ravel(), return_inverse=True)
    vertex = unique_pairs // (int(material_ids.max(initial=0)) + 1)
    return welded_positions[vertex], normals[vertex], final.reshape(faces.shape)


NORMAL_MODES = ("file", "smooth", "flat")
"""A mesh object's ``normals`` when given as a word: ``file`` (the file's normals and
smoothing groups, or the inline ``normals``; the averaged ones where none), ``smooth``
(averaged across every shared position, but for creases), ``flat`` (each face its own)."""


def flat_normals(positions: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, ...]:
    """A vertex per face corner with the face's own unit normal (the lecture's constant
    normal per polygon): positions, faces, normals and each new vertex's old index."""
    source = faces.ravel()
    p = positions[faces]
    unit_face = normalize(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]))
    return (p.reshape(-1, 3), np.arange(len(source), dtype=np.int64).reshape(-1, 3),
            np.repeat(unit_face, 3, axis=0), source)


_LEAF = 8
"""Normals a leaf of :func:`_sums_within_angle`'s trees holds: below this, pair by pair
costs less than opening boxes."""
_FRONTIER = 1 << 15
"""(entry, node) pairs :func:`_sums_within_angle` works on at once: with a leaf's pairs
about 8 MiB of arrays, whatever the mesh."""
_MARGIN = 1e-12
"""How far a box's bound on the cosine must clear the limit before the box is taken or left
whole: far above the rounding of a three-term dot product of unit vectors (about 1e-16),
so a box is decided only where each of its normals would be decided alike."""


def _sums_within_angle(group: np.ndarray, normal: np.ndarray, value: np.ndarray,
                       weight: np.ndarray, limit: float) -> tuple[np.ndarray, np.ndarray]:
    """For each entry ``a``, the sums of ``value[b]`` and ``weight[b]`` over the entries
    ``b`` of its ``group`` with ``normal[a] . normal[b] >= limit`` (unit normals), in time
    near-linear in the entries whatever a group's size.

    A k-d tree over each group's normals, each node keeping its sums and bounding box. A
    box wholly on one side of the plane ``normal[a] . x = limit`` is taken or left whole;
    only boxes the plane cuts are opened, down to leaves compared pair by pair with the
    naive rule's own test, so the same entries are summed (only the order of the additions
    differs). Around a cone's apex, whose normals lie on a circle, a query opens O(log n)
    boxes; the trees are built and searched level by level, every group at once."""
    m = len(group)
    summed, scaled = np.zeros((m, 3)), np.zeros(m)
    if not m:
        return summed, scaled
    order = np.argsort(group, kind="stable")
    in_order = group[order]
    lo = np.flatnonzero(np.r_[True, in_order[1:] != in_order[:-1]])
    hi = np.r_[lo[1:], m]
    root_of = np.empty(m, dtype=np.int64)
    root_of[order] = np.repeat(np.arange(len(lo)), hi - lo)
    levels: list[tuple[np.ndarray, ...]] = []
    first_id = 0
    while len(lo):
        bounds = np.stack([lo, hi], axis=1).ravel()
        padded = np.concatenate([normal[order], np.zeros((1, 3))])     # hi may be m
        box_min = np.minimum.reduceat(padded, bounds)[::2]
        box_max = np.maximum.reduceat(padded, bounds)[::2]
        node_value = np.add.reduceat(np.concatenate([value[order], np.zeros((1, 3))]), bounds)[::2]
        node_weight = np.add.reduceat(np.r_[weight[order], 0.0], bounds)[::2]
        split = hi - lo > _LEAF
        child = np.full(len(lo), -1, dtype=np.int64)
        child[split] = first_id + len(lo) + 2 * np.arange(int(split.sum()))
        levels.append((lo, hi, box_min, box_max, node_value, node_weight, child))
        first_id += len(lo)
        if not split.any():
            break
        # each split node's range sorted along its box's widest axis and cut in the middle;
        # everything else keeps its place (stable sort, coordinate 0 within other segments)
        s_lo, s_hi = lo[split], hi[split]
        sizes = s_hi - s_lo
        axis = np.argmax(box_max[split] - box_min[split], axis=1)
        position = np.repeat(s_lo - np.r_[0, np.cumsum(sizes)[:-1]], sizes) + np.arange(sizes.sum())
        coordinate = np.zeros(m)
        coordinate[position] = normal[order[position], np.repeat(axis, sizes)]
        cut = np.zeros(m + 1, dtype=np.int64)
        cut[s_lo] = 1
        cut[s_hi] = 1
        segment = np.cumsum(cut[:m])
        order = order[np.lexsort((coordinate, segment))]
        mid = s_lo + sizes // 2
        lo, hi = np.stack([s_lo, mid], axis=1).ravel(), np.stack([mid, s_hi], axis=1).ravel()
    n_lo, n_hi, n_min, n_max, n_value, n_weight, n_child = (np.concatenate(column)
                                                             for column in zip(*levels))

    def add(to: np.ndarray, values: np.ndarray, weights: np.ndarray) -> None:
        for axis in range(3):
            summed[:, axis] += np.bincount(to, values[:, axis], minlength=m)
        scaled[:] += np.bincount(to, weights, minlength=m)

    # the search's frontier of (entry, node) pairs, worked through in pieces of at most
    # _FRONTIER pairs, depth first, so that memory stays bounded however many boxes a
    # plane cuts
    pending = [(np.arange(m), root_of)]
    while pending:
        query, node = pending.pop()
        if len(query) > _FRONTIER:
            half = len(query) // 2
            pending += [(query[half:], node[half:]), (query[:half], node[:half])]
            continue
        facing = normal[query]
        low_end, high_end = facing * n_min[node], facing * n_max[node]
        least = np.minimum(low_end, high_end).sum(axis=1)
        most = np.maximum(low_end, high_end).sum(axis=1)
        whole = least >= limit + _MARGIN
        add(query[whole], n_value[node[whole]], n_weight[node[whole]])
        cut_by_plane = ~whole & (most >= limit - _MARGIN)
        query, node = query[cut_by_plane], node[cut_by_plane]
        leaf = n_child[node] < 0
        at_leaf, leaf_node = query[leaf], node[leaf]
        sizes = n_hi[leaf_node] - n_lo[leaf_node]
        a = np.repeat(at_leaf, sizes)
        b = order[np.repeat(n_lo[leaf_node] - np.r_[0, np.cumsum(sizes)[:-1]], sizes)
                  + np.arange(sizes.sum())]
        near = np.einsum("ij,ij->i", normal[a], normal[b]) >= limit
        add(a[near], value[b[near]], weight[b[near]])
        inner, inner_node = query[~leaf], n_child[node[~leaf]]
        if len(inner):
            pending.append((np.r_[inner, inner], np.r_[inner_node, inner_node + 1]))
    return summed, scaled


def smooth_normals(positions: np.ndarray, faces: np.ndarray,
                   crease_angle: float = 180.0) -> tuple[np.ndarray, ...]:
    """Normals averaged over the faces around each position (vertices at the same
    coordinates count as one, whatever their indices), weighted by the face's angle at the
    corner as :func:`vertex_normals` weights them, leaving out the faces whose normal is
    more than ``crease_angle`` degrees from the corner's own face: an edge sharper than
    that stays a crease. Returns positions, faces, normals (one vertex per position and
    normal) and each new vertex's old index (for its colour)."""
    merged, pid = np.unique(positions, axis=0, return_inverse=True)
    pid = pid.ravel()
    first = np.zeros(len(merged), dtype=np.int64)
    first[pid[::-1]] = np.arange(len(pid))[::-1]          # a vertex of the file at each position
    faces_m = pid[faces]
    p = merged[faces_m]
    unit_face = normalize(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]))
    weights = corner_angles(merged, faces_m).ravel()
    corners = faces_m.ravel()
    face_of = np.repeat(np.arange(len(faces)), 3)
    contribution = unit_face[face_of] * weights[:, None]
    if crease_angle >= 180.0:
        at_position = np.zeros((len(merged), 3))
        np.add.at(at_position, corners, contribution)
        total = at_position[corners]
        scale = np.bincount(corners, weights, minlength=len(merged))[corners]
    else:
        # the corners of one position whose faces share a normal (a flat fan, a planar
        # patch) give and take alike: they are compared once, as one (exact, and linear
        # for a fan of coplanar faces whatever its valence)
        key = np.concatenate([corners[:, None].astype(np.float64), unit_face[face_of]], axis=1)
        distinct_key, alike = np.unique(key, axis=0, return_inverse=True)
        alike = alike.ravel()
        at = distinct_key[:, 0].astype(np.int64)
        normal_of = distinct_key[:, 1:]
        given = np.zeros((len(distinct_key), 3))
        np.add.at(given, alike, contribution)
        weight_of = np.bincount(alike, weights, minlength=len(distinct_key))
        summed, scaled = _sums_within_angle(at, normal_of, given, weight_of,
                                            float(np.cos(np.radians(crease_angle))))
        total, scale = summed[alike], scaled[alike]
    length = np.linalg.norm(total, axis=-1)
    total[length <= 1e-9 * np.maximum(scale, 1e-300)] = 0.0    # cancelling normals: none
    normals = normalize(total)
    key = np.concatenate([corners[:, None].astype(np.float64), normals], axis=1)
    unique, vertex = np.unique(key, axis=0, return_inverse=True)
    vertex_pid = unique[:, 0].astype(np.int64)
    return (merged[vertex_pid], vertex.reshape(-1, 3).astype(np.int64), unique[:, 1:],
            faces.ravel()[np.unique(vertex.ravel(), return_index=True)[1]])
