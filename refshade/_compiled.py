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
:mod:`refshade.lighting` (for one normalisation), so it sits below the pipeline.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numba
import numpy as np
from numba import prange

if TYPE_CHECKING:
    from ._raster import Fragments, _Setup
    from .lighting import EyeLight
    from .shading import MaterialTable, ShadingInput

TILE_ROWS = 16
"""Rows per tile: small enough to balance two to sixteen threads on a 512-row image, large
enough that a tile's walk over the triangle list is short beside its pixels."""

Lights = tuple[np.ndarray, ...]
"""A light set as arrays (see :func:`light_arrays`)."""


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
    count = a.shape[0]
    owner = np.full(width * rows, -1, dtype=np.int64)
    depth = np.full(width * rows, np.inf)
    tiles = (rows + tile_rows - 1) // tile_rows
    end = first_row + rows
    for tile in prange(tiles):
        top = first_row + tile * tile_rows
        bottom = min(top + tile_rows, end)
        for t in range(count):
            y0 = box[1, t]
            ny = box[3, t]
            if ny <= 0 or y0 >= bottom or y0 + ny <= top:
                continue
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


def owners(setup: _Setup, planes: np.ndarray, width: int, rows: range,
           subpixel: int) -> np.ndarray:
    """:func:`_owners` for a :class:`refshade._raster._Setup`, rows ``rows``."""
    a, b, c = (np.ascontiguousarray(e, dtype=np.int64) for e in setup.edges)
    box = np.ascontiguousarray(setup.box, dtype=np.int64)
    return _owners(a, b, c, box, np.ascontiguousarray(planes), width, rows.start, len(rows),
                   TILE_ROWS, subpixel)


# -- lighting: OpenGL 2.1 section 2.14.1 per point, as refshade.lighting.shade -----------

@numba.njit(cache=True, inline="always")
def _shade_point(p0: float, p1: float, p2: float, n0: float, n1: float, n2: float,
                 m: np.ndarray, tracked: int, r: float, g: float, b: float, lights: Lights,
                 a_cs: np.ndarray, local_viewer: bool,
                 phong_model: bool) -> tuple[float, float, float]:  # pragma: no cover - compiled
    """:func:`refshade.lighting.shade` at one point, the same terms in the same order:
    ``e_cm + a_cm a_cs + sum_i att_i spot_i (a_cm a_cli + (n (.) l) d_cm d_cli
    + f_i (n (.) h)^s_rm s_cm s_cli)``, clamped to [0, 1].

    ``m`` is a packed material row (:func:`packed`); ``tracked`` a bit mask of the slots
    (1 ambient, 2 diffuse, 4 specular, 8 emission) that take the colour ``(r, g, b)``
    instead (GL_COLOR_MATERIAL, :meth:`refshade.shading.MaterialTable.at`)."""
    (position, l_directional, l_ambient, l_diffuse, l_specular, spot_direction, spot_exponent,
     spot_cutoff, cos_cutoff, attenuation) = lights
    a0, a1, a2 = (r, g, b) if tracked & 1 else (m[0], m[1], m[2])
    d0, d1, d2 = (r, g, b) if tracked & 2 else (m[3], m[4], m[5])
    s0, s1, s2 = (r, g, b) if tracked & 4 else (m[6], m[7], m[8])
    e0, e1, e2 = (r, g, b) if tracked & 8 else (m[9], m[10], m[11])
    shininess = m[12]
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
            w = position[i, 3]
            t0 = position[i, 0] / w - p0
            t1 = position[i, 1] / w - p1
            t2 = position[i, 2] / w - p2
            distance = np.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
            scale = distance if distance > 0 else 1.0
            l0, l1, l2 = t0 / scale, t1 / scale, t2 / scale
        else:
            l0, l1, l2 = l_directional[i, 0], l_directional[i, 1], l_directional[i, 2]
        n_dot_l = n0 * l0 + n1 * l1 + n2 * l2
        cos_theta = max(n_dot_l, 0.0)
        power = 0.0
        if n_dot_l > 0.0:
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
            factor = 1.0 / max(denominator, 1e-30)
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


