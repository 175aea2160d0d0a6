"""The classic shading mistakes, each rendered by refshade, and the split onto the terms.

:func:`variants` renders the scene as each mistake would show it, so that
:func:`diagnose` can rank them by how much of a difference each explains. Three kinds:

* scene mistakes, the scene rendered with one setting wrong (the viewer, the specular
  model, the ambient, attenuation or spot ignored, per-vertex lighting, face normals,
  one-sided lighting);
* equation mistakes, the equation evaluated at refshade's own surface points and
  interpolated normals with one step wrong (no ``n . l > 0`` gate on the highlight, the
  interpolated normal or the light vector not normalised, Lambert not clamped, the
  highlight tinted by the diffuse colour); each term still comes from
  :mod:`refshade.lighting`;
* image mistakes, the right image written wrongly (sRGB or gamma 2.2 encoded, R and B
  swapped, upside down, sampled at pixel corners instead of centres).

:func:`term_split` fits the difference, by least squares, as a combination of the
images of each term alone (emission, global ambient, and each light's ambient, diffuse
and specular), so that a difference reads "light 1 specular x 0.80".
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._exact import trace
from .._pipeline import eye_lights, local_viewer, rasterize_scene, render, with_overrides
from .._progress import shares
from ..lighting import (
    attenuation,
    blinn_specular,
    dot,
    emission,
    global_ambient,
    half_vector,
    lambert,
    light_ambient,
    normalize,
    phong_specular,
    reflect,
    spot,
)
from ..material import Material, only_term
from ..scene import Light, Scene
from ..shading import MaterialTable
from ..shapes import SHAPES
from ..transforms import look_at

MISTAKES = ("specular-not-gated", "normal-not-renormalised", "light-vector-not-normalised",
            "viewer-swapped", "srgb-encoded", "gamma-2.2", "ambient-missing",
            "lambert-not-clamped", "specular-times-diffuse", "phong-blinn-swapped",
            "attenuation-ignored", "spot-ignored", "per-vertex-lighting", "flat-normals",
            "two-side-ignored", "channels-swapped", "flipped-vertically", "half-pixel-shift")
"""The ids of the catalogue (tools rely on them)."""

DESCRIPTIONS = {
    "specular-not-gated": "the highlight is not switched off where n.l <= 0",
    "normal-not-renormalised": "the interpolated normal is used without normalising it",
    "light-vector-not-normalised": "the vector to a positional light is used unnormalised",
    "viewer-swapped": "local and infinite viewer swapped (GL_LIGHT_MODEL_LOCAL_VIEWER)",
    "srgb-encoded": "the linear colour written sRGB-encoded (IEC 61966-2-1)",
    "gamma-2.2": "the linear colour written as c^(1/2.2)",
    "ambient-missing": "no ambient term (global and per light)",
    "lambert-not-clamped": "n.l not clamped at 0: lights behind the surface darken it",
    "specular-times-diffuse": "the highlight multiplied by the diffuse colour",
    "phong-blinn-swapped": "(R.V)^n and (N.H)^s swapped",
    "attenuation-ignored": "positional lights not attenuated with distance",
    "spot-ignored": "spot lights lit as point lights (cone and exponent ignored)",
    "per-vertex-lighting": "lit per vertex (Gouraud) where per-pixel lighting is asked",
    "flat-normals": "each polygon lit with its own face normal",
    "two-side-ignored": "back faces lit with the front material (two-sided lighting off)",
    "channels-swapped": "red and blue swapped (BGR)",
    "flipped-vertically": "rows written bottom to top",
    "half-pixel-shift": "pixels sampled at their corners instead of their centres",
}

Image = np.ndarray


def _replace_lights(scene: Scene, change: Callable[[Light], dict[str, Any]]) -> Scene:
    return dataclasses.replace(scene, lights=tuple(dataclasses.replace(light, **change(light))
                                                   for light in scene.lights))


def _scene_variant(scene: Scene, mistake: str) -> Scene | None:
    """The scene with one setting wrong, or None when the mistake cannot show in it."""
    sh, lm = scene.shading, scene.light_model
    if mistake == "viewer-swapped":
        return dataclasses.replace(scene, light_model=dataclasses.replace(
            lm, local_viewer=not lm.local_viewer))
    if mistake == "ambient-missing":
        black = (0.0, 0.0, 0.0, 1.0)
        return _replace_lights(dataclasses.replace(scene, light_model=dataclasses.replace(
            lm, ambient=black)), lambda light: {"ambient": black})
    if mistake == "phong-blinn-swapped":
        return with_overrides(scene, specular="phong" if sh.specular == "blinn" else "blinn")
    if mistake == "attenuation-ignored":
        if not any(light.is_attenuated for light in scene.lights):
            return None
        return _replace_lights(scene, lambda light: {"constant_attenuation": 1.0,
                                                     "linear_attenuation": 0.0,
                                                     "quadratic_attenuation": 0.0})
    if mistake == "spot-ignored":
        if not any(light.is_spot for light in scene.lights):
            return None
        return _replace_lights(scene, lambda light: {"spot_cutoff": 180.0})
    if mistake == "per-vertex-lighting":
        return with_overrides(scene, method="gouraud") if sh.method in ("phong", "exact") else None
    if mistake == "flat-normals":
        return with_overrides(scene, method="flat", flat="polygon") if sh.method != "flat" else None
    if mistake == "two-side-ignored":
        return dataclasses.replace(scene, light_model=dataclasses.replace(
            lm, two_side=False)) if lm.two_side else None
    raise KeyError(mistake)


SCENE_MISTAKES = ("viewer-swapped", "ambient-missing", "phong-blinn-swapped", "attenuation-ignored",
                  "spot-ignored", "per-vertex-lighting", "flat-normals", "two-side-ignored")
EQUATION_MISTAKES = ("specular-not-gated", "normal-not-renormalised", "light-vector-not-normalised",
                     "lambert-not-clamped", "specular-times-diffuse")
IMAGE_MISTAKES = ("srgb-encoded", "gamma-2.2", "channels-swapped", "flipped-vertically",
                  "half-pixel-shift")


# -- equation mistakes: the equation at refshade's surface points, one step wrong ----------

@dataclass
class SurfacePoints:
    """Every sample's eye-space point, raw interpolated normal, material and side."""

    pixel: np.ndarray         # (K,) flat sample index
    p: np.ndarray             # (K, 3)
    n: np.ndarray             # (K, 3), not normalised (exact: unit)
    material: np.ndarray      # (K,) index into the tables
    front: np.ndarray         # (K,) bool
    tables: tuple[MaterialTable, MaterialTable]
    width: int
    height: int


