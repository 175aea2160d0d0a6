"""The illumination equations, one function per term, on arrays of any leading shape.

Symbols follow OpenGL 2.1, section 2.14.1 ("Lighting"), whose equation is

    c = e_cm + a_cm a_cs
        + sum_i att_i spot_i [a_cm a_cli + (n (.) VP_i) d_cm d_cli + f_i (n (.) h_i)^s_rm s_cm s_cli]

with ``u (.) v = max(u . v, 0)``, and the lecture's ("Megvilágítás", "Tükröző
visszaverődés"), whose symbols map as a_cm = k_a O_d, d_cm = k_d O_d, s_cm = k_s,
s_rm = n, d_cli = s_cli = I_p, a_cs = I_a, att_i = f_att.

Vectors are unit vectors in one common frame (refshade uses eye space, as OpenGL
does): ``n`` the surface normal, ``l`` the vector from the point towards the light
(OpenGL's VP), ``v`` the vector from the point towards the viewer. Colours are
arrays whose last axis holds the channels; all functions broadcast.

References
----------
.. [GL21] M. Segal, K. Akeley: The OpenGL Graphics System, A Specification,
   version 2.1 (2006), section 2.14.1 and table 6.9-6.11.
.. [LEC] The lecture, ``shared/spec/lecture.md`` (slides on illumination, specular
   reflection and OpenGL lights).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .engines.records import Flaw

__all__ = [
    "normalize", "dot", "emission", "global_ambient", "light_ambient", "lambert",
    "attenuation", "spot", "half_vector", "reflect", "blinn_specular", "phong_specular",
    "SurfaceMaterial", "EyeLight", "shade",
]

ATTENUATION_FLOOR = 1e-30
"""Smallest attenuation denominator used: a light on the surface with k_c = 0 gives
a huge but finite factor (the lit result is clamped) instead of inf or NaN."""


def dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Dot product over the last axis, broadcasting the leading ones.

    Summed left to right, ``(a_0 b_0 + a_1 b_1) + a_2 b_2``, on every machine: NumPy's
    ``einsum`` and ``matmul`` order (or fuse) the terms by the CPU's vector width, which
    would make the oracle's last bits, and so its rounding ties, depend on the machine.
    """
    a, b = np.asarray(a), np.asarray(b)
    total = a[..., 0] * b[..., 0]
    for k in range(1, max(a.shape[-1], b.shape[-1])):
        total = total + a[..., k] * b[..., k]
    return total


def normalize(v: np.ndarray) -> np.ndarray:
    """``v / |v|`` over the last axis; the zero vector stays zero (never NaN)."""
    v = np.asarray(v, dtype=np.result_type(v, np.float32))
    length = np.sqrt(dot(v, v))[..., None]
    return v / np.where(length > 0, length, 1)


def emission(e_cm: np.ndarray) -> np.ndarray:
    """Self-luminous term: ``I = k_i`` [LEC a], ``e_cm`` [GL21 2.14.1].

    Independent of position, normal and lights.
    """
    return np.asarray(e_cm)


def global_ambient(a_cm: np.ndarray, a_cs: np.ndarray) -> np.ndarray:
    """Scene ambient: ``a_cm * a_cs`` [GL21 2.14.1]; the lecture's ``I_a k_a O_d`` [LEC b].

    Parameters
    ----------
    a_cm : material ambient reflectance (lecture ``k_a O_d``)
    a_cs : glLightModel GL_LIGHT_MODEL_AMBIENT (lecture ``I_a``)
    """
    return np.multiply(a_cm, a_cs)


def light_ambient(a_cm: np.ndarray, a_cli: np.ndarray) -> np.ndarray:
    """Ambient light of light i: ``a_cm * a_cli`` [GL21 2.14.1].

    Scaled by ``att_i * spot_i`` like the rest of the light's contribution.
    """
    return np.multiply(a_cm, a_cli)


def lambert(n: np.ndarray, l: np.ndarray, d_cm: np.ndarray, d_cli: np.ndarray, *,
            clamped: bool = True) -> np.ndarray:
    """Lambert diffuse reflection: ``(n (.) l) d_cm d_cli`` [GL21 2.14.1].

    The lecture's ``I_p k_d O_d cos(theta) = I_p k_d O_d (N . L)`` [LEC c], with
    the cosine clamped at 0 (no light from behind the surface).

    Parameters
    ----------
    n, l : (..., 3) unit normal and unit vector towards the light
    d_cm, d_cli : (..., C) material diffuse and light diffuse colour
    clamped : False for the diagnosis's ``LAMBERT_NOT_CLAMPED`` (lights behind darken)
    """
    cos_theta = np.maximum(dot(n, l), 0.0) if clamped else dot(n, l)
    return cos_theta[..., None] * np.multiply(d_cm, d_cli)