@numba.njit(parallel=True, cache=True, nogil=True)
def _phong(weights: np.ndarray, corners: np.ndarray, material: np.ndarray, use_back: np.ndarray,
           attributes: np.ndarray, front: np.ndarray, back: np.ndarray, colors: np.ndarray,
           slots_front: np.ndarray, slots_back: np.ndarray, lights: Lights, a_cs: np.ndarray,
           local_viewer: bool, phong_model: bool) -> np.ndarray:  # pragma: no cover - compiled
    """:func:`refshade.shading.phong_shading` per fragment: position and normal
    interpolated with the perspective-correct weights, the normal renormalised (reversed
    on a two-sided back face), the colour interpolated where GL_COLOR_MATERIAL tracks it
    (``slots_*``: per vertex, the bit mask of :func:`_shade_point`), the equation
    evaluated."""
    count = weights.shape[0]
    out = np.empty((count, 3))
    has_colors = colors.shape[0] > 0
    for f in prange(count):
        i0, i1, i2 = corners[f, 0], corners[f, 1], corners[f, 2]
        w0, w1, w2 = weights[f, 0], weights[f, 1], weights[f, 2]
        q0 = w0 * attributes[i0, 0] + w1 * attributes[i1, 0] + w2 * attributes[i2, 0]
        q1 = w0 * attributes[i0, 1] + w1 * attributes[i1, 1] + w2 * attributes[i2, 1]
        q2 = w0 * attributes[i0, 2] + w1 * attributes[i1, 2] + w2 * attributes[i2, 2]
        q3 = w0 * attributes[i0, 3] + w1 * attributes[i1, 3] + w2 * attributes[i2, 3]
        q4 = w0 * attributes[i0, 4] + w1 * attributes[i1, 4] + w2 * attributes[i2, 4]
        q5 = w0 * attributes[i0, 5] + w1 * attributes[i1, 5] + w2 * attributes[i2, 5]
        length = np.sqrt(q3 * q3 + q4 * q4 + q5 * q5)
        length = length if length > 0 else 1.0
        back_face = use_back[f]
        sign = -1.0 if back_face else 1.0
        r = g = b = 0.0
        tracked = 0
        if has_colors:
            r = w0 * colors[i0, 0] + w1 * colors[i1, 0] + w2 * colors[i2, 0]
            g = w0 * colors[i0, 1] + w1 * colors[i1, 1] + w2 * colors[i2, 1]
            b = w0 * colors[i0, 2] + w1 * colors[i1, 2] + w2 * colors[i2, 2]
            tracked = slots_back[i0] if back_face else slots_front[i0]
        c = _shade_point(q0, q1, q2, sign * (q3 / length), sign * (q4 / length),
                         sign * (q5 / length), back[material[f]] if back_face else front[material[f]],
                         tracked, r, g, b, lights, a_cs, local_viewer, phong_model)
        out[f, 0], out[f, 1], out[f, 2] = c
    return out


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
                         back[material[f]] if back_face else front[material[f]], 0, 0.0, 0.0, 0.0,
                         lights, a_cs, local_viewer, phong_model)
        out[f, 0], out[f, 1], out[f, 2] = c
    return out


@numba.njit(parallel=True, cache=True, nogil=True)
def _blend(weights: np.ndarray, corners: np.ndarray, lit: np.ndarray) -> np.ndarray:  # pragma: no cover
    """Per fragment, the weighted sum of its three vertices' colours (Gouraud's
    interpolation, OpenGL 2.1 eq. 3.8)."""
    count = weights.shape[0]
    out = np.empty((count, 3))
    for f in prange(count):
        for k in range(3):
            out[f, k] = (weights[f, 0] * lit[corners[f, 0], k] + weights[f, 1] * lit[corners[f, 1], k]
                         + weights[f, 2] * lit[corners[f, 2], k])
    return out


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
    """Eye-space lights as arrays; the directional lights' unit vectors and the spot cones'
    cosines computed by the same NumPy calls as :func:`refshade.lighting.shade` makes."""
    from .lighting import normalize

    count = len(lights)

    def rows(name: str, width: int) -> np.ndarray:
        return np.array([getattr(light, name) for light in lights], dtype=np.float64).reshape(count, width)

    position = rows("position", 4)
    directional = normalize(position[:, :3]) if count else np.zeros((0, 3))
    cutoff = np.array([light.spot_cutoff for light in lights], dtype=np.float64)
    cos_cutoff = np.array([0.0 if c == 90.0 else np.cos(np.radians(c)) for c in cutoff])
    return (position, np.ascontiguousarray(directional), rows("ambient", 3), rows("diffuse", 3),
            rows("specular", 3), rows("spot_direction", 3),
            np.array([light.spot_exponent for light in lights], dtype=np.float64), cutoff,
            cos_cutoff, np.array([light.attenuation for light in lights], dtype=np.float64).reshape(count, 3))


