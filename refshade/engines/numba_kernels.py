"""The compiled engine's kernels (numba): the NumPy engine's loops over pixels, compiled.

Each kernel computes the same quantities as :mod:`refshade.engines.numpy_engine` (the oracle)
in the same order of floating-point operations, so the two agree to the last bit on
coverage, depth and ownership, and to rounding on colours (``tests/core/test_engines.py``).
:mod:`refshade.engines.numba_engine` calls them, and nothing else does.

The lighting equation of OpenGL 2.1, section 2.14.1, is written here once, one small
function per term named as in :mod:`refshade.lighting`, each taking the
:class:`~refshade.engines.records.Flaw` switches of the diagnosis catalogue.

Tiles are bands of whole rows; each pixel belongs to one tile and each tile walks the
triangles in drawing order, so the depth test's "first drawn wins a tie" (GL_LESS) holds
as in one pass, and no two threads touch one pixel.

The kernels run in one of two builds of the same source (:mod:`refshade.engines.ahead`):
compiled ahead of time by ``./setup.sh`` into an extension module that loads in a
millisecond without numba (one thread), or compiled by numba when first called and cached
on disk (``cache=True``, in ``__pycache__`` beside this file or ``NUMBA_CACHE_DIR``), in
parallel over ``prange`` on numba's threads. Threads wait passively (OpenMP's
``OMP_WAIT_POLICY=PASSIVE``, set before the thread pool starts unless the user set it).
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")     # before numba loads its OpenMP pool

import numba  # noqa: E402
import numpy as np  # noqa: E402
from numba import prange  # noqa: E402
from numba.core.registry import CPUDispatcher  # noqa: E402

from ..lighting import ATTENUATION_FLOOR, SCHLICK_EXP2  # noqa: E402
from .records import SLOT_BITS, Flaw, LightArrays, MaterialArrays  # noqa: E402

_SPECULAR_NOT_GATED = int(Flaw.SPECULAR_NOT_GATED)
_NORMAL_NOT_RENORMALISED = int(Flaw.NORMAL_NOT_RENORMALISED)
_LIGHT_VECTOR_NOT_NORMALISED = int(Flaw.LIGHT_VECTOR_NOT_NORMALISED)
_LAMBERT_NOT_CLAMPED = int(Flaw.LAMBERT_NOT_CLAMPED)
_SPECULAR_TIMES_DIFFUSE = int(Flaw.SPECULAR_TIMES_DIFFUSE)
_THREE_PHONG = int(Flaw.THREE_PHONG)
_SCHLICK_A, _SCHLICK_B = SCHLICK_EXP2
_VIEWER_REVERSED = int(Flaw.VIEWER_REVERSED)
_TWO_SIDE_ABS = int(Flaw.TWO_SIDE_ABS)
_AMBIENT, _DIFFUSE = SLOT_BITS["ambient"], SLOT_BITS["diffuse"]
_SPECULAR, _EMISSION = SLOT_BITS["specular"], SLOT_BITS["emission"]


# -- the lighting equation, OpenGL 2.1 section 2.14.1, one function per term -------------

@numba.njit(cache=True, inline="always")
def _towards_light(lights: LightArrays, i: int, p0: float, p1: float, p2: float,
                   flaws: int) -> tuple[float, float, float, float, float, float, float, bool]:
    """:func:`refshade.lighting.towards_light`: the unit ``VP_pli`` (for the spot), the vector
    lit with (unnormalised under ``LIGHT_VECTOR_NOT_NORMALISED``) and the distance; the last
    value says whether the light is positional."""  # pragma: no cover - compiled
    if lights.point[i, 3] == 0.0:
        d = lights.direction
        return d[i, 0], d[i, 1], d[i, 2], d[i, 0], d[i, 1], d[i, 2], 0.0, False
    t0 = lights.point[i, 0] - p0
    t1 = lights.point[i, 1] - p1
    t2 = lights.point[i, 2] - p2
    distance = np.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
    scale = distance if distance > 0 else 1.0
    u0, u1, u2 = t0 / scale, t1 / scale, t2 / scale
    if flaws & _LIGHT_VECTOR_NOT_NORMALISED:
        return u0, u1, u2, t0, t1, t2, distance, True
    return u0, u1, u2, u0, u1, u2, distance, True


@numba.njit(cache=True, inline="always")
def _lambert(n_dot_l: float, flaws: int) -> float:  # pragma: no cover - compiled
    """:func:`refshade.lighting.lambert`'s ``n (.) l``: clamped at 0 unless
    ``LAMBERT_NOT_CLAMPED``."""
    return n_dot_l if flaws & _LAMBERT_NOT_CLAMPED else max(n_dot_l, 0.0)


@numba.njit(cache=True, inline="always")
def _blinn_specular(n0: float, n1: float, n2: float, l0: float, l1: float, l2: float,
                    v0: float, v1: float, v2: float) -> float:  # pragma: no cover - compiled
    """:func:`refshade.lighting.blinn_specular`'s cosine ``n . normalize(l + v)``."""
    h0, h1, h2 = l0 + v0, l1 + v1, l2 + v2
    length = np.sqrt(h0 * h0 + h1 * h1 + h2 * h2)
    length = length if length > 0 else 1.0
    return n0 * (h0 / length) + n1 * (h1 / length) + n2 * (h2 / length)