def surface_points(scene: Scene) -> SurfacePoints:
    """refshade's own geometry at every sample: rasterised (interpolated, perspective-correct)
    or, for the exact method, the ray-cast hits."""
    ss = scene.shading.supersample
    width, height = scene.image.width * ss, scene.image.height * ss
    if scene.shading.method == "exact":
        hit, p, n, front, material, tables = trace(scene, width, height)
        return SurfacePoints(np.flatnonzero(hit), p, n, material, front, tables, width, height)
    data, fragments = rasterize_scene(scene, width, height)
    corners = data.faces[fragments.face]
    w = fragments.weights
    p = np.einsum("ki,kic->kc", w, data.positions[corners])
    n = np.einsum("ki,kic->kc", w, data.normals[corners])
    return SurfacePoints(fragments.pixel, p, n, data.material_ids[fragments.face], fragments.front,
                         (data.front, data.back), width, height)


def mistaken_colour(scene: Scene, points: SurfacePoints, mistake: str) -> np.ndarray:
    """The colour at ``points`` with ``mistake`` made (OpenGL 2.1, 2.14.1, otherwise right)."""
    lights = eye_lights(scene, look_at(scene.camera.eye, scene.camera.target, scene.camera.up))
    two_side = scene.light_model.two_side
    use_back = ~points.front if two_side else np.zeros(len(points.p), dtype=bool)
    front, back = points.tables
    ids = points.material
    m = {k: np.where(use_back[:, None], getattr(back, k)[ids], getattr(front, k)[ids])
         for k in ("ambient", "diffuse", "specular", "emission")}
    shininess = np.where(use_back, back.shininess[ids], front.shininess[ids])
    raw = np.where(use_back[:, None], -points.n, points.n)
    n = raw if mistake == "normal-not-renormalised" else normalize(raw)
    p = points.p
    v = normalize(-p) if local_viewer(scene) else np.array([0.0, 0.0, 1.0])
    s_cm = m["specular"] * m["diffuse"] if mistake == "specular-times-diffuse" else m["specular"]
    c = emission(m["emission"]) + global_ambient(m["ambient"],
                                                 np.asarray(scene.light_model.ambient[:3]))
    for light in lights:
        if light.is_positional:
            to_light = light.position[:3] / light.position[3] - p
            d = np.sqrt(dot(to_light, to_light))
            unit = to_light / np.where(d > 0, d, 1.0)[:, None]
            l = to_light if mistake == "light-vector-not-normalised" else unit
        else:
            d, unit = None, np.broadcast_to(normalize(light.position[:3]), p.shape)
            l = unit
        term = light_ambient(m["ambient"], light.ambient)
        if mistake == "lambert-not-clamped":
            term = term + dot(n, l)[:, None] * m["diffuse"] * light.diffuse
        else:
            term = term + lambert(n, l, m["diffuse"], light.diffuse)
        if mistake == "specular-not-gated":
            cosine = dot(n, half_vector(l, v)) if scene.shading.specular == "blinn" else dot(
                reflect(l, n), v)
            term = term + (np.power(np.maximum(cosine, 0.0), shininess)[:, None] * s_cm
                           * light.specular)
        else:
            highlight = blinn_specular if scene.shading.specular == "blinn" else phong_specular
            term = term + highlight(n, l, v, s_cm, light.specular, shininess)
        factor = np.ones(len(p))
        if d is not None and light.attenuation != (1.0, 0.0, 0.0):
            factor = factor * attenuation(d, *light.attenuation)
        if light.spot_cutoff != 180.0:
            factor = factor * spot(unit, light.spot_direction, light.spot_cutoff,
                                   light.spot_exponent)
        c = c + factor[:, None] * term
    return np.clip(c, 0.0, 1.0)