def phong(data: ShadingInput, fragments: Fragments) -> np.ndarray:
    """:func:`refshade.shading.phong_shading`, compiled."""
    d, f = data, fragments
    use_back = d.sides(f.front)
    tracked = d.colors is not None
    empty3, empty_slots = np.zeros((0, 3)), np.zeros(0, dtype=np.int64)
    return _phong(np.ascontiguousarray(f.weights), np.ascontiguousarray(d.faces[f.face]),
                  np.ascontiguousarray(d.material_ids[f.face]), np.ascontiguousarray(use_back),
                  np.ascontiguousarray(d.vertex_attributes), packed(d.front), packed(d.back),
                  np.ascontiguousarray(d.colors) if tracked else empty3,
                  slot_bits(d.color_front) if tracked else empty_slots,
                  slot_bits(d.color_back) if tracked else empty_slots,
                  light_arrays(d.lights), np.asarray(d.global_ambient, dtype=np.float64),
                  bool(d.local_viewer), d.specular_model == "phong")


def points(data: ShadingInput, front_facing: np.ndarray) -> np.ndarray:
    """:func:`refshade.shading.exact_shading`, compiled."""
    d = data
    return _points(np.ascontiguousarray(d.positions), np.ascontiguousarray(d.normals),
                   np.ascontiguousarray(d.material_ids), np.ascontiguousarray(d.sides(front_facing)),
                   packed(d.front), packed(d.back), light_arrays(d.lights),
                   np.asarray(d.global_ambient, dtype=np.float64), bool(d.local_viewer),
                   d.specular_model == "phong")


def blend(weights: np.ndarray, corners: np.ndarray, lit: np.ndarray) -> np.ndarray:
    """:func:`_blend` on contiguous arrays."""
    return _blend(np.ascontiguousarray(weights), np.ascontiguousarray(corners),
                  np.ascontiguousarray(lit))


@numba.njit(parallel=True, cache=True, nogil=True)
def _weights(pixel: np.ndarray, plane: np.ndarray, slot: np.ndarray,
             width: int) -> np.ndarray:  # pragma: no cover - compiled
    """Perspective-correct weights of the original vertices at each pixel's centre:
    ``r_j = a_j + b_j px + c_j py`` normalised (:func:`refshade._raster._weight_planes`)."""
    count = pixel.shape[0]
    out = np.empty((count, 3))
    for f in prange(count):
        px = pixel[f] % width + 0.5
        py = pixel[f] // width + 0.5
        r = plane[slot[f]]
        r0 = r[0, 0] + r[0, 1] * px + r[0, 2] * py
        r1 = r[1, 0] + r[1, 1] * px + r[1, 2] * py
        r2 = r[2, 0] + r[2, 1] * px + r[2, 2] * py
        total = r0 + r1 + r2
        out[f, 0], out[f, 1], out[f, 2] = r0 / total, r1 / total, r2 / total
    return out


def weights(pixel: np.ndarray, planes: np.ndarray, slot: np.ndarray, width: int) -> np.ndarray:
    """:func:`_weights` on contiguous arrays."""
    return _weights(np.ascontiguousarray(pixel), np.ascontiguousarray(planes),
                    np.ascontiguousarray(slot), width)
