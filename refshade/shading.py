"""The lecture's shading methods for polygon meshes, on rasterised fragments.

* :func:`flat_shading`: constant shading, method 1 (one intensity per polygon
  from its own normal), or OpenGL's GL_FLAT (the colour lit at the triangle's
  last vertex, OpenGL 2.1 section 2.14.7).
* :func:`gouraud_shading`: method 2 (vertex normals, vertex intensities,
  clamped per vertex and interpolated, OpenGL 2.1 sections 2.14.1 and 3.5.1).
* :func:`phong_shading`: method 3 (vertex normals interpolated, the
  equation per pixel).

Each takes a :class:`ShadingInput` (the scene's triangles in eye space and its
materials) and the :class:`~refshade.raster.Fragments` to colour, and returns
one RGB colour per fragment.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from .colorindex import color_index
from .engines.records import Flaw, Fragments
from .lighting import EyeLight, SurfaceMaterial, normalize, shade

if TYPE_CHECKING:
    from .material import Material

Select = slice | np.ndarray
"""Which fragments or points: all (``slice(None)``) or a boolean mask."""

COLOR_MODES = {"emission": ("emission",), "ambient": ("ambient",), "diffuse": ("diffuse",),
               "specular": ("specular",), "ambient_and_diffuse": ("ambient", "diffuse")}


@dataclass
class MaterialTable:
    """Materials as arrays: ``ambient``, ``diffuse``, ``specular``, ``emission`` (M, 3),
    ``shininess`` (M,)."""

    ambient: np.ndarray
    diffuse: np.ndarray
    specular: np.ndarray
    emission: np.ndarray
    shininess: np.ndarray
    color_indexes: np.ndarray

    @classmethod
    def of(cls, materials: Sequence[Material]) -> MaterialTable:
        def rgb(name: str) -> np.ndarray:
            return np.array([getattr(m, name)[:3] for m in materials], dtype=np.float64).reshape(-1, 3)

        return cls(rgb("ambient"), rgb("diffuse"), rgb("specular"), rgb("emission"),
                   np.array([m.shininess for m in materials], dtype=np.float64),
                   np.array([m.color_indexes for m in materials], dtype=np.float64).reshape(-1, 3))

    def at(self, index: np.ndarray, colors: np.ndarray | None = None,
           color_slots: np.ndarray | None = None) -> SurfaceMaterial:
        """Materials ``index`` (...), with GL_COLOR_MATERIAL applied where ``color_slots`` says.

        ``color_slots`` (..., 4) bool marks, per point, which of ambient, diffuse,
        specular, emission track the current colour ``colors`` (..., 3).
        """
        fields = {k: getattr(self, k)[index] for k in ("ambient", "diffuse", "specular", "emission")}
        if colors is not None and color_slots is not None:
            for slot, name in enumerate(("ambient", "diffuse", "specular", "emission")):
                mask = color_slots[..., slot]
                if np.any(mask):
                    fields[name] = np.where(mask[..., None], colors, fields[name])
        return SurfaceMaterial(shininess=self.shininess[index], color_indexes=self.color_indexes[index],
                               **fields)


@dataclass
class ShadingInput:
    """Everything the shading methods need, in eye space, for all objects together.

    Attributes
    ----------
    positions, normals : (V, 3) eye-space vertices and unit vertex normals
    faces : (F, 3) int
    material_ids : (F,) int, into ``front`` and ``back``
    vertex_material : (V,) int, the material of the faces using each vertex
    colors : (V, 3) or None, per-vertex colours (GL_COLOR_MATERIAL)
    color_front, color_back : (V, 4) bool or None, slots following the colour per side
    lights, global_ambient, local_viewer, two_side, specular_model : the light set-up
    specular_gate : the highlight's gate ``n . l > specular_gate`` (0: OpenGL's; the
        conformance envelope shades both ends of OpenGL's precision, a choice of the pass)
    """

    positions: np.ndarray
    normals: np.ndarray
    faces: np.ndarray
    material_ids: np.ndarray
    vertex_material: np.ndarray
    front: MaterialTable
    back: MaterialTable
    lights: list[EyeLight]
    global_ambient: np.ndarray
    local_viewer: bool = False
    two_side: bool = False
    specular_model: str = "blinn"
    colors: np.ndarray | None = None
    color_front: np.ndarray | None = None
    color_back: np.ndarray | None = None
    color_index: bool = False
    specular_gate: float = 0.0

    @functools.cached_property
    def vertex_attributes(self) -> np.ndarray:
        """(V, 6) positions and normals side by side, for one gather per interpolation."""
        return np.concatenate([self.positions, self.normals], axis=1)

    def light(self, p: np.ndarray, n: np.ndarray, material: SurfaceMaterial,
              flaws: int = 0) -> np.ndarray:
        """RGB colours, or under colour-index lighting the index in all three channels (so
        that every shading method interpolates it as it does a colour); ``flaws`` the
        :class:`~refshade.engines.records.Flaw` switches of :func:`refshade.lighting.shade`."""
        if self.color_index:
            assert material.color_indexes is not None
            index = color_index(p, n, material.color_indexes, material.shininess, self.lights,
                                local_viewer=self.local_viewer, specular_model=self.specular_model)
            return np.repeat(index[..., None], 3, axis=-1)
        return shade(p, n, material, self.lights, self.global_ambient,
                     local_viewer=self.local_viewer, specular_model=self.specular_model,
                     flaws=flaws, gate=self.specular_gate)

    def in_precision(self, dtype: type) -> ShadingInput:
        """Every quantity lighting reads (vertices, materials, lights) cast to ``dtype``:
        with float32 the shading computes as a GPU's fragment and vertex stages do (NumPy 2
        keeps float32 arrays float32 against Python scalars, NEP 50)."""
        if dtype == np.float64:
            return self

        def cast(value: Any) -> Any:
            return value if value is None or value.dtype == bool else value.astype(dtype)

        def table(t: MaterialTable) -> MaterialTable:
            return MaterialTable(*(cast(getattr(t, f.name)) for f in dataclasses.fields(t)))

        lights = [dataclasses.replace(light, **{name: cast(getattr(light, name)) for name in
                                                ("position", "ambient", "diffuse", "specular",
                                                 "spot_direction")}) for light in self.lights]
        return dataclasses.replace(
            self, positions=cast(self.positions), normals=cast(self.normals), front=table(self.front),
            back=table(self.back), lights=lights, global_ambient=cast(self.global_ambient),
            colors=cast(self.colors))

    def sides(self, front_facing: np.ndarray) -> np.ndarray:
        """Which fragments use the back material (two-sided lighting and a back face)."""
        return ~front_facing if self.two_side else np.zeros_like(front_facing)


Evaluate = Callable[[Select, "MaterialTable", "np.ndarray | None", float, int], np.ndarray]
"""``evaluate(select, table, color_slots, normal_sign, flaws)``: colours of the selected
fragments."""


def side_flaws(flaws: int, back: bool) -> int:
    """The :class:`~refshade.engines.records.Flaw` switches of one side: ``TWO_SIDE_ABS`` is a
    mistake of two-sided back faces only."""
    return flaws if back else flaws & ~Flaw.TWO_SIDE_ABS


def _side_table(data: ShadingInput, back: bool,
                flaws: int) -> tuple[MaterialTable, np.ndarray | None]:
    """The material table and colour slots of a side (the front one for a back face lit
    under ``TWO_SIDE_ABS``, which ignores the back material)."""
    if back and not flaws & Flaw.TWO_SIDE_ABS:
        return data.back, data.color_back
    return data.front, data.color_front


def _two_sided(data: ShadingInput, use_back: np.ndarray, evaluate: Evaluate,
               flaws: int = 0) -> np.ndarray:
    """Run ``evaluate(select, table, slots, sign, flaws)`` for the front and back subsets,
    merge."""
    if not np.any(use_back):
        return evaluate(slice(None), data.front, data.color_front, 1.0, side_flaws(flaws, False))
    out = np.empty(use_back.shape + (3,))
    front = ~use_back
    if np.any(front):
        out[front] = evaluate(front, data.front, data.color_front, 1.0, side_flaws(flaws, False))
    out[use_back] = evaluate(use_back, *_side_table(data, True, flaws), -1.0, flaws)
    return out


def weighted_sum(weights: np.ndarray, table: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """``w_0 v_0 + w_1 v_1 + w_2 v_2`` per fragment, ``v_j = table[corners[:, j]]``
    (``weights``, ``corners`` (K, 3), ``table`` (V, C)), summed left to right on every
    machine (see :func:`refshade.lighting.dot`); a corner's rows are gathered one corner at a
    time (contiguous, a third of the memory of gathering all three at once)."""
    weights = weights.astype(table.dtype, copy=False)       # float32 shading interpolates in float32
    total = weights[:, 0, None] * table[corners[:, 0]]
    for j in (1, 2):
        total += weights[:, j, None] * table[corners[:, j]]
    return total


def distinct(indices: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray]:
    """The distinct values of ``indices`` (in 0..count-1), sorted, and each index's position
    among them: ``np.unique(..., return_inverse=True)`` by a mask instead of a sort."""
    touched = np.zeros(count, dtype=bool)
    touched[indices] = True
    used = np.flatnonzero(touched)
    position = np.empty(count, dtype=np.int64)
    position[used] = np.arange(len(used))
    return used, position[indices]


def vertex_colors(data: ShadingInput, vertices: np.ndarray, back: bool,
                  flaws: int = 0) -> np.ndarray:
    """Lit, clamped colours of ``vertices`` with the front (or back, normal reversed) material;
    ``flaws`` as :func:`refshade.lighting.shade`'s."""
    flaws = side_flaws(flaws, back)
    table, slots = _side_table(data, back, flaws)
    colors = None if data.colors is None else data.colors[vertices]
    material = table.at(data.vertex_material[vertices], colors,
                        None if slots is None else slots[vertices])
    n = -data.normals[vertices] if back else data.normals[vertices]
    return data.light(data.positions[vertices], n, material, flaws)