def attenuation(d: np.ndarray, k_c: float, k_l: float, k_q: float) -> np.ndarray:
    """Distance attenuation ``att = 1 / (k_c + k_l d + k_q d^2)`` [GL21 2.14.1].

    The lecture's ``f_att = 1 / d_L^2`` [LEC, "ambient and diffuse together"] is
    ``(k_c, k_l, k_q) = (0, 0, 1)``. The denominator is floored at
    :data:`ATTENUATION_FLOOR`, so that ``d -> 0`` with ``k_c = 0`` stays finite.

    Parameters
    ----------
    d : (...) distance from the point to the light
    """
    # a zero factor contributes nothing even where d is huge (0 * inf would be NaN)
    denominator = k_c + (k_l * d if k_l else 0.0) + (k_q * np.square(d) if k_q else 0.0)
    return 1.0 / np.maximum(denominator, ATTENUATION_FLOOR)


def spot(l: np.ndarray, s: np.ndarray, cutoff: float, exponent: float) -> np.ndarray:
    """Spotlight factor [GL21 2.14.1]: ``(-l . s)^exponent`` inside the cone, 0 outside.

    Inside means ``-l . s >= cos(cutoff)`` (the specification's inequality; Mesa
    tests the strict one, which differs only for a point exactly on the cone).
    ``cutoff = 180`` is no spot: the factor is 1 everywhere.

    Parameters
    ----------
    l : (..., 3) unit vector from the point towards the light
    s : (3,) or (..., 3) unit spot direction (GL_SPOT_DIRECTION, normalised)
    cutoff : degrees, 0..90 or 180
    exponent : 0..128
    """
    if cutoff == 180.0:
        return np.ones(np.shape(l)[:-1])
    cos_spot = -dot(l, s)
    inside = cos_spot >= spot_cos_cutoff(cutoff)
    return np.where(inside, np.power(np.maximum(cos_spot, 0.0), exponent), 0.0)


def spot_cos_cutoff(cutoff: float) -> float:
    """``cos(cutoff)`` of a spot cone; cos(radians(90)) is 6e-17, not 0, and a point exactly
    on a 90 degree cone must be inside."""
    return 0.0 if cutoff == 90.0 else float(np.cos(np.radians(cutoff)))