@numba.njit(cache=True, inline="always")
def _phong_specular(n0: float, n1: float, n2: float, l0: float, l1: float, l2: float,
                    n_dot_l: float, v0: float, v1: float,
                    v2: float) -> float:  # pragma: no cover - compiled
    """:func:`refshade.lighting.phong_specular`'s cosine ``R . v``, ``R = 2 (n . l) n - l``."""
    twice = 2.0 * n_dot_l
    return (twice * n0 - l0) * v0 + (twice * n1 - l1) * v1 + (twice * n2 - l2) * v2


@numba.njit(cache=True, inline="always")
def _attenuation(lights: LightArrays, i: int, distance: float) -> float:  # pragma: no cover
    """:func:`refshade.lighting.attenuation`: ``1 / (k_c + k_l d + k_q d^2)``, floored."""
    k_c, k_l, k_q = lights.attenuation[i, 0], lights.attenuation[i, 1], lights.attenuation[i, 2]
    denominator = k_c + (k_l * distance if k_l else 0.0) + (k_q * (distance * distance) if k_q else 0.0)
    return 1.0 / max(denominator, ATTENUATION_FLOOR)


@numba.njit(cache=True, inline="always")
def _power(x: float, s: float) -> float:  # pragma: no cover - compiled
    """``x ** s`` for ``x >= 0``: the specular exponent ``s_rm`` and the spot exponent
    (OpenGL 2.1 section 2.14.1), by repeated squaring where ``s`` is a whole number up to
    2^16 (every shininess a material file gives in practice, and OpenGL's 0 to 128), else
    libm's ``pow``. Squaring costs a few multiplies where ``pow`` costs about 50 ns a call;
    its relative error is at most about ``s`` ulps (2e-13 at shininess 1000), inside the
    engines' agreement of 1e-9 (``tests/core/test_engines.py``)."""
    if s == np.floor(s) and 0.0 <= s <= 65536.0:
        n = int(s)
        result = 1.0
        base = x
        while n:
            if n & 1:
                result *= base
            base *= base
            n >>= 1
        return result
    return x ** s


@numba.njit(cache=True, inline="always")
def _spot(lights: LightArrays, i: int, u0: float, u1: float,
          u2: float) -> float:  # pragma: no cover - compiled
    """:func:`refshade.lighting.spot`: ``(-l . s)^exponent`` inside the cone, 0 outside."""
    s = lights.spot_direction
    cos_spot = -(u0 * s[i, 0] + u1 * s[i, 1] + u2 * s[i, 2])
    return _power(max(cos_spot, 0.0), lights.spot_exponent[i]) if cos_spot >= lights.cos_cutoff[i] else 0.0


