"""The compiled engine (numba): the NumPy pipeline's loops over pixels, compiled and run
in parallel over tiles of rows.

The NumPy pipeline (:mod:`refshade._raster`, :mod:`refshade.shading`) is the oracle; this
module computes the same quantities in the same order of floating-point operations,
so the two agree to the last bit on coverage, depth and ownership, and to rounding on
colours (``tests/core/test_engines.py``). What stays in NumPy is per triangle or per
vertex (clipping, snapping, edge set-up, vertex lighting): linear in the mesh, not in
the image.

Tiles are bands of whole rows; each pixel belongs to one tile and each tile walks the
triangles in drawing order, so the depth test's "first drawn wins a tie" (GL_LESS)
holds as in one pass, and no two threads touch one pixel.

Kernels are compiled on first use and cached on disk (numba's ``cache=True``, in
``__pycache__`` beside this file or ``NUMBA_CACHE_DIR``); ``./setup.sh`` warms the cache
(:func:`refshade._pipeline.compile_engine`). At run time this module imports only
:mod:`refshade.lighting` (its constants and the light set-up) and :mod:`refshade._heap`, so
it sits below the pipeline.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numba
import numpy as np
from numba import prange

from ._heap import keep_freed_memory
from .lighting import ATTENUATION_FLOOR, normalize, spot_cos_cutoff

if TYPE_CHECKING:
    from ._raster import Fragments, _Setup
    from .lighting import EyeLight
    from .shading import MaterialTable, ShadingInput

TILE_ROWS = 16
"""The fewest rows per tile (:func:`owners` uses four tiles per thread where rows allow)."""

Lights = tuple[np.ndarray, ...]
"""A light set as arrays (see :func:`light_arrays`)."""

keep_freed_memory()        # frames reuse the memory the last one freed (refshade._heap)



@numba.njit(parallel=True, cache=True, nogil=True)
def _owners(a: np.ndarray, b: np.ndarray, c: np.ndarray, box: np.ndarray, planes: np.ndarray,
            width: int, first_row: int, rows: int, tile_rows: int,
            subpixel: int) -> np.ndarray:  # pragma: no cover - compiled
    """The set-up triangle owning each pixel of rows ``first_row .. first_row + rows - 1``
    (-1: none), flat from ``first_row``: :func:`refshade._raster.rasterize`'s row spans and
    depth test, per tile.

    ``a, b, c`` (T, 3) int64 edge functions, ``box`` (4, T) the bounding boxes, ``planes``
    (T, 3) the depth planes ``z = z0 + dz/dx px + dz/dy py``; ``subpixel`` the steps per
    pixel of the snapped coordinates (:data:`refshade._raster.SUBPIXEL`).
    """
    half = subpixel // 2
    owner = np.full(width * rows, -1, dtype=np.int64)
    depth = np.full(width * rows, np.inf)
    tiles = (rows + tile_rows - 1) // tile_rows
    end = first_row + rows
    start, binned = _bins(box, first_row, rows, tile_rows, tiles)
    for tile in prange(tiles):
        top = first_row + tile * tile_rows
        bottom = min(top + tile_rows, end)
        for n in range(start[tile], start[tile + 1]):
            t = binned[n]
            y0 = box[1, t]
            ny = box[3, t]
            x0 = box[0, t]
            nx = box[2, t]
            z0 = planes[t, 0]
            dzdx = planes[t, 1]
            dzdy = planes[t, 2]
            for row in range(max(y0, top), min(y0 + ny, bottom)):
                sy = row * subpixel + half
                lo = x0
                hi = x0 + nx - 1
                for e in range(3):
                    ae = a[t, e]
                    big_b = ae * half + b[t, e] * sy + c[t, e]
                    if ae > 0:
                        lo = max(lo, -(big_b // (ae * subpixel)))
                    elif ae < 0:
                        hi = min(hi, big_b // -(ae * subpixel))
                    elif big_b < 0:
                        hi = lo - 1
                base = (row - first_row) * width
                for px in range(lo, hi + 1):
                    z = z0 + dzdx * (px + 0.5) + dzdy * (row + 0.5)
                    if z < depth[base + px]:
                        depth[base + px] = z
                        owner[base + px] = t
    return owner


@numba.njit(cache=True, nogil=True)
def _bins(box: np.ndarray, first_row: int, rows: int, tile_rows: int,
          tiles: int) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - compiled
    """Per tile of rows, the triangles whose boxes reach it, in drawing order: tile ``k``'s
    are ``binned[start[k]:start[k + 1]]`` (each tile then reads only its own triangles)."""
    count = box.shape[1]
    start = np.zeros(tiles + 1, dtype=np.int64)
    for t in range(count):
        y0, ny = box[1, t] - first_row, box[3, t]
        if ny <= 0 or y0 >= rows or y0 + ny <= 0:
            continue
        for k in range(max(y0, 0) // tile_rows, min(y0 + ny - 1, rows - 1) // tile_rows + 1):
            start[k + 1] += 1
    for k in range(tiles):
        start[k + 1] += start[k]
    fill = start[:-1].copy()
    binned = np.empty(start[tiles], dtype=np.int64)
    for t in range(count):
        y0, ny = box[1, t] - first_row, box[3, t]
        if ny <= 0 or y0 >= rows or y0 + ny <= 0:
            continue
        for k in range(max(y0, 0) // tile_rows, min(y0 + ny - 1, rows - 1) // tile_rows + 1):
            binned[fill[k]] = t
            fill[k] += 1
    return start, binned


def owners(setup: _Setup, planes: np.ndarray, width: int, rows: range,
           subpixel: int) -> np.ndarray:
    """:func:`_owners` for a :class:`refshade._raster._Setup`, rows ``rows``."""
    a, b, c = (np.ascontiguousarray(e, dtype=np.int64) for e in setup.edges)
    box = np.ascontiguousarray(setup.box, dtype=np.int64)
    # enough tiles to balance the threads, few enough that each tile's walk over the
    # triangle list stays short beside its pixels (every tile reads every bounding box)
    tiles = max(1, min(-(-len(rows) // TILE_ROWS), 4 * numba.get_num_threads()))
    return _owners(a, b, c, box, np.ascontiguousarray(planes), width, rows.start, len(rows),
                   -(-len(rows) // tiles), subpixel)


# -- lighting: OpenGL 2.1 section 2.14.1 per point, as refshade.lighting.shade -----------

@numba.njit(cache=True, inline="always")
def _shade_point(p0: float, p1: float, p2: float, n0: float, n1: float, n2: float,
                 table: np.ndarray, row: int, tracked: int, r: float, g: float, b: float,
                 lights: Lights,
                 a_cs: np.ndarray, local_viewer: bool,
                 phong_model: bool) -> tuple[float, float, float]:  # pragma: no cover - compiled
    """:func:`refshade.lighting.shade` at one point, the same terms in the same order:
    ``e_cm + a_cm a_cs + sum_i att_i spot_i (a_cm a_cli + (n (.) l) d_cm d_cli
    + f_i (n (.) h)^s_rm s_cm s_cli)``, clamped to [0, 1].

    ``table[row]`` is a packed material (:func:`packed`), read in place (a row view per
    fragment would cost a reference count on the shared table); ``tracked`` a bit mask of the slots
    (1 ambient, 2 diffuse, 4 specular, 8 emission) that take the colour ``(r, g, b)``
    instead (GL_COLOR_MATERIAL, :meth:`refshade.shading.MaterialTable.at`)."""
    (position, l_directional, l_ambient, l_diffuse, l_specular, spot_direction, spot_exponent,
     spot_cutoff, cos_cutoff, attenuation) = lights
    a0, a1, a2 = (r, g, b) if tracked & 1 else (table[row, 0], table[row, 1], table[row, 2])
    d0, d1, d2 = (r, g, b) if tracked & 2 else (table[row, 3], table[row, 4], table[row, 5])
    s0, s1, s2 = (r, g, b) if tracked & 4 else (table[row, 6], table[row, 7], table[row, 8])
    e0, e1, e2 = (r, g, b) if tracked & 8 else (table[row, 9], table[row, 10], table[row, 11])
    shininess = table[row, 12]
    specular_lit = s0 != 0.0 or s1 != 0.0 or s2 != 0.0
    c0 = e0 + a0 * a_cs[0]
    c1 = e1 + a1 * a_cs[1]
    c2 = e2 + a2 * a_cs[2]
    if local_viewer:
        length = np.sqrt(p0 * p0 + p1 * p1 + p2 * p2)
        length = length if length > 0 else 1.0
        v0, v1, v2 = -p0 / length, -p1 / length, -p2 / length
    else:
        v0, v1, v2 = 0.0, 0.0, 1.0
    for i in range(position.shape[0]):
        positional = position[i, 3] != 0.0
        distance = 0.0
        if positional:
            t0 = position[i, 0] - p0
            t1 = position[i, 1] - p1
            t2 = position[i, 2] - p2
            distance = np.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
            scale = distance if distance > 0 else 1.0
            l0, l1, l2 = t0 / scale, t1 / scale, t2 / scale
        else:
            l0, l1, l2 = l_directional[i, 0], l_directional[i, 1], l_directional[i, 2]
        n_dot_l = n0 * l0 + n1 * l1 + n2 * l2
        cos_theta = max(n_dot_l, 0.0)
        power = 0.0
        # (x + 0 s) is x: a term that cannot light is not computed (no power, no half vector)
        if n_dot_l > 0.0 and specular_lit and (l_specular[i, 0] != 0.0 or l_specular[i, 1] != 0.0
                                               or l_specular[i, 2] != 0.0):
            if phong_model:
                twice = 2.0 * n_dot_l
                cosine = (twice * n0 - l0) * v0 + (twice * n1 - l1) * v1 + (twice * n2 - l2) * v2
            else:
                h0, h1, h2 = l0 + v0, l1 + v1, l2 + v2
                length = np.sqrt(h0 * h0 + h1 * h1 + h2 * h2)
                length = length if length > 0 else 1.0
                cosine = n0 * (h0 / length) + n1 * (h1 / length) + n2 * (h2 / length)
            power = max(cosine, 0.0) ** shininess
        factor = 1.0
        attenuated = False
        if positional and not (attenuation[i, 0] == 1.0 and attenuation[i, 1] == 0.0
                               and attenuation[i, 2] == 0.0):
            k_c, k_l, k_q = attenuation[i, 0], attenuation[i, 1], attenuation[i, 2]
            denominator = (k_c + (k_l * distance if k_l else 0.0)
                           + (k_q * (distance * distance) if k_q else 0.0))
            factor = 1.0 / max(denominator, ATTENUATION_FLOOR)
            attenuated = True
        if spot_cutoff[i] != 180.0:
            cos_spot = -(l0 * spot_direction[i, 0] + l1 * spot_direction[i, 1]
                         + l2 * spot_direction[i, 2])
            cone = max(cos_spot, 0.0) ** spot_exponent[i] if cos_spot >= cos_cutoff[i] else 0.0
            factor = factor * cone if attenuated else cone
        c0 += factor * (a0 * l_ambient[i, 0] + cos_theta * (d0 * l_diffuse[i, 0])
                        + power * (s0 * l_specular[i, 0]))
        c1 += factor * (a1 * l_ambient[i, 1] + cos_theta * (d1 * l_diffuse[i, 1])
                        + power * (s1 * l_specular[i, 1]))
        c2 += factor * (a2 * l_ambient[i, 2] + cos_theta * (d2 * l_diffuse[i, 2])
                        + power * (s2 * l_specular[i, 2]))
    return (min(max(c0, 0.0), 1.0), min(max(c1, 0.0), 1.0), min(max(c2, 0.0), 1.0))


@numba.njit(cache=True, inline="always")
def _phong_at(w0: float, w1: float, w2: float, i0: int, i1: int, i2: int, row: int,
              back_face: bool, attributes: np.ndarray, front: np.ndarray, back: np.ndarray,
              colors: np.ndarray, slots_front: np.ndarray, slots_back: np.ndarray, lights: Lights,
              a_cs: np.ndarray, local_viewer: bool,
              phong_model: bool) -> tuple[float, float, float]:  # pragma: no cover - compiled
    """:func:`refshade.shading.phong_shading` at one fragment of the triangle ``i0 i1 i2``
    with weights ``w``: position and normal interpolated, the normal renormalised (reversed
    on a two-sided back face), the colour interpolated where GL_COLOR_MATERIAL tracks it
    (``slots_*``: per vertex, the bit mask of :func:`_shade_point`), the equation evaluated."""
    q0 = w0 * attributes[i0, 0] + w1 * attributes[i1, 0] + w2 * attributes[i2, 0]
    q1 = w0 * attributes[i0, 1] + w1 * attributes[i1, 1] + w2 * attributes[i2, 1]
    q2 = w0 * attributes[i0, 2] + w1 * attributes[i1, 2] + w2 * attributes[i2, 2]
    q3 = w0 * attributes[i0, 3] + w1 * attributes[i1, 3] + w2 * attributes[i2, 3]
    q4 = w0 * attributes[i0, 4] + w1 * attributes[i1, 4] + w2 * attributes[i2, 4]
    q5 = w0 * attributes[i0, 5] + w1 * attributes[i1, 5] + w2 * attributes[i2, 5]
    length = np.sqrt(q3 * q3 + q4 * q4 + q5 * q5)
    length = length if length > 0 else 1.0
    sign = -1.0 if back_face else 1.0
    r = g = b = 0.0
    tracked = 0
    if colors.shape[0] > 0:
        r = w0 * colors[i0, 0] + w1 * colors[i1, 0] + w2 * colors[i2, 0]
        g = w0 * colors[i0, 1] + w1 * colors[i1, 1] + w2 * colors[i2, 1]
        b = w0 * colors[i0, 2] + w1 * colors[i1, 2] + w2 * colors[i2, 2]
        tracked = slots_back[i0] if back_face else slots_front[i0]
    return _shade_point(q0, q1, q2, sign * (q3 / length), sign * (q4 / length),
                        sign * (q5 / length), back if back_face else front, row,
                        tracked, r, g, b, lights, a_cs, local_viewer, phong_model)


@numba.njit(parallel=True, cache=True, nogil=True)
def _phong(weights: np.ndarray, corners: np.ndarray, material: np.ndarray, use_back: np.ndarray,
           attributes: np.ndarray, front: np.ndarray, back: np.ndarray, colors: np.ndarray,
           slots_front: np.ndarray, slots_back: np.ndarray, lights: Lights, a_cs: np.ndarray,
           local_viewer: bool, phong_model: bool) -> np.ndarray:  # pragma: no cover - compiled
    """:func:`_phong_at` for every fragment of a :class:`refshade._raster.Fragments`."""
    count = weights.shape[0]
    out = np.empty((count, 3))
    for f in prange(count):
        out[f, 0], out[f, 1], out[f, 2] = _phong_at(
            weights[f, 0], weights[f, 1], weights[f, 2], corners[f, 0], corners[f, 1],
            corners[f, 2], material[f], use_back[f], attributes, front, back, colors,
            slots_front, slots_back, lights, a_cs, local_viewer, phong_model)
    return out


@numba.njit(parallel=True, cache=True, nogil=True)
def _phong_pixels(owner: np.ndarray, width: int, first_row: int, slot: np.ndarray,
                  planes: np.ndarray, origin: np.ndarray, use_back: np.ndarray, faces: np.ndarray,
                  material_ids: np.ndarray, clear: np.ndarray, image: np.ndarray,
                  attributes: np.ndarray, front: np.ndarray, back: np.ndarray, colors: np.ndarray,
                  slots_front: np.ndarray, slots_back: np.ndarray, lights: Lights,
                  a_cs: np.ndarray, local_viewer: bool,
                  phong_model: bool) -> None:  # pragma: no cover - compiled
    """Phong shading straight into a band of the image: each pixel's owning set-up triangle
    (``owner``, -1 for none: the clear colour), its weights (:func:`_weights_at`) and
    :func:`_phong_at`, with no fragment arrays between."""
    for p in prange(owner.shape[0]):
        t = owner[p]
        if t < 0:
            image[p, 0], image[p, 1], image[p, 2] = clear[0], clear[1], clear[2]
            continue
        w0, w1, w2 = _weights_at(planes, slot[t], p % width + 0.5, first_row + p // width + 0.5)
        f = origin[t]
        image[p, 0], image[p, 1], image[p, 2] = _phong_at(
            w0, w1, w2, faces[f, 0], faces[f, 1], faces[f, 2], material_ids[f], use_back[t],
            attributes, front, back, colors, slots_front, slots_back, lights, a_cs,
            local_viewer, phong_model)


@numba.njit(parallel=True, cache=True, nogil=True)
def _points(p: np.ndarray, n: np.ndarray, material: np.ndarray, use_back: np.ndarray,
            front: np.ndarray, back: np.ndarray, lights: Lights, a_cs: np.ndarray,
            local_viewer: bool, phong_model: bool) -> np.ndarray:  # pragma: no cover - compiled
    """The equation at given points and unit normals (the exact method's surface hits)."""
    count = p.shape[0]
    out = np.empty((count, 3))
    for f in prange(count):
        back_face = use_back[f]
        sign = -1.0 if back_face else 1.0
        c = _shade_point(p[f, 0], p[f, 1], p[f, 2], sign * n[f, 0], sign * n[f, 1], sign * n[f, 2],
                         back if back_face else front, material[f], 0, 0.0, 0.0, 0.0,
                         lights, a_cs, local_viewer, phong_model)
        out[f, 0], out[f, 1], out[f, 2] = c
    return out


@numba.njit(cache=True, inline="always")
def _blend_at(w0: float, w1: float, w2: float, i0: int, i1: int, i2: int, lit: np.ndarray,
              k: int, clamp: bool) -> float:  # pragma: no cover - compiled
    """Channel ``k`` of Gouraud's weighted sum of three lit vertices (OpenGL 2.1 eq. 3.8),
    clamped to [0, 1] with ``clamp``."""
    v = w0 * lit[i0, k] + w1 * lit[i1, k] + w2 * lit[i2, k]
    return min(max(v, 0.0), 1.0) if clamp else v


@numba.njit(parallel=True, cache=True, nogil=True)
def _blend(weights: np.ndarray, corners: np.ndarray, lit: np.ndarray,
           clamp: bool) -> np.ndarray:  # pragma: no cover - compiled
    """Per fragment, :func:`_blend_at` of its three vertices' colours."""
    count = weights.shape[0]
    out = np.empty((count, 3))
    for f in prange(count):
        for k in range(3):
            out[f, k] = _blend_at(weights[f, 0], weights[f, 1], weights[f, 2], corners[f, 0],
                                  corners[f, 1], corners[f, 2], lit, k, clamp)
    return out


@numba.njit(parallel=True, cache=True, nogil=True)
def _gouraud_pixels(owner: np.ndarray, width: int, first_row: int, slot: np.ndarray,
                    planes: np.ndarray, origin: np.ndarray, use_back: np.ndarray,
                    faces: np.ndarray, lit_front: np.ndarray, lit_back: np.ndarray, clamp: bool,
                    clear: np.ndarray, image: np.ndarray) -> None:  # pragma: no cover - compiled
    """Gouraud's blend straight into a band of the image (see :func:`_phong_pixels`);
    ``lit_front`` / ``lit_back`` the lit vertices of either side."""
    for p in prange(owner.shape[0]):
        t = owner[p]
        if t < 0:
            image[p, 0], image[p, 1], image[p, 2] = clear[0], clear[1], clear[2]
            continue
        w0, w1, w2 = _weights_at(planes, slot[t], p % width + 0.5, first_row + p // width + 0.5)
        f = origin[t]
        lit = lit_back if use_back[t] else lit_front
        for k in range(3):
            image[p, k] = _blend_at(w0, w1, w2, faces[f, 0], faces[f, 1], faces[f, 2], lit, k, clamp)


@numba.njit(parallel=True, cache=True, nogil=True)
def _flat_pixels(owner: np.ndarray, origin: np.ndarray, use_back: np.ndarray,
                 colour_front: np.ndarray, colour_back: np.ndarray, clear: np.ndarray,
                 image: np.ndarray) -> None:  # pragma: no cover - compiled
    """Constant shading straight into a band of the image: the owning face's colour."""
    for p in prange(owner.shape[0]):
        t = owner[p]
        if t < 0:
            image[p, 0], image[p, 1], image[p, 2] = clear[0], clear[1], clear[2]
            continue
        colour = colour_back if use_back[t] else colour_front
        f = origin[t]
        image[p, 0], image[p, 1], image[p, 2] = colour[f, 0], colour[f, 1], colour[f, 2]


@numba.njit(cache=True, nogil=True)
def _owned(owner: np.ndarray, triangles: int) -> np.ndarray:  # pragma: no cover - compiled
    """Which set-up triangles own at least one pixel."""
    owns = np.zeros(triangles, dtype=np.bool_)
    for p in range(owner.shape[0]):
        if owner[p] >= 0:
            owns[owner[p]] = True
    return owns


# -- from the pipeline's records to the kernels' arrays ---------------------------------

def packed(table: MaterialTable) -> np.ndarray:
    """A :class:`refshade.shading.MaterialTable` as (M, 13): ambient, diffuse, specular,
    emission RGB and shininess."""
    t = table
    return np.ascontiguousarray(np.concatenate(
        [t.ambient, t.diffuse, t.specular, t.emission, t.shininess[:, None]], axis=1),
        dtype=np.float64)


def slot_bits(slots: np.ndarray | None) -> np.ndarray:
    """(V, 4) bool colour-material slots as (V,) bit masks (1 ambient ... 8 emission)."""
    if slots is None:
        return np.zeros(0, dtype=np.int64)
    return np.ascontiguousarray(slots.astype(np.int64) @ np.array([1, 2, 4, 8]))


def light_arrays(lights: list[EyeLight]) -> Lights:
    """Eye-space lights as arrays; the positional lights' points (``position[:3] / w``, with
    ``w`` kept in column 3), the directional lights' unit vectors and the spot cones' cosines
    computed by the same NumPy calls as :func:`refshade.lighting.shade` makes."""
    count = len(lights)

    def rows(name: str, width: int) -> np.ndarray:
        return np.array([getattr(light, name) for light in lights], dtype=np.float64).reshape(count, width)

    position = rows("position", 4)
    directional = normalize(position[:, :3]) if count else np.zeros((0, 3))
    # a positional light's point, divided by w once as refshade.lighting.towards_light does
    positional = position[:, 3] != 0.0
    position[positional, :3] = position[positional, :3] / position[positional, 3:]
    cutoff = np.array([light.spot_cutoff for light in lights], dtype=np.float64)
    cos_cutoff = np.array([spot_cos_cutoff(c) for c in cutoff])
    return (position, np.ascontiguousarray(directional), rows("ambient", 3), rows("diffuse", 3),
            rows("specular", 3), rows("spot_direction", 3),
            np.array([light.spot_exponent for light in lights], dtype=np.float64), cutoff,
            cos_cutoff, np.array([light.attenuation for light in lights], dtype=np.float64).reshape(count, 3))


def _phong_inputs(d: ShadingInput) -> tuple[Any, ...]:
    """What :func:`_phong_at` reads of the scene, as the kernels take it: vertex attributes,
    packed front and back tables, colour material's colours and slots, lights, global
    ambient, the local viewer and the specular model."""
    tracked = d.colors is not None
    empty3, empty_slots = np.zeros((0, 3)), np.zeros(0, dtype=np.int64)
    return (np.ascontiguousarray(d.vertex_attributes), packed(d.front), packed(d.back),
            np.ascontiguousarray(d.colors) if tracked else empty3,
            slot_bits(d.color_front) if tracked else empty_slots,
            slot_bits(d.color_back) if tracked else empty_slots,
            light_arrays(d.lights), np.asarray(d.global_ambient, dtype=np.float64),
            bool(d.local_viewer), d.specular_model == "phong")


def phong(data: ShadingInput, fragments: Fragments) -> np.ndarray:
    """:func:`refshade.shading.phong_shading`, compiled."""
    d, f = data, fragments
    return _phong(np.ascontiguousarray(f.weights), np.ascontiguousarray(d.faces[f.face]),
                  np.ascontiguousarray(d.material_ids[f.face]), np.ascontiguousarray(d.sides(f.front)),
                  *_phong_inputs(d))


@numba.njit(parallel=True, cache=True, nogil=True)
def _box_mean(samples: np.ndarray, ss: int, width: int,
              height: int) -> np.ndarray:  # pragma: no cover - compiled
    """The box filter of :func:`refshade._pipeline._box_filter`: each pixel's ``ss`` x ``ss``
    samples (``samples`` (height * width, C), row by row) summed in row order, then divided."""
    h, w, channels = height // ss, width // ss, samples.shape[1]
    out = np.empty((h, w, channels))
    count = float(ss * ss)
    for py in prange(h):
        for px in range(w):
            first = py * ss * width + px * ss
            for c in range(channels):
                total = samples[first, c]
                for i in range(ss):
                    for j in range(ss):
                        if i or j:
                            total += samples[first + i * width + j, c]
                out[py, px, c] = total / count
    return out


def box_mean(samples: np.ndarray, ss: int, width: int, height: int) -> np.ndarray:
    """:func:`_box_mean` of (N,) or (N, C) samples: (h, w) or (h, w, C)."""
    flat = np.ascontiguousarray(samples.reshape(len(samples), -1), dtype=np.float64)
    out = _box_mean(flat, ss, width, height)
    return out[..., 0] if samples.ndim == 1 else out


def owned(owner: np.ndarray, triangles: int) -> np.ndarray:
    """The set-up triangles that own a pixel of ``owner`` (:func:`owners`), increasing."""
    return np.flatnonzero(_owned(owner, triangles))


def phong_pixels(data: ShadingInput, setup: _Setup, owner: np.ndarray, first_row: int, width: int,
                 slot: np.ndarray, planes: np.ndarray, clear: np.ndarray, image: np.ndarray) -> None:
    """:func:`_phong_pixels`: Phong shading of the pixels ``owner`` gives into ``image``."""
    d = data
    _phong_pixels(owner, width, first_row, slot, planes, setup.origin,
                  np.ascontiguousarray(d.sides(setup.front)), np.ascontiguousarray(d.faces),
                  np.ascontiguousarray(d.material_ids), clear, image, *_phong_inputs(d))


def gouraud_pixels(data: ShadingInput, setup: _Setup, owner: np.ndarray, first_row: int,
                   width: int, slot: np.ndarray, planes: np.ndarray, lit_front: np.ndarray,
                   lit_back: np.ndarray, clear: np.ndarray, image: np.ndarray) -> None:
    """:func:`_gouraud_pixels` into ``image``."""
    _gouraud_pixels(owner, width, first_row, slot, planes, setup.origin,
                    np.ascontiguousarray(data.sides(setup.front)), np.ascontiguousarray(data.faces),
                    np.ascontiguousarray(lit_front, dtype=np.float64),
                    np.ascontiguousarray(lit_back, dtype=np.float64), not data.color_index, clear,
                    image)


def flat_pixels(data: ShadingInput, setup: _Setup, owner: np.ndarray, colour_front: np.ndarray,
                colour_back: np.ndarray, clear: np.ndarray, image: np.ndarray) -> None:
    """:func:`_flat_pixels` into ``image``; ``colour_*`` (F, 3) per face."""
    _flat_pixels(owner, setup.origin, np.ascontiguousarray(data.sides(setup.front)),
                 np.ascontiguousarray(colour_front, dtype=np.float64),
                 np.ascontiguousarray(colour_back, dtype=np.float64), clear, image)


def points(data: ShadingInput, front_facing: np.ndarray) -> np.ndarray:
    """:func:`refshade.shading.exact_shading`, compiled."""
    d = data
    return _points(np.ascontiguousarray(d.positions), np.ascontiguousarray(d.normals),
                   np.ascontiguousarray(d.material_ids), np.ascontiguousarray(d.sides(front_facing)),
                   packed(d.front), packed(d.back), light_arrays(d.lights),
                   np.asarray(d.global_ambient, dtype=np.float64), bool(d.local_viewer),
                   d.specular_model == "phong")


def blend(weights: np.ndarray, corners: np.ndarray, lit: np.ndarray, clamp: bool) -> np.ndarray:
    """:func:`_blend` on contiguous arrays."""
    return _blend(np.ascontiguousarray(weights), np.ascontiguousarray(corners),
                  np.ascontiguousarray(lit, dtype=np.float64), clamp)


@numba.njit(cache=True, inline="always")
def _weights_at(plane: np.ndarray, n: int, px: float,
                py: float) -> tuple[float, float, float]:  # pragma: no cover - compiled
    """The weights at pixel centre ``(px, py)`` from triangle ``n``'s planes."""
    r0 = plane[n, 0, 0] + plane[n, 0, 1] * px + plane[n, 0, 2] * py
    r1 = plane[n, 1, 0] + plane[n, 1, 1] * px + plane[n, 1, 2] * py
    r2 = plane[n, 2, 0] + plane[n, 2, 1] * px + plane[n, 2, 2] * py
    total = r0 + r1 + r2
    return r0 / total, r1 / total, r2 / total


@numba.njit(parallel=True, cache=True, nogil=True)
def _weights(pixel: np.ndarray, plane: np.ndarray, slot: np.ndarray,
             width: int) -> np.ndarray:  # pragma: no cover - compiled
    """Perspective-correct weights of the original vertices at each pixel's centre:
    ``r_j = a_j + b_j px + c_j py`` normalised (:func:`refshade._raster._weight_planes`)."""
    count = pixel.shape[0]
    out = np.empty((count, 3))
    for f in prange(count):
        out[f, 0], out[f, 1], out[f, 2] = _weights_at(plane, slot[f], pixel[f] % width + 0.5,
                                                      pixel[f] // width + 0.5)
    return out


def weights(pixel: np.ndarray, planes: np.ndarray, slot: np.ndarray, width: int) -> np.ndarray:
    """:func:`_weights` on contiguous arrays."""
    return _weights(np.ascontiguousarray(pixel), np.ascontiguousarray(planes),
                    np.ascontiguousarray(slot), width)


# -- triangle set-up: refshade._raster.clip_to_window and setup_triangles, per triangle --

@numba.njit(parallel=True, cache=True, nogil=True)
def _outside(clip: np.ndarray, guard: float) -> np.ndarray:  # pragma: no cover - compiled
    """Per vertex, a bit per clip plane it lies outside (near, far, left, right, bottom,
    top); the planes' distances are sums with exact zero and power-of-two terms, so their
    signs are those NumPy's product gives."""
    count = clip.shape[0]
    bits = np.empty(count, dtype=np.int64)
    for v in prange(count):
        x, y, z, w = clip[v, 0], clip[v, 1], clip[v, 2], clip[v, 3]
        bits[v] = ((1 if z + w < 0.0 else 0) | (2 if -z + w < 0.0 else 0)
                   | (4 if -x + guard * w < 0.0 else 0) | (8 if x + guard * w < 0.0 else 0)
                   | (16 if -y + guard * w < 0.0 else 0) | (32 if y + guard * w < 0.0 else 0))
    return bits


@numba.njit(parallel=True, cache=True, nogil=True)
def _classify(clip: np.ndarray, faces: np.ndarray, guard: float) -> np.ndarray:  # pragma: no cover
    """Per face: 0 inside every clip plane, 1 crossing one, 2 wholly outside one
    (:func:`refshade._raster.clip_to_window`), from its corners' :func:`_outside` bits."""
    bits = _outside(clip, guard)
    count = faces.shape[0]
    code = np.empty(count, dtype=np.int8)
    for f in prange(count):
        b0, b1, b2 = bits[faces[f, 0]], bits[faces[f, 1]], bits[faces[f, 2]]
        code[f] = 2 if b0 & b1 & b2 else (1 if b0 | b1 | b2 else 0)
    return code


@numba.njit(cache=True, inline="always")
def _snap(points: np.ndarray, v: int, width: int, height: int,
          subpixel: int) -> tuple[Any, ...]:  # pragma: no cover - compiled
    """Window x, y, z of clip-space point ``v`` and its x, y snapped to the sub-pixel grid."""
    w = points[v, 3]
    x = (points[v, 0] / w + 1.0) * (0.5 * width)
    y = (1.0 - points[v, 1] / w) * (0.5 * height)
    z = 0.5 * (points[v, 2] / w + 1.0)
    return x, y, z, np.int64(np.rint(x * subpixel)), np.int64(np.rint(y * subpixel))


@numba.njit(parallel=True, cache=True, nogil=True)
def _setup(points: np.ndarray, corners: np.ndarray, weights: np.ndarray, identity: bool,
           origin: np.ndarray, width: int, height: int, cull: int,
           subpixel: int) -> tuple[np.ndarray, ...]:  # pragma: no cover - compiled
    """:func:`refshade._raster.setup_triangles` after clipping: window coordinates, snapping,
    area and culling (``cull`` 0 none, 1 back, 2 front), the positive orientation, the
    edge functions with the bottom-left rule and the bounding boxes; the kept triangles in
    order. Triangle ``t`` has the clip-space corners ``points[corners[t]]``; ``identity``:
    every triangle's weights are the identity (``weights`` unused)."""
    count = corners.shape[0]
    half = subpixel // 2
    # each point once (a vertex is a corner of about six triangles)
    vertices = points.shape[0]
    wx, wy, wz = np.empty(vertices), np.empty(vertices), np.empty(vertices)
    snapped_x = np.empty(vertices, dtype=np.int64)
    snapped_y = np.empty(vertices, dtype=np.int64)
    for v in prange(vertices):
        wx[v], wy[v], wz[v], snapped_x[v], snapped_y[v] = _snap(points, v, width, height, subpixel)
    area = np.empty(count, dtype=np.int64)
    keep = np.zeros(count, dtype=np.int64)
    for t in prange(count):
        v0, v1, v2 = corners[t, 0], corners[t, 1], corners[t, 2]
        fx0, fy0 = snapped_x[v0], snapped_y[v0]
        fx1, fy1 = snapped_x[v1], snapped_y[v1]
        fx2, fy2 = snapped_x[v2], snapped_y[v2]
        a = (fx1 - fx0) * (fy2 - fy0) - (fy1 - fy0) * (fx2 - fx0)
        area[t] = a
        ok = a != 0
        if cull == 1:
            ok = ok and a < 0
        elif cull == 2:
            ok = ok and a >= 0
        keep[t] = 1 if ok else 0
    slot = np.cumsum(keep) - keep
    kept = int(keep.sum())
    x = np.empty((kept, 3))
    y = np.empty((kept, 3))
    z = np.empty((kept, 3))
    w_out = np.empty((kept, 3))
    weights_out = np.empty((kept, 3, 3))
    origin_out = np.empty(kept, dtype=np.int64)
    front = np.empty(kept, dtype=np.bool_)
    edges = np.empty((3, kept, 3), dtype=np.int64)
    box = np.empty((4, kept), dtype=np.int64)
    for t in prange(count):
        if keep[t] == 0:
            continue
        i = slot[t]
        swap = area[t] < 0
        j1, j2 = (2, 1) if swap else (1, 2)            # (0, 2, 1) when swapped
        v0, v1, v2 = corners[t, 0], corners[t, j1], corners[t, j2]
        x[i, 0], y[i, 0], z[i, 0], sx0, sy0 = wx[v0], wy[v0], wz[v0], snapped_x[v0], snapped_y[v0]
        x[i, 1], y[i, 1], z[i, 1], sx1, sy1 = wx[v1], wy[v1], wz[v1], snapped_x[v1], snapped_y[v1]
        x[i, 2], y[i, 2], z[i, 2], sx2, sy2 = wx[v2], wy[v2], wz[v2], snapped_x[v2], snapped_y[v2]
        w_out[i, 0] = points[corners[t, 0], 3]
        w_out[i, 1] = points[corners[t, j1], 3]
        w_out[i, 2] = points[corners[t, j2], 3]
        for k in range(3):
            j = 0 if k == 0 else (j1 if k == 1 else j2)
            for m in range(3):
                weights_out[i, k, m] = (1.0 if j == m else 0.0) if identity else weights[t, j, m]
        origin_out[i] = origin[t]
        front[i] = swap
        # edge e runs from vertex e + 1 to vertex e + 2
        for e in range(3):
            px, py = (sx1, sy1) if e == 0 else ((sx2, sy2) if e == 1 else (sx0, sy0))
            qx, qy = (sx2, sy2) if e == 0 else ((sx0, sy0) if e == 1 else (sx1, sy1))
            dx = qx - px
            dy = qy - py
            bottom_left = 1 if (dy < 0 or (dy == 0 and dx < 0)) else 0
            edges[0, i, e] = -dy
            edges[1, i, e] = dx
            edges[2, i, e] = dy * px - dx * py + bottom_left - 1
        lo_x, hi_x = min(sx0, sx1, sx2), max(sx0, sx1, sx2)
        lo_y, hi_y = min(sy0, sy1, sy2), max(sy0, sy1, sy2)
        x0 = min(max(-((half - lo_x) // subpixel), 0), width)
        x1 = min(max((hi_x - half) // subpixel, -1), width - 1)
        y0 = min(max(-((half - lo_y) // subpixel), 0), height)
        y1 = min(max((hi_y - half) // subpixel, -1), height - 1)
        box[0, i], box[1, i] = x0, y0
        box[2, i], box[3, i] = max(x1 - x0 + 1, 0), max(y1 - y0 + 1, 0)
    return x, y, z, w_out, weights_out, origin_out, front, edges, box


def classify(clip: np.ndarray, faces: np.ndarray, guard: float) -> np.ndarray:
    """:func:`_classify` on contiguous arrays."""
    return _classify(np.ascontiguousarray(clip, dtype=np.float64),
                     np.ascontiguousarray(faces, dtype=np.int64), guard)


def setup(points: np.ndarray, corners: np.ndarray, weights: np.ndarray | None, origin: np.ndarray,
          width: int, height: int, cull: str, subpixel: int) -> tuple[np.ndarray, ...]:
    """:func:`_setup` on contiguous arrays (``weights`` None: the identity for every row)."""
    return _setup(np.ascontiguousarray(points, dtype=np.float64),
                  np.ascontiguousarray(corners, dtype=np.int64),
                  np.zeros((0, 3, 3)) if weights is None else np.ascontiguousarray(weights),
                  weights is None, np.ascontiguousarray(origin, dtype=np.int64), width, height,
                  {"none": 0, "back": 1, "front": 2}[cull], subpixel)


@numba.njit(parallel=True, cache=True, nogil=True)
def _depth_planes(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:  # pragma: no cover
    """:func:`refshade._raster._depth_planes`: per triangle ``(z0, dz/dx, dz/dy)``."""
    count = x.shape[0]
    out = np.empty((count, 3))
    for t in prange(count):
        ex1, ey1, ez1 = x[t, 1] - x[t, 0], y[t, 1] - y[t, 0], z[t, 1] - z[t, 0]
        ex2, ey2, ez2 = x[t, 2] - x[t, 0], y[t, 2] - y[t, 0], z[t, 2] - z[t, 0]
        area = ex1 * ey2 - ey1 * ex2
        area = 1.0 if area == 0 else area
        dzdx = (ez1 * ey2 - ey1 * ez2) / area
        dzdy = (ex1 * ez2 - ez1 * ex2) / area
        out[t, 0] = z[t, 0] - dzdx * x[t, 0] - dzdy * y[t, 0]
        out[t, 1] = dzdx
        out[t, 2] = dzdy
    return out


@numba.njit(parallel=True, cache=True, nogil=True)
def _weight_planes(x: np.ndarray, y: np.ndarray, w: np.ndarray, weights: np.ndarray,
                   triangles: np.ndarray) -> np.ndarray:  # pragma: no cover - compiled
    """:func:`refshade._raster._weight_planes` for the set-up triangles ``triangles``."""
    count = triangles.shape[0]
    out = np.empty((count, 3, 3))
    for n in prange(count):
        t = triangles[n]
        x0, y0 = x[t, 0], y[t, 0]
        area = (x[t, 1] - x0) * (y[t, 2] - y0) - (y[t, 1] - y0) * (x[t, 2] - x0)
        area = 1.0 if area == 0 else area
        b1, c1 = (y[t, 2] - y0) / area, -(x[t, 2] - x0) / area
        b2, c2 = -(y[t, 1] - y0) / area, (x[t, 1] - x0) / area
        a1 = -(b1 * x0 + c1 * y0)
        a2 = -(b2 * x0 + c2 * y0)
        q = np.empty((3, 3))
        q[0, 0], q[0, 1], q[0, 2] = 1 - a1 - a2, -b1 - b2, -c1 - c2
        q[1, 0], q[1, 1], q[1, 2] = a1, b1, c1
        q[2, 0], q[2, 1], q[2, 2] = a2, b2, c2
        for i in range(3):
            for k in range(3):
                q[i, k] = q[i, k] / w[t, i]
        for j in range(3):
            for k in range(3):
                out[n, j, k] = (q[0, k] * weights[t, 0, j] + q[1, k] * weights[t, 1, j]
                                + q[2, k] * weights[t, 2, j])
    return out


def depth_planes(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
    """:func:`_depth_planes` on contiguous arrays."""
    return _depth_planes(*(np.ascontiguousarray(a, dtype=np.float64) for a in (x, y, z)))


def weight_planes(x: np.ndarray, y: np.ndarray, w: np.ndarray, weights: np.ndarray,
                  triangles: np.ndarray) -> np.ndarray:
    """:func:`_weight_planes` on contiguous arrays."""
    x, y, w, weights = (np.ascontiguousarray(a, dtype=np.float64) for a in (x, y, w, weights))
    return _weight_planes(x, y, w, weights, np.ascontiguousarray(triangles, dtype=np.int64))