def _assemble(scene: Scene, points: SurfacePoints, colour: np.ndarray) -> Image:
    image = np.empty((points.width * points.height, 3))
    image[:] = scene.image.background
    image[points.pixel] = colour
    ss = scene.shading.supersample
    h, w = scene.image.height, scene.image.width
    return np.clip(image.reshape(h, ss, w, ss, 3).mean(axis=(1, 3)), 0.0, 1.0)


# -- image mistakes ------------------------------------------------------------------------

def srgb_encode(linear: Image) -> Image:
    """The sRGB transfer function of IEC 61966-2-1:1999 (section 5.2): 12.92 c below
    0.0031308, else 1.055 c^(1/2.4) - 0.055."""
    c = np.clip(linear, 0.0, 1.0)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1.0 / 2.4) - 0.055)


def corner_sampled(scene: Scene) -> Image:
    """The image sampled at each pixel's top-left corner instead of its centre.

    A frustum one pixel wider and taller, with the same focal length, puts its pixel
    centres exactly on the corners of the original's pixels (gluPerspective is
    symmetric, so it grows by half a pixel on every side; an orthographic volume grows its
    height the same way)."""
    w, h = scene.image.width, scene.image.height
    fovy = math.degrees(2.0 * math.atan(math.tan(math.radians(scene.camera.fovy) / 2.0)
                                        * (h + 1) / h))
    camera = dataclasses.replace(scene.camera, fovy=fovy,
                                 height=scene.camera.height * (h + 1) / h)
    wider = dataclasses.replace(scene, camera=camera,
                                image=dataclasses.replace(scene.image, width=w + 1, height=h + 1))
    return render(wider)[:h, :w]


def _image_variant(scene: Scene, reference: Image, mistake: str) -> Image:
    if mistake == "srgb-encoded":
        return srgb_encode(reference)
    if mistake == "gamma-2.2":
        return np.power(np.clip(reference, 0.0, 1.0), 1.0 / 2.2)
    if mistake == "channels-swapped":
        return reference[..., ::-1]
    if mistake == "flipped-vertically":
        return reference[::-1]
    if mistake == "half-pixel-shift":
        return corner_sampled(scene)
    raise KeyError(mistake)


def variants(scene: Scene, reference: Image) -> dict[str, Image]:
    """Each mistake's image of ``scene`` (linear, [0, 1]); mistakes that cannot show in the
    scene (no spot light for ``spot-ignored``...) are left out, and so are the equation
    mistakes of a per-vertex or flat scene (they are made per pixel)."""
    out: dict[str, Image] = {}
    slices = shares(len(SCENE_MISTAKES) + 1 + len(IMAGE_MISTAKES))
    for mistake in SCENE_MISTAKES:
        with next(slices):
            variant = _scene_variant(scene, mistake)
            if variant is not None:
                out[mistake] = render(variant)
    with next(slices):
        if scene.shading.method in ("phong", "exact"):      # the equation is evaluated per pixel
            points = surface_points(scene)
            for mistake in EQUATION_MISTAKES:
                out[mistake] = _assemble(scene, points, mistaken_colour(scene, points, mistake))
    for mistake in IMAGE_MISTAKES:
        with next(slices):
            out[mistake] = _image_variant(scene, reference, mistake)
    return out