@numba.njit(cache=True, inline="always")
def _shade(p0: float, p1: float, p2: float, n0: float, n1: float, n2: float,
           table: MaterialArrays, row: int, tracked: int, r: float, g: float, b: float,
           lights: LightArrays, a_cs: np.ndarray, local_viewer: bool, phong_model: bool,
           gate: float, flaws: int) -> tuple[float, float, float]:  # pragma: no cover - compiled
    """:func:`refshade.lighting.shade` at one point, the same terms in the same order:
    ``e_cm + a_cm a_cs + sum_i att_i spot_i (a_cm a_cli + (n (.) l) d_cm d_cli
    + f_i (n (.) h)^s_rm s_cm s_cli)``, clamped to [0, 1].

    ``table[row]`` is the material; ``tracked`` the :data:`~refshade.engines.records.SLOT_BITS`
    of the slots that take the colour ``(r, g, b)`` instead (GL_COLOR_MATERIAL,
    :meth:`refshade.shading.MaterialTable.at`)."""
    a0, a1, a2 = (r, g, b) if tracked & _AMBIENT else (
        table.ambient[row, 0], table.ambient[row, 1], table.ambient[row, 2])
    d0, d1, d2 = (r, g, b) if tracked & _DIFFUSE else (
        table.diffuse[row, 0], table.diffuse[row, 1], table.diffuse[row, 2])
    s0, s1, s2 = (r, g, b) if tracked & _SPECULAR else (
        table.specular[row, 0], table.specular[row, 1], table.specular[row, 2])
    e0, e1, e2 = (r, g, b) if tracked & _EMISSION else (
        table.emission[row, 0], table.emission[row, 1], table.emission[row, 2])
    if flaws & _SPECULAR_TIMES_DIFFUSE:
        s0, s1, s2 = s0 * d0, s1 * d1, s2 * d2
    shininess = table.shininess[row]
    specular_lit = s0 != 0.0 or s1 != 0.0 or s2 != 0.0
    c0 = e0 + a0 * a_cs[0]            # emission + global ambient
    c1 = e1 + a1 * a_cs[1]
    c2 = e2 + a2 * a_cs[2]
    if local_viewer:
        length = np.sqrt(p0 * p0 + p1 * p1 + p2 * p2)
        length = length if length > 0 else 1.0
        v0, v1, v2 = -p0 / length, -p1 / length, -p2 / length
    else:
        v0, v1, v2 = 0.0, 0.0, 1.0
    if flaws & _VIEWER_REVERSED:
        v0, v1, v2 = -v0, -v1, -v2
    l_specular = lights.specular
    for i in range(lights.point.shape[0]):
        u0, u1, u2, l0, l1, l2, distance, positional = _towards_light(lights, i, p0, p1, p2, flaws)
        n_dot_l = n0 * l0 + n1 * l1 + n2 * l2
        m0, m1, m2 = n0, n1, n2
        if flaws & _TWO_SIDE_ABS and n_dot_l < 0.0:      # the normal turned towards the light
            m0, m1, m2, n_dot_l = -n0, -n1, -n2, -n_dot_l
        cos_theta = _lambert(n_dot_l, flaws)
        power = 0.0
        t0, t1, t2 = s0, s1, s2
        lit = specular_lit and (l_specular[i, 0] != 0.0 or l_specular[i, 1] != 0.0
                                or l_specular[i, 2] != 0.0)
        if flaws & _THREE_PHONG:
            # three.js's highlight (refshade.lighting.three_phong_specular): no gate but n.l;
            # its Fresnel reflects at grazing angles even where the material's k_s = 0
            if n_dot_l > 0.0 and (l_specular[i, 0] != 0.0 or l_specular[i, 1] != 0.0
                                  or l_specular[i, 2] != 0.0):
                h0, h1, h2 = l0 + v0, l1 + v1, l2 + v2
                length = np.sqrt(h0 * h0 + h1 * h1 + h2 * h2)
                length = length if length > 0 else 1.0
                h0, h1, h2 = h0 / length, h1 / length, h2 / length
                n_dot_h = max(m0 * h0 + m1 * h1 + m2 * h2, 0.0)
                v_dot_h = max(v0 * h0 + v1 * h1 + v2 * h2, 0.0)
                power = n_dot_l * (shininess + 2.0) / 8.0 * n_dot_h ** shininess
                f = 2.0 ** ((_SCHLICK_A * v_dot_h + _SCHLICK_B) * v_dot_h)
                t0, t1, t2 = s0 * (1.0 - f) + f, s1 * (1.0 - f) + f, s2 * (1.0 - f) + f
        # (x + 0 s) is x: a term that cannot light is not computed (no power, no half vector)
        elif (n_dot_l > gate or flaws & _SPECULAR_NOT_GATED) and lit:
            if phong_model:
                cosine = _phong_specular(m0, m1, m2, l0, l1, l2, n_dot_l, v0, v1, v2)
            else:
                cosine = _blinn_specular(m0, m1, m2, l0, l1, l2, v0, v1, v2)
            power = _power(max(cosine, 0.0), shininess)
        factor = 1.0
        attenuated = False
        if positional and not (lights.attenuation[i, 0] == 1.0 and lights.attenuation[i, 1] == 0.0
                               and lights.attenuation[i, 2] == 0.0):
            factor = _attenuation(lights, i, distance)
            attenuated = True
        if lights.spot_cutoff[i] != 180.0:
            cone = _spot(lights, i, u0, u1, u2)
            factor = factor * cone if attenuated else cone
        c0 += factor * (a0 * lights.ambient[i, 0] + cos_theta * (d0 * lights.diffuse[i, 0])
                        + power * (t0 * l_specular[i, 0]))
        c1 += factor * (a1 * lights.ambient[i, 1] + cos_theta * (d1 * lights.diffuse[i, 1])
                        + power * (t1 * l_specular[i, 1]))
        c2 += factor * (a2 * lights.ambient[i, 2] + cos_theta * (d2 * lights.diffuse[i, 2])
                        + power * (t2 * l_specular[i, 2]))
    return (min(max(c0, 0.0), 1.0), min(max(c1, 0.0), 1.0), min(max(c2, 0.0), 1.0))