def lit_vertices(data: ShadingInput, corners: np.ndarray, back: bool,
                 flaws: int = 0) -> np.ndarray:
    """(V, 3): the lit, clamped colour of every vertex among ``corners`` (zero elsewhere),
    with the front or the back material (:func:`vertex_colors`)."""
    used, _ = distinct(corners, len(data.positions))
    lit = np.zeros((len(data.positions), 3), dtype=data.positions.dtype)
    lit[used] = vertex_colors(data, used, back=back, flaws=flaws)
    return lit


def face_colors(data: ShadingInput, faces: np.ndarray, back: bool, mode: str,
                flaws: int = 0) -> np.ndarray:
    """Constant shading's colour of each of the (distinct) ``faces``: lit at the centroid
    with the polygon's normal (``"polygon"``) or at the last vertex (``"provoking"``); see
    :func:`flat_shading`."""
    corners = data.faces[faces]
    if mode == "provoking":
        return vertex_colors(data, corners[:, 2], back=back, flaws=flaws)
    flaws = side_flaws(flaws, back)
    table, slots = _side_table(data, back, flaws)
    p = data.positions[corners]
    n = (-1.0 if back else 1.0) * normalize(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]))
    colors = None if data.colors is None else data.colors[corners].mean(axis=1)
    face_slots = None if slots is None else slots[corners[:, 0]]
    material = table.at(data.material_ids[faces], colors, face_slots)
    return data.light(p.mean(axis=1), n, material, flaws)