# -- the least-squares split onto the terms -------------------------------------------------

def materials_keeping(scene: Scene, term: str) -> Scene:
    """Every material of the scene with only ``term`` (emission, ambient, diffuse, specular)."""
    def only(material: Material) -> Material:
        return only_term(material, term)

    objects = tuple(dataclasses.replace(o, material=only(o.material),
                                        back_material=only(o.back_material),
                                        params=SHAPES[o.shape].material_params(o, only))
                    for o in scene.objects)
    return dataclasses.replace(scene, objects=objects)


def _keeping(scene: Scene, term: str, lights: tuple[int, ...], global_ambient_too: bool) -> Scene:
    kept = materials_keeping(scene, term)
    light_model = scene.light_model if global_ambient_too else dataclasses.replace(
        scene.light_model, ambient=(0.0, 0.0, 0.0, 1.0))
    return dataclasses.replace(kept, light_model=light_model,
                               lights=tuple(scene.lights[i] for i in lights))


def term_images(scene: Scene) -> dict[str, Image]:
    """Each term of the equation alone: emission, global ambient, light i ambient / diffuse /
    specular (lights counted from 1, as people count them)."""
    images = {"emission": render(_keeping(scene, "emission", (), False)),
              "global ambient": render(_keeping(scene, "ambient", (), True))}
    for i, light in enumerate(scene.lights):
        for term, colour in (("ambient", light.ambient), ("diffuse", light.diffuse),
                             ("specular", light.specular)):
            if colour is not None and any(colour[:3]):
                images[f"light {i + 1} {term}"] = render(_keeping(scene, term, (i,), False))
    return {name: image for name, image in images.items() if image.any()}


@dataclass
class TermSplit:
    """``theirs - ours`` as a sum of ``factor - 1`` times each term's image."""

    factors: dict[str, float]      # term -> how many times refshade's term theirs holds
    explained: float               # share of the squared difference the fit explains

    def words(self, limit: int = 3) -> list[str]:
        """The terms that differ most, in words: "light 2 diffuse missing", "specular x 0.80"."""
        changed = sorted(((abs(f - 1.0), name, f) for name, f in self.factors.items()
                          if abs(f - 1.0) > 0.05), reverse=True)
        out = []
        for _, name, factor in changed[:limit]:
            out.append(f"{name} missing" if abs(factor) < 0.05 else f"{name} x {factor:.2f}")
        return out


def term_split(scene: Scene, ours: Image, theirs: Image, mask: np.ndarray) -> TermSplit | None:
    """Least-squares factors of the term images over ``mask``'s unsaturated pixels."""
    terms = term_images(scene)
    usable = mask & (ours < 1.0).all(axis=-1) & (theirs < 1.0).all(axis=-1) & (ours > 0.0).any(-1)
    if not terms or usable.sum() < 8:
        return None
    names = list(terms)
    a = np.stack([terms[n][usable].ravel() for n in names], axis=1)
    b = (theirs - ours)[usable].ravel()
    coefficients, *_ = np.linalg.lstsq(a, b, rcond=None)
    residual = b - a @ coefficients
    total = float(b @ b)
    explained = 1.0 - float(residual @ residual) / total if total > 0 else 1.0
    return TermSplit({n: 1.0 + float(c) for n, c in zip(names, coefficients)}, explained)


# -- ranking --------------------------------------------------------------------------------

@dataclass
class Explanation:
    id: str
    explained: float
    description: str


EXPLAINS = 0.5
"""An explanation is offered when it accounts for at least half of the squared difference."""


def diagnose(scene: Scene, ours: Image, theirs: Image) -> list[Explanation]:
    """The catalogue's mistakes ranked by the share of ``sum((theirs - ours)^2)`` that each
    removes: ``1 - sum((theirs - variant)^2) / sum((theirs - ours)^2)`` over the image,
    in levels of 255 (each variant rounded as an 8-bit image would be)."""
    from ..image import to_8bit

    theirs_levels = theirs * 255.0
    total = float(np.sum((theirs_levels - to_8bit(ours).astype(np.float64)) ** 2))
    if total == 0.0:
        return []
    found = []
    for mistake, image in variants(scene, ours).items():
        left = float(np.sum((theirs_levels - to_8bit(image).astype(np.float64)) ** 2))
        found.append(Explanation(mistake, 1.0 - left / total, DESCRIPTIONS[mistake]))
    found.sort(key=lambda e: -e.explained)
    return [e for e in found if e.explained >= EXPLAINS]