@numba.njit(cache=True, inline="always")
def _phong_at(w0: float, w1: float, w2: float, i0: int, i1: int, i2: int, row: int,
              back_face: bool, attributes: np.ndarray, front: MaterialArrays,
              back: MaterialArrays, colors: np.ndarray, slots_front: np.ndarray,
              slots_back: np.ndarray, lights: LightArrays, a_cs: np.ndarray,
              local_viewer: bool, phong_model: bool, gate: float,
              flaws: int) -> tuple[float, float, float]:  # pragma: no cover - compiled
    """:func:`refshade.shading.phong_shading` at one fragment of the triangle ``i0 i1 i2``
    with weights ``w``: position and normal interpolated, the normal renormalised (unless
    ``NORMAL_NOT_RENORMALISED``; reversed on a two-sided back face), the colour interpolated
    where GL_COLOR_MATERIAL tracks it (``slots_*``: per vertex, the slot bits), the
    equation evaluated."""
    q0 = w0 * attributes[i0, 0] + w1 * attributes[i1, 0] + w2 * attributes[i2, 0]
    q1 = w0 * attributes[i0, 1] + w1 * attributes[i1, 1] + w2 * attributes[i2, 1]
    q2 = w0 * attributes[i0, 2] + w1 * attributes[i1, 2] + w2 * attributes[i2, 2]
    q3 = w0 * attributes[i0, 3] + w1 * attributes[i1, 3] + w2 * attributes[i2, 3]
    q4 = w0 * attributes[i0, 4] + w1 * attributes[i1, 4] + w2 * attributes[i2, 4]
    q5 = w0 * attributes[i0, 5] + w1 * attributes[i1, 5] + w2 * attributes[i2, 5]
    length = 1.0
    if not flaws & _NORMAL_NOT_RENORMALISED:
        length = np.sqrt(q3 * q3 + q4 * q4 + q5 * q5)
        length = length if length > 0 else 1.0
    sign = -1.0 if back_face else 1.0
    r = g = b = 0.0
    tracked = 0
    if colors.shape[0] > 0:
        r = w0 * colors[i0, 0] + w1 * colors[i1, 0] + w2 * colors[i2, 0]
        g = w0 * colors[i0, 1] + w1 * colors[i1, 1] + w2 * colors[i2, 1]
        b = w0 * colors[i0, 2] + w1 * colors[i1, 2] + w2 * colors[i2, 2]
        tracked = (slots_back[i0] if back_face and not flaws & _TWO_SIDE_ABS
                   else slots_front[i0])
    side = flaws if back_face else flaws & ~_TWO_SIDE_ABS
    return _shade(q0, q1, q2, sign * (q3 / length), sign * (q4 / length), sign * (q5 / length),
                  back if back_face and not side & _TWO_SIDE_ABS else front, row, tracked,
                  r, g, b, lights, a_cs, local_viewer, phong_model, gate, side)


@numba.njit(cache=True, inline="always")
def _samples_shaded(at: np.ndarray, owner: np.ndarray) -> int:  # pragma: no cover - compiled
    """How many samples a pixel kernel shades: those of ``at``, or every sample of the band
    (``owner``) where ``at`` is empty. A value, not an ``if`` inside ``prange``'s bound."""
    return at.shape[0] if at.shape[0] else owner.shape[0]


