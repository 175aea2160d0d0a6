"""Colour-index lighting: OpenGL's lighting for colour-index visuals.

A colour-index framebuffer holds an index into a colour map, not a colour. OpenGL 2.1,
section 2.14.5 ("Color Index Lighting") lights such a surface with the geometry of RGBA
lighting (the same light vectors, attenuation, spot factors and specular power) but with
scalar light intensities and three material indices instead of colours:

    d_li = lum(diffuse of light i),  s_li = lum(specular of light i),
    lum(c) = 0.30 R + 0.59 G + 0.11 B
    d = sum_i att_i spot_i d_li (n (.) VP_pli)
    s = sum_i att_i spot_i s_li f_i (n (.) h_i)^s_rm,   s' = min(s, 1)
    c = a_m + d (1 - s') (d_m - a_m) + s' (s_m - a_m)
    index = min(c, s_m)

with ``(a_m, d_m, s_m)`` the material's GL_COLOR_INDEXES (initially 0, 1, 1). Ambient
light, emission and the RGBA material colours play no part (ambient is "incorporated
into a_m"); glColorMaterial has no effect. The final index is clamped to ``s_m`` only.
A colour map ramp from index ``a_m`` (unlit) to ``s_m`` (the full highlight) is how such
a surface was displayed; :func:`palette_colors` maps indices through one.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .lighting import EyeLight, attenuation_and_spot, dot, half_vector, normalize, reflect, towards_light

LUMINANCE_WEIGHTS = np.array([0.30, 0.59, 0.11])
"""The weights of OpenGL 2.1 section 2.14.5 (NTSC luma), applied to linear light colours."""


def luminance(c: np.ndarray) -> np.ndarray:
    """``lum(c) = 0.30 R + 0.59 G + 0.11 B`` [GL21 2.14.5] over the last axis (RGB or RGBA)."""
    return dot(np.asarray(c, dtype=np.float64)[..., :3], LUMINANCE_WEIGHTS)


def color_index(p: np.ndarray, n: np.ndarray, color_indexes: np.ndarray, shininess: np.ndarray,
                lights: Sequence[EyeLight], *, local_viewer: bool = False,
                specular_model: str = "blinn") -> np.ndarray:
    """The lit colour index at eye-space points ``p`` with unit normals ``n`` [GL21 2.14.5].

    Parameters
    ----------
    p, n : (..., 3)
    color_indexes : (..., 3) the material's ``(a_m, d_m, s_m)``
    shininess : (...) ``s_rm``
    lights : the eye-space lights (their diffuse and specular enter by luminance)
    local_viewer, specular_model : as for :func:`refshade.lighting.shade`; ``"phong"``
        replaces ``n . h`` by the lecture's ``R . V`` as in RGBA lighting

    Returns
    -------
    (...) float index, ``min(c, s_m)`` (not rounded: the framebuffer's fixed-point
    conversion and the colour map's lookup come after).
    """
    a_m, d_m, s_m = (np.asarray(color_indexes, dtype=np.float64)[..., k] for k in range(3))
    d = np.zeros(np.shape(p)[:-1])
    s = np.zeros(np.shape(p)[:-1])
    v = normalize(-p) if local_viewer else np.array([0.0, 0.0, 1.0])
    for light in lights:
        d_l, s_l = float(luminance(light.diffuse)), float(luminance(light.specular))
        if not (d_l or s_l):
            continue
        l, distance = towards_light(light, p)
        factor = attenuation_and_spot(light, l, distance)
        n_dot_l = dot(n, l)
        diffuse = d_l * np.maximum(n_dot_l, 0.0)
        specular = np.zeros_like(diffuse)
        if s_l:
            cosine = dot(n, half_vector(l, v)) if specular_model == "blinn" else dot(reflect(l, n), v)
            specular = s_l * np.where(n_dot_l > 0.0,
                                      np.power(np.maximum(cosine, 0.0), shininess), 0.0)
        d += diffuse if factor is None else factor * diffuse
        s += specular if factor is None else factor * specular
    s_prime = np.minimum(s, 1.0)
    c = a_m + d * (1.0 - s_prime) * (d_m - a_m) + s_prime * (s_m - a_m)
    return np.minimum(c, s_m)


def palette_colors(index: np.ndarray, palette: np.ndarray | None, top: float) -> np.ndarray:
    """RGB colours of colour indices, for viewing an index image.

    With a ``palette`` (K, 3), the colour map of a colour-index visual: entry
    ``floor(index)`` (the integer part, as the framebuffer keeps it [GL21 2.14.9 and
    4.1]), clamped to the table. Without one, a continuous grey ramp from 0 (black) to
    ``top`` (white), the usual way of showing a lit index range ``a_m .. s_m``.

    Returns
    -------
    (..., 3) float in [0, 1]
    """
    index = np.asarray(index, dtype=np.float64)
    if palette is None:
        grey = np.clip(index / top, 0.0, 1.0) if top > 0 else np.zeros_like(index)
        return np.repeat(grey[..., None], 3, axis=-1)
    table = np.asarray(palette, dtype=np.float64)
    entry = np.clip(np.floor(index), 0, len(table) - 1).astype(np.int64)
    return np.clip(table[entry], 0.0, 1.0)