def half_vector(l: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Blinn's half vector ``h = normalize(l + v)`` [GL21 2.14.1, h_i = VP_i + VP_e]."""
    return normalize(np.add(l, v))


def reflect(l: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Mirror direction of ``l`` about ``n``: ``R = 2 (N . L) N - L`` [LEC, Phong's model]."""
    return 2.0 * dot(n, l)[..., None] * n - l


def _gated_power(cosine: np.ndarray, n_dot_l: np.ndarray, exponent: np.ndarray | float,
                 s_cm: np.ndarray, s_cli: np.ndarray, gated: bool = True,
                 gate: float = 0.0) -> np.ndarray:
    """``f (cosine (.) 1)^exponent s_cm s_cli`` with ``f = (n . l > gate)`` (1 everywhere
    unless ``gated``), exponent broadcast."""
    power = np.power(np.maximum(cosine, 0.0), exponent)
    if gated:
        power = np.where(n_dot_l > gate, power, 0.0)
    return power[..., None] * np.multiply(s_cm, s_cli)


def blinn_specular(n: np.ndarray, l: np.ndarray, v: np.ndarray, s_cm: np.ndarray,
                   s_cli: np.ndarray, s_rm: np.ndarray | float, *, gated: bool = True,
                   gate: float = 0.0) -> np.ndarray:
    """OpenGL's specular term ``f_i (n (.) h_i)^s_rm s_cm s_cli`` [GL21 2.14.1].

    ``f_i = 1`` where ``n . l > 0`` and 0 elsewhere, so that a light behind the
    surface makes no highlight. ``s_rm = 0`` gives the full product ``s_cm s_cli``
    wherever ``n . l > 0`` (``0^0 = 1``), as the specification says.

    Parameters
    ----------
    n, l, v : (..., 3) unit normal, towards the light, towards the viewer
        (``(0, 0, 1)`` for OpenGL's infinite viewer)
    s_cm, s_cli : (..., C) material and light specular colour
    s_rm : (...) or scalar shininess
    gated : False for the diagnosis's ``SPECULAR_NOT_GATED`` (``f_i = 1`` everywhere)
    gate : ``f_i = (n . l > gate)``: 0 as specified, or the conformance envelope's
        ``+-GATE_PRECISION`` (:data:`refshade.verify.envelope.GATE_PRECISION`)
    """
    return _gated_power(dot(n, half_vector(l, v)), dot(n, l), s_rm, s_cm, s_cli, gated, gate)


def phong_specular(n: np.ndarray, l: np.ndarray, v: np.ndarray, s_cm: np.ndarray,
                   s_cli: np.ndarray, s_rm: np.ndarray | float, *, gated: bool = True,
                   gate: float = 0.0) -> np.ndarray:
    """The lecture's Phong specular term ``k_s (R . V)^n I_p`` [LEC, "Phong's model"].

    ``W(theta) = k_s`` (optionally coloured, ``s_cm``); ``R`` is ``l`` mirrored
    about ``n`` (:func:`reflect`). Gated by ``n . l > 0`` like :func:`blinn_specular`,
    so that both models light the same set of points (``gate`` as there).
    """
    return _gated_power(dot(reflect(l, n), v), dot(n, l), s_rm, s_cm, s_cli, gated, gate)


SCHLICK_EXP2 = (-5.55473, -6.98316)
"""three.js's F_Schlick: ``2^((a v.h + b) v.h)`` for Schlick's ``(1 - v.h)^5`` (the
spherical-Gaussian fit of Epic's SIGGRAPH 2013 notes), ``(a, b)``."""


def three_phong_specular(n: np.ndarray, l: np.ndarray, v: np.ndarray, s_cm: np.ndarray,
                         s_cli: np.ndarray, s_rm: np.ndarray | float) -> np.ndarray:
    """three.js's MeshPhongMaterial highlight, the light's intensity multiplied by pi as
    for its Lambert to equal OpenGL's (three.js r150+, ``bsdfs.glsl.js`` BRDF_BlinnPhong and
    ``lights_phong_pars_fragment.glsl.js`` RE_Direct_BlinnPhong):
    ``pi (n (.) l) E F (1/4) (s/2 + 1)/pi (n (.) h)^s = (n (.) l) F (s + 2)/8 (n (.) h)^s E``,
    ``F = s_cm (1 - f) + f``, ``f = 2^((-5.55473 v.h - 6.98316) v.h)`` (F_Schlick with
    f90 = 1), ``h = normalize(l + v)``, ``v.h`` and ``n.h`` clamped at 0, ``E = s_cli``: a
    normalised Blinn-Phong with Fresnel, in place of OpenGL's ``f_i (n (.) h)^s s_cm s_cli``
    (2.14.1). No separate gate: ``n (.) l`` is 0 where the light is behind."""
    h = half_vector(l, v)
    n_dot_l = np.maximum(dot(n, l), 0.0)
    v_dot_h = np.maximum(dot(v, h), 0.0)
    a, b = SCHLICK_EXP2
    f = np.exp2((a * v_dot_h + b) * v_dot_h)[..., None]
    fresnel = np.multiply(s_cm, 1.0 - f) + f
    lobe = n_dot_l * (np.asarray(s_rm) + 2.0) / 8.0 * np.power(np.maximum(dot(n, h), 0.0), s_rm)
    return lobe[..., None] * fresnel * s_cli


@dataclass(frozen=True)
class SurfaceMaterial:
    """Material colours at a set of points, broadcastable to the points' shape.

    ``ambient``, ``diffuse``, ``specular``, ``emission``: (..., 3) RGB;
    ``shininess``: (...). Built per pixel or per vertex by the shading methods.
    """

    ambient: np.ndarray
    diffuse: np.ndarray
    specular: np.ndarray
    emission: np.ndarray
    shininess: np.ndarray
    color_indexes: np.ndarray | None = None      # (..., 3), for colour-index lighting


@dataclass(frozen=True)
class EyeLight:
    """One light in eye coordinates with RGB colours (see :class:`refshade.Light`)."""

    position: np.ndarray          # (4,), w = 0 directional
    ambient: np.ndarray           # (3,)
    diffuse: np.ndarray
    specular: np.ndarray
    spot_direction: np.ndarray    # (3,) unit
    spot_exponent: float
    spot_cutoff: float
    attenuation: tuple[float, float, float]

    @property
    def is_positional(self) -> bool:
        return self.position[3] != 0.0


def towards_light(light: EyeLight, p: np.ndarray,
                  normalised: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
    """``VP_pli`` [GL21 2.14.1], the unit vector from points ``p`` to the light (not divided
    by its length unless ``normalised``: the diagnosis's ``LIGHT_VECTOR_NOT_NORMALISED``), and
    the distance (``None`` for a directional light, which has none)."""
    if not light.is_positional:
        return normalize(light.position[:3]).astype(p.dtype), None
    to_light = light.position[:3] / light.position[3] - p
    d = np.sqrt(dot(to_light, to_light))
    if not normalised:
        return to_light, d
    return to_light / np.where(d > 0, d, 1)[..., None], d


def attenuation_and_spot(light: EyeLight, l: np.ndarray, d: np.ndarray | None) -> np.ndarray | None:
    """``att_i * spot_i`` [GL21 2.14.1] at points whose light vector is ``l`` and distance
    ``d``; ``None`` where both are 1 (no work for the common case)."""
    factor = None
    if d is not None and light.attenuation != (1.0, 0.0, 0.0):
        factor = attenuation(d, *light.attenuation)
    if light.spot_cutoff != 180.0:
        s = spot(l, light.spot_direction, light.spot_cutoff, light.spot_exponent)
        factor = s if factor is None else factor * s
    return factor


def shade(p: np.ndarray, n: np.ndarray, material: SurfaceMaterial,
          lights: Sequence[EyeLight], a_cs: np.ndarray, *, local_viewer: bool = False,
          specular_model: str = "blinn", clamp: bool = True, flaws: int = 0,
          gate: float = 0.0) -> np.ndarray:
    """The whole equation of [GL21 2.14.1] at points ``p`` with normals ``n``, eye space.

    Only the terms the inputs can make non-zero are evaluated: no power without a
    specular material and light, no distance for a directional light, no
    attenuation for ``k = (1, 0, 0)``, no spot factor for a cutoff of 180.

    Parameters
    ----------
    p, n : (..., 3) eye-space positions and unit normals (reversed by the caller
        for back faces under two-sided lighting)
    material : SurfaceMaterial
    lights : up to eight :class:`EyeLight`
    a_cs : (3,) global ambient (glLightModel GL_LIGHT_MODEL_AMBIENT)
    local_viewer : the viewer at the eye (GL_LIGHT_MODEL_LOCAL_VIEWER) instead of
        at infinity along +z
    specular_model : ``"blinn"`` (OpenGL, (N.H)^s) or ``"phong"`` (lecture, (R.V)^n)
    clamp : clamp the result to [0, 1] as OpenGL does
    flaws : :class:`refshade.engines.records.Flaw` switches, each one step of the equation
        done wrong (the diagnosis's equation mistakes); 0 is the specification's equation
    gate : the highlight's gate ``f_i = (n . l > gate)``: 0 as specified; a choice of the
        shading pass (the conformance envelope decides it to OpenGL's precision either way),
        not a mistake

    Returns
    -------
    (..., 3) colour.
    """
    specular_term = {"blinn": blinn_specular, "phong": phong_specular}[specular_model]
    flaws = Flaw(flaws)
    s_cm = (np.multiply(material.specular, material.diffuse) if flaws & Flaw.SPECULAR_TIMES_DIFFUSE
            else material.specular)
    c = emission(material.emission) + global_ambient(material.ambient, a_cs)
    c = np.broadcast_to(c, np.shape(p)[:-1] + (3,)).copy()
    has = {k: bool(np.any(getattr(material, k))) for k in ("ambient", "diffuse")}
    has["specular"] = bool(np.any(s_cm))
    v = normalize(-p) if local_viewer else np.array([0.0, 0.0, 1.0], dtype=p.dtype)
    if flaws & Flaw.VIEWER_REVERSED:
        v = -v
    for light in lights:
        use_ambient = has["ambient"] and np.any(light.ambient)
        use_diffuse = has["diffuse"] and np.any(light.diffuse)
        use_specular = has["specular"] and np.any(light.specular)
        if not (use_ambient or use_diffuse or use_specular):
            continue
        l, d = towards_light(light, p)
        lit_by = (towards_light(light, p, normalised=False)[0]
                  if flaws & Flaw.LIGHT_VECTOR_NOT_NORMALISED and light.is_positional else l)
        term = np.zeros_like(c)
        n_lit = n
        if flaws & Flaw.TWO_SIDE_ABS:         # the normal turned towards the light: |n . l|
            n_lit = n * np.where(dot(n, lit_by) < 0.0, -1.0, 1.0)[..., None]
        if use_ambient:
            term += light_ambient(material.ambient, light.ambient)
        if use_diffuse:
            term += lambert(n_lit, lit_by, material.diffuse, light.diffuse,
                            clamped=not flaws & Flaw.LAMBERT_NOT_CLAMPED)
        if flaws & Flaw.THREE_PHONG and np.any(light.specular):
            # its Fresnel reflects at grazing angles even where k_s = 0
            term += three_phong_specular(n_lit, lit_by, v, s_cm, light.specular,
                                         material.shininess)
        elif use_specular:
            term += specular_term(n_lit, lit_by, v, s_cm, light.specular, material.shininess,
                                  gated=not flaws & Flaw.SPECULAR_NOT_GATED,
                                  gate=gate)
        factor = attenuation_and_spot(light, l, d)
        c += term if factor is None else factor[..., None] * term
    return np.clip(c, 0.0, 1.0) if clamp else c