@numba.njit(cache=True, inline="always")
def _sample_at(at: np.ndarray, q: int) -> np.int64:  # pragma: no cover - compiled
    """The band's sample of a pixel kernel's ``q``-th iteration, signed as ``at``'s are:
    ``prange`` counts unsigned, and numba unifies int64 with uint64 as float64, which made
    parfors give up and run the kernel on one thread."""
    return at[q] if at.shape[0] else np.int64(q)


@numba.njit(parallel=True, cache=True, nogil=True)
def _phong_pixels(at: np.ndarray, owner: np.ndarray, width: int, first_row: int, slot: np.ndarray,
                  planes: np.ndarray, origin: np.ndarray, use_back: np.ndarray, faces: np.ndarray,
                  material_ids: np.ndarray, clear: np.ndarray, image: np.ndarray,
                  attributes: np.ndarray, front: MaterialArrays, back: MaterialArrays,
                  colors: np.ndarray, slots_front: np.ndarray, slots_back: np.ndarray,
                  lights: LightArrays, a_cs: np.ndarray, local_viewer: bool, phong_model: bool,
                  gate: float, flaws: int) -> None:  # pragma: no cover - compiled
    """Phong shading straight into a band of the image: each pixel's owning set-up triangle
    (``owner``, -1 for none: the clear colour), its weights (:func:`_weights_at`) and
    :func:`_phong_at`, with no fragment arrays between; only the samples ``at`` (their
    indices in the band, written in that order), or every sample where ``at`` is empty."""
    for q in prange(_samples_shaded(at, owner)):
        p = _sample_at(at, q)
        t = owner[p]
        if t < 0:
            image[q, 0], image[q, 1], image[q, 2] = clear[0], clear[1], clear[2]
            continue
        w0, w1, w2 = _weights_at(planes, slot[t], p % width + 0.5, first_row + p // width + 0.5)
        f = origin[t]
        image[q, 0], image[q, 1], image[q, 2] = _phong_at(
            w0, w1, w2, faces[f, 0], faces[f, 1], faces[f, 2], material_ids[f], use_back[t],
            attributes, front, back, colors, slots_front, slots_back, lights, a_cs,
            local_viewer, phong_model, gate, flaws)


@numba.njit(parallel=True, cache=True, nogil=True)
def _points(p: np.ndarray, n: np.ndarray, material: np.ndarray, use_back: np.ndarray,
            front: MaterialArrays, back: MaterialArrays, lights: LightArrays, a_cs: np.ndarray,
            local_viewer: bool, phong_model: bool, gate: float,
            flaws: int) -> np.ndarray:  # pragma: no cover - compiled
    """The equation at given points and unit normals (the exact method's surface hits)."""
    count = p.shape[0]
    out = np.empty((count, 3))
    for f in prange(count):
        back_face = use_back[f]
        sign = -1.0 if back_face else 1.0
        side = flaws if back_face else flaws & ~_TWO_SIDE_ABS
        c = _shade(p[f, 0], p[f, 1], p[f, 2], sign * n[f, 0], sign * n[f, 1], sign * n[f, 2],
                   back if back_face and not side & _TWO_SIDE_ABS else front, material[f], 0,
                   0.0, 0.0, 0.0, lights, a_cs, local_viewer, phong_model, gate, side)
        out[f, 0], out[f, 1], out[f, 2] = c
    return out


# -- rasterisation kernels -----------------------------------------------------------------


@numba.njit(parallel=True, cache=True, nogil=True)
def _owners(a: np.ndarray, b: np.ndarray, c: np.ndarray, box: np.ndarray, planes: np.ndarray,
            width: int, first_row: int, rows: int, tile_rows: int,
            subpixel: int, depth_levels: float) -> np.ndarray:  # pragma: no cover - compiled
    """The set-up triangle owning each pixel of rows ``first_row .. first_row + rows - 1``
    (-1: none), flat from ``first_row``: :func:`refshade._raster.rasterize`'s row spans and
    depth test, per tile.

    ``a, b, c`` (T, 3) int64 edge functions, ``box`` (4, T) the bounding boxes, ``planes``
    (T, 3) the depth planes ``z = z0 + dz/dx px + dz/dy py``; ``subpixel`` the steps per
    pixel of the snapped coordinates (:data:`refshade._raster.SUBPIXEL`); ``depth_levels``
    > 0 compares ``rint(z levels)``, a fixed-point depth buffer (OpenGL 2.1 section 2.11.1).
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
                    if depth_levels > 0.0:
                        z = np.floor(z * depth_levels + 0.5)
                    if z < depth[base + px]:
                        depth[base + px] = z
                        owner[base + px] = t
    return owner


@numba.njit(cache=True, nogil=True, inline="always")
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


@numba.njit(cache=True, inline="always")
def _blend_at(w0: float, w1: float, w2: float, i0: int, i1: int, i2: int, lit: np.ndarray,
              k: int, clamp: bool) -> float:  # pragma: no cover - compiled
    """Channel ``k`` of Gouraud's weighted sum of three lit vertices (OpenGL 2.1 eq. 3.8),
    clamped to [0, 1] with ``clamp``."""
    v = w0 * lit[i0, k] + w1 * lit[i1, k] + w2 * lit[i2, k]
    return min(max(v, 0.0), 1.0) if clamp else v


@numba.njit(parallel=True, cache=True, nogil=True)
def _gouraud_pixels(at: np.ndarray, owner: np.ndarray, width: int, first_row: int, slot: np.ndarray,
                    planes: np.ndarray, origin: np.ndarray, use_back: np.ndarray,
                    faces: np.ndarray, lit_front: np.ndarray, lit_back: np.ndarray, clamp: bool,
                    clear: np.ndarray, image: np.ndarray) -> None:  # pragma: no cover - compiled
    """Gouraud's blend straight into a band of the image (see :func:`_phong_pixels`);
    ``lit_front`` / ``lit_back`` the lit vertices of either side."""
    for q in prange(_samples_shaded(at, owner)):
        p = _sample_at(at, q)
        t = owner[p]
        if t < 0:
            image[q, 0], image[q, 1], image[q, 2] = clear[0], clear[1], clear[2]
            continue
        w0, w1, w2 = _weights_at(planes, slot[t], p % width + 0.5, first_row + p // width + 0.5)
        f = origin[t]
        lit = lit_back if use_back[t] else lit_front
        for k in range(3):
            image[q, k] = _blend_at(w0, w1, w2, faces[f, 0], faces[f, 1], faces[f, 2], lit, k, clamp)


@numba.njit(parallel=True, cache=True, nogil=True)
def _flat_pixels(at: np.ndarray, owner: np.ndarray, origin: np.ndarray, use_back: np.ndarray,
                 colour_front: np.ndarray, colour_back: np.ndarray, clear: np.ndarray,
                 image: np.ndarray) -> None:  # pragma: no cover - compiled
    """Constant shading straight into a band of the image: the owning face's colour."""
    for q in prange(_samples_shaded(at, owner)):
        p = _sample_at(at, q)
        t = owner[p]
        if t < 0:
            image[q, 0], image[q, 1], image[q, 2] = clear[0], clear[1], clear[2]
            continue
        colour = colour_back if use_back[t] else colour_front
        f = origin[t]
        image[q, 0], image[q, 1], image[q, 2] = colour[f, 0], colour[f, 1], colour[f, 2]


@numba.njit(cache=True, nogil=True)
def _owned(owner: np.ndarray, triangles: int) -> np.ndarray:  # pragma: no cover - compiled
    """Which set-up triangles own at least one pixel."""
    owns = np.zeros(triangles, dtype=np.bool_)
    for p in range(owner.shape[0]):
        if owner[p] >= 0:
            owns[owner[p]] = True
    return owns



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



# -- triangle set-up: refshade._raster.clip_to_window and setup_triangles, per triangle --

@numba.njit(parallel=True, cache=True, nogil=True, inline="always")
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
          subpixel: int) -> tuple[float, float, float, np.int64, np.int64]:  # pragma: no cover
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



def kernels() -> dict[str, CPUDispatcher]:
    """Every kernel that Python calls or that a kernel calls, by name (the
    ``inline="always"`` ones are compiled into their callers); ``compile_engine`` is tested
    to have compiled each."""
    from . import numba_rays

    found = {}
    for module in (globals(), vars(numba_rays)):
        for name, value in module.items():
            if (isinstance(value, CPUDispatcher)
                    and value.targetoptions.get("inline") != "always"):  # inlined into others
                found[f"{module['__name__']}.{name}"] = value
    return found