def gouraud_shading(data: ShadingInput, fragments: Fragments, flaws: int = 0) -> np.ndarray:
    """Method 2: light the vertices, clamp, interpolate the colours perspective-correctly.

    The lecture's Gouraud steps 1-4; OpenGL 2.1 section 2.14.1 (lighting per
    vertex), 2.14.8 (clamping per vertex) and 3.5.1 (eq. 3.8, interpolation).
    Under two-sided lighting the vertices of back faces are lit with the back
    material and the reversed normal (2.14.1).
    """
    use_back = data.sides(fragments.front)
    corners = data.faces[fragments.face]

    def evaluate(select: Select, table: MaterialTable, slots: np.ndarray | None,
                 sign: float, flaws: int) -> np.ndarray:
        lit = lit_vertices(data, corners[select], back=sign < 0, flaws=flaws)
        # weights sum to 1 up to rounding: clamp again so that the image stays in [0, 1]
        clamp = not data.color_index
        blended = weighted_sum(fragments.weights[select], lit, corners[select])
        return np.clip(blended, 0.0, 1.0) if clamp else blended

    return _two_sided(data, use_back, evaluate, flaws)


def flat_shading(data: ShadingInput, fragments: Fragments, mode: str = "polygon",
                 flaws: int = 0) -> np.ndarray:
    """Method 1, constant shading: one colour per triangle.

    ``mode = "polygon"``: the lecture's constant shading, the equation at the
    polygon's centroid with the polygon's own normal (right-hand rule on its
    counter-clockwise winding). ``mode = "provoking"``: OpenGL's GL_FLAT
    (section 2.14.7): the colour lit at the triangle's last vertex with that
    vertex's normal, as Gouraud would light it.
    """
    use_back = data.sides(fragments.front)

    def evaluate(select: Select, table: MaterialTable, slots: np.ndarray | None,
                 sign: float, flaws: int) -> np.ndarray:
        faces, inverse = distinct(fragments.face[select], len(data.faces))
        return face_colors(data, faces, sign < 0, mode, flaws)[inverse.ravel()]

    return _two_sided(data, use_back, evaluate, flaws)


def interpolate(data: ShadingInput, fragments: Fragments, select: Select = slice(None),
                renormalise: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Eye-space position and unit normal at fragments, interpolated perspective-correctly
    from the triangle's vertices (OpenGL 2.1, 3.5.1, eq. 3.8), the normal renormalised
    (unless ``renormalise`` is false: the diagnosis's ``NORMAL_NOT_RENORMALISED``)."""
    w = fragments.weights[select]
    c = data.faces[fragments.face[select]]
    # one gather of positions and normals side by side, one weighted sum
    both = weighted_sum(w, data.vertex_attributes, c)
    return both[:, :3], normalize(both[:, 3:]) if renormalise else both[:, 3:]


def phong_shading(data: ShadingInput, fragments: Fragments, flaws: int = 0) -> np.ndarray:
    """Method 3: interpolate position and normal, normalise, evaluate the equation per pixel.

    The lecture's Phong shading steps 1-4; the normal and eye-space position
    are interpolated perspective-correctly (OpenGL 2.1, 3.5.1, eq. 3.8), the
    normal renormalised, then :func:`refshade.lighting.shade` runs per pixel.
    ``flaws``: the diagnosis's :class:`~refshade.engines.records.Flaw` switches.
    """
    renormalise = not flaws & Flaw.NORMAL_NOT_RENORMALISED
    use_back = data.sides(fragments.front)
    corners = data.faces[fragments.face]

    def evaluate(select: Select, table: MaterialTable, slots: np.ndarray | None,
                 sign: float, flaws: int) -> np.ndarray:
        p, n = interpolate(data, fragments, select, renormalise)
        n = sign * n
        c = corners[select]
        colors = None if data.colors is None else weighted_sum(fragments.weights[select],
                                                               data.colors, c)
        fragment_slots = None if slots is None else slots[c[:, 0]]
        material = table.at(data.material_ids[fragments.face[select]], colors, fragment_slots)
        return data.light(p, n, material, flaws)

    return _two_sided(data, use_back, evaluate, flaws)


def exact_shading(data: ShadingInput, front_facing: np.ndarray, flaws: int = 0) -> np.ndarray:
    """Method 0: the equation at exact surface points (``data.positions``, ``data.normals``
    hold one point per sample, ``data.material_ids`` its material).

    Back-facing hits under two-sided lighting take the back material and the
    reversed normal, as the other methods do; ``flaws`` as :func:`phong_shading`'s.
    """
    use_back = data.sides(front_facing)

    def evaluate(select: Select, table: MaterialTable, slots: np.ndarray | None,
                 sign: float, flaws: int) -> np.ndarray:
        material = table.at(data.material_ids[select])
        return data.light(data.positions[select], sign * data.normals[select], material, flaws)

    return _two_sided(data, use_back, evaluate, flaws)
