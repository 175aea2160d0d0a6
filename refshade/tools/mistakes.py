"""The classic shading mistakes as recipes, the honest ranking, and the split onto the terms.

The catalogue (:data:`MISTAKES`, :data:`DESCRIPTIONS`, :data:`KINDS`) says what each
mistake changes; this module holds no lighting arithmetic. Every mistaken image is a
:class:`Recipe` over the reference's own samples (:class:`refshade._pipeline.Sampled`:
rasterised, or ray cast, once), by whichever engine renders the scene:

* ``change``: the shading's inputs changed (the viewer, the specular model, no ambient,
  attenuation or spot ignored, one-sided lighting, lights in world space, the spot
  direction untransformed, colours clamped on input);
* ``method``: another shading method over the same rasterisation (per-vertex lighting,
  face normals);
* ``flaws``: one step of OpenGL 2.1's equation switched
  (:class:`refshade.engines.records.Flaw`: no ``n . l > 0`` gate on the highlight, the
  normal or the light vector not normalised, Lambert not clamped, the highlight tinted by
  the diffuse colour, the viewer reversed, ``|n . l|`` on two-sided back faces);
* ``rules``: the samples taken under other rasterisation rules
  (:class:`refshade.engines.records.Rules`: at pixel corners, without sub-pixel bits, the
  viewport off by half a pixel);
* ``image``: the right image written wrongly (sRGB or gamma 2.2 encoded, gamma 2.2 where
  sRGB is declared, R and B swapped, upside down);
* ``scene``: the hint ``analytic-vs-tessellated``, the scene drawn by the other method.

A pair of recipes composes (the changes one after the other, the flaws together, at most
one method, one set of rules and one image step): :func:`diagnose` tries pairs when no
single mistake explains the image. A mistake is reported as the *cause* only when the
image rendered with it explains the image under test (:class:`Explanation`); the others
are *nearest*.

:func:`term_split` fits the difference, by least squares, as a combination of the
images of each term alone (emission, global ambient, and each light's ambient, diffuse
and specular), each also an input substitution; terms whose images are nearly collinear
over the object are reported as one group, every factor with its standard error.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._pipeline import Sampled, render, sample, with_overrides
from .._progress import shares
from ..encoding import srgb_decode, srgb_encode
from ..engines.records import Flaw, Rules
from ..lighting import dot, normalize
from ..scene import Scene
from ..shading import MaterialTable, ShadingInput
from ..shapes import SHAPES
from ..transforms import look_at
from .conformance import TIES, scene_has_highlights

MISTAKES = ("specular-not-gated", "normal-not-renormalised", "light-vector-not-normalised",
            "viewer-swapped", "srgb-encoded", "gamma-2.2", "ambient-missing",
            "lambert-not-clamped", "specular-times-diffuse", "phong-blinn-swapped",
            "attenuation-ignored", "spot-ignored", "per-vertex-lighting", "flat-normals",
            "two-side-ignored", "channels-swapped", "flipped-vertically", "half-pixel-shift",
            "viewer-reversed", "spot-direction-not-transformed", "lights-in-world-space",
            "light-colours-clamped", "two-side-abs", "snapped-to-pixels",
            "viewport-off-by-half", "gamma-2.2-as-srgb", "analytic-vs-tessellated",
            "specular-from-diffuse", "light-ambient-missing", "exponents-clamped-128",
            "per-pixel-lighting", "three-phong", "lambert-over-pi", "truncated-to-pixels",
            "fixed-point-spans")
"""The ids of the catalogue (tools rely on them). The last four are the conventions of
established engines that depart from OpenGL's fixed function (VTK 9's OpenGL2 polydata
mapper among them: one colour per light, no per-light ambient, exponents limited to 128,
per-pixel lighting whatever the interpolation asked)."""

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
    "viewer-reversed": "the direction to the viewer taken the wrong way round "
                       "((0, 0, -1), or p - eye for a local viewer)",
    "spot-direction-not-transformed": "the spot direction used as given, not transformed by "
                                      "the modelview (the viewing transform) at glLight",
    "lights-in-world-space": "light positions and spot directions not transformed by the "
                             "viewing transform (set before gluLookAt, or world coordinates)",
    "light-colours-clamped": "light and material colours clamped to [0, 1] on input "
                             "(OpenGL does not clamp them)",
    "two-side-abs": "two-sided back faces lit with |n.l| and the front material instead of "
                    "the reversed normal and the back material",
    "snapped-to-pixels": "window coordinates rounded to whole pixels (no sub-pixel bits)",
    "viewport-off-by-half": "normalised device coordinates mapped to [0, W - 1/2] instead "
                            "of [0, W]",
    "gamma-2.2-as-srgb": "c^(1/2.2) written where sRGB (IEC 61966-2-1) is declared",
    "analytic-vs-tessellated": "the image is the scene drawn by the other method "
                               "(analytic surfaces against tessellated ones)",
    "specular-from-diffuse": "each light's specular colour taken from its diffuse colour "
                             "(one colour per light, as engines with a single light colour do)",
    "light-ambient-missing": "the lights' own ambient colours left out (the global ambient "
                             "kept)",
    "exponents-clamped-128": "shininess and spot exponents clamped to 128 (OpenGL 2.1's "
                             "limit for glMaterial and glLight; refshade's scenes may go beyond)",
    "per-pixel-lighting": "lit per pixel (Phong) where per-vertex lighting (Gouraud) is asked",
    "three-phong": "your renderer uses three.js's MeshPhongMaterial, the scene asks for "
                   "OpenGL's: a normalised Blinn-Phong highlight (s + 2)/8 (n.h)^s times n.l "
                   "and Schlick's Fresnel, seen from the eye (three.js r150+, the light's "
                   "intensity times pi so that its Lambert is OpenGL's)",
    "truncated-to-pixels": "window coordinates truncated to whole pixels (a cast to int: no "
                           "sub-pixel bits, no rounding)",
    "fixed-point-spans": "colour stepped along each span in fixed point (8 fraction bits, as "
                         "TinyGL's 8.8 colours, or fewer), the steps and the written level "
                         "truncated, not rounded",
    "lambert-over-pi": "your renderer divides Lambert's diffuse by pi (k_d / pi, three.js "
                       "r155+ and physically based engines) without the light's intensity "
                       "multiplied by pi: diffuse and ambient light pi times too dark",
}

KINDS = {
    **dict.fromkeys(("specular-not-gated", "light-vector-not-normalised", "viewer-swapped",
                     "ambient-missing", "lambert-not-clamped", "specular-times-diffuse",
                     "phong-blinn-swapped", "attenuation-ignored", "spot-ignored",
                     "two-side-ignored", "viewer-reversed", "spot-direction-not-transformed",
                     "lights-in-world-space", "light-colours-clamped", "two-side-abs",
                     "specular-from-diffuse", "light-ambient-missing", "exponents-clamped-128"),
                    "lighting"),
    **dict.fromkeys(("normal-not-renormalised", "per-vertex-lighting", "flat-normals",
                     "per-pixel-lighting"), "shading"),
    **dict.fromkeys(("half-pixel-shift", "snapped-to-pixels", "viewport-off-by-half",
                     "truncated-to-pixels", "fixed-point-spans"), "rasterisation"),
    **dict.fromkeys(("srgb-encoded", "gamma-2.2", "channels-swapped", "flipped-vertically",
                     "gamma-2.2-as-srgb"), "encoding"),
    **dict.fromkeys(("three-phong", "lambert-over-pi"), "model"),
    "analytic-vs-tessellated": "hint",
}
"""Each entry's kind: ``lighting`` (the equation or its inputs), ``shading``
(interpolation and normals), ``rasterisation`` (where samples are taken), ``encoding``
(how the right colours are written), ``model`` (another engine's lighting model where the
scene asks for OpenGL's) and ``hint`` (not a mistake: a setting of the scene)."""

KIND_ORDER = ("lighting", "model", "shading", "rasterisation", "encoding", "hint", "pair")

Image = np.ndarray
Change = Callable[[ShadingInput], ShadingInput]

INPUT_MISTAKES = ("viewer-swapped", "ambient-missing", "phong-blinn-swapped", "attenuation-ignored",
                  "spot-ignored", "two-side-ignored", "spot-direction-not-transformed",
                  "lights-in-world-space", "light-colours-clamped", "specular-from-diffuse",
                  "light-ambient-missing", "exponents-clamped-128", "lambert-over-pi")
METHOD_MISTAKES = {"per-vertex-lighting": ("gouraud", None), "flat-normals": ("flat", "polygon"),
                   "per-pixel-lighting": ("phong", None)}
"""Mistake -> (shading method, constant shading's mode) it shades with instead (the face
normals of a Phong or Gouraud scene are an input change instead: :func:`face_normals`)."""
FLAWS = {"specular-not-gated": Flaw.SPECULAR_NOT_GATED,
         "normal-not-renormalised": Flaw.NORMAL_NOT_RENORMALISED,
         "light-vector-not-normalised": Flaw.LIGHT_VECTOR_NOT_NORMALISED,
         "lambert-not-clamped": Flaw.LAMBERT_NOT_CLAMPED,
         "specular-times-diffuse": Flaw.SPECULAR_TIMES_DIFFUSE}
"""The equation mistakes made per pixel (Phong and exact scenes)."""
ANY_METHOD_FLAWS = {"viewer-reversed": Flaw.VIEWER_REVERSED, "two-side-abs": Flaw.TWO_SIDE_ABS}
"""The equation mistakes a per-vertex or per-face lighting makes as well."""
RASTER_MISTAKES = ("half-pixel-shift", "snapped-to-pixels", "viewport-off-by-half",
                   "truncated-to-pixels", "fixed-point-spans")
SPAN_BITS = (8, 4, 0)
"""The fraction bits ``fixed-point-spans`` is judged under first (TinyGL's 8.8 colours, 4
bits, whole levels stepped: the span's colour a staircase), then two and one bits either
side of the best fitting; the best is kept (0 to 8 bits: past 8 the steps' error stays
under a level on spans of 256 pixels, inside the tolerance)."""
IMAGE_MISTAKES = ("srgb-encoded", "gamma-2.2", "gamma-2.2-as-srgb", "channels-swapped",
                  "flipped-vertically")
PERMUTING = ("channels-swapped", "flipped-vertically")
"""Image mistakes that move values between pixels or channels (the envelope's spread moves
with them)."""
BLACK = np.zeros(3)


def _lights_changed(data: ShadingInput, **fields: Any) -> ShadingInput:
    return dataclasses.replace(data, lights=[dataclasses.replace(light, **fields)
                                             for light in data.lights])


def _unit(v: Any) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


def _outside_unit(scene: Scene) -> bool:
    """Whether any light, light-model or material colour of the scene lies outside [0, 1]."""
    colours: list[Any] = [scene.light_model.ambient]
    for light in scene.lights:
        colours += [light.ambient, light.diffuse, light.specular]
    for obj in scene.objects:
        for m in (obj.material, obj.back_material):
            colours += [m.ambient, m.diffuse, m.specular, m.emission]
    return any(c is not None and (min(c[:3]) < 0.0 or max(c[:3]) > 1.0) for c in colours)


def _clamped(data: ShadingInput) -> ShadingInput:
    """The inputs with every light and material colour clamped to [0, 1]."""
    def clip(a: Any) -> Any:
        return None if a is None else np.clip(a, 0.0, 1.0)

    def table(t: MaterialTable) -> MaterialTable:
        return dataclasses.replace(t, **{k: clip(getattr(t, k)) for k in
                                         ("ambient", "diffuse", "specular", "emission")})

    lights = [dataclasses.replace(light, ambient=clip(light.ambient), diffuse=clip(light.diffuse),
                                  specular=clip(light.specular)) for light in data.lights]
    return dataclasses.replace(data, lights=lights, global_ambient=clip(data.global_ambient),
                               front=table(data.front), back=table(data.back),
                               colors=clip(data.colors))


def _exponents_clamped(data: ShadingInput) -> ShadingInput:
    """The inputs with every shininess and spot exponent at most 128 (OpenGL 2.1, sections
    2.14.2 and 2.14.1: glMaterial's GL_SHININESS and glLight's GL_SPOT_EXPONENT in [0, 128])."""
    def table(t: MaterialTable) -> MaterialTable:
        return dataclasses.replace(t, shininess=np.minimum(t.shininess, 128.0))

    return dataclasses.replace(
        data, front=table(data.front), back=table(data.back),
        lights=[dataclasses.replace(e, spot_exponent=min(e.spot_exponent, 128.0))
                for e in data.lights])


def _lambert_over_pi(data: ShadingInput) -> ShadingInput:
    """The inputs with every diffuse and ambient light divided by pi: three.js's
    ``BRDF_Lambert = RECIPROCAL_PI * diffuseColor`` (``bsdfs.glsl.js``, r155+: lights in
    physical units) for the direct and the ambient light, the intensity not compensated."""
    return dataclasses.replace(
        data, global_ambient=np.asarray(data.global_ambient) / np.pi,
        lights=[dataclasses.replace(e, diffuse=np.asarray(e.diffuse) / np.pi,
                                    ambient=np.asarray(e.ambient) / np.pi) for e in data.lights])


def face_normals(data: ShadingInput) -> ShadingInput:
    """The inputs with every triangle's own vertices, each carrying the triangle's normal (on
    the side its vertex normals face): a per-pixel or per-vertex shader fed face normals.
    The triangles keep their order and positions, so the rasterisation is the same."""
    corners = data.faces.reshape(-1)
    p = data.positions[data.faces]
    n = normalize(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]))
    n = np.where(dot(n, data.normals[data.faces[:, 0]])[:, None] < 0.0, -n, n)

    def gathered(a: np.ndarray | None) -> np.ndarray | None:
        return None if a is None else a[corners]

    return dataclasses.replace(
        data, positions=p.reshape(-1, 3), normals=np.repeat(n, 3, axis=0),
        faces=np.arange(len(corners)).reshape(-1, 3), vertex_material=data.vertex_material[corners],
        colors=gathered(data.colors), color_front=gathered(data.color_front),
        color_back=gathered(data.color_back))


def input_change(scene: Scene, mistake: str) -> Change | None:
    """How ``mistake`` changes the shading's inputs, or None when it cannot show in the scene
    (no attenuated light for ``attenuation-ignored``...)."""
    lights, lm = scene.lights, scene.light_model
    cam = scene.camera
    view = look_at(cam.eye, cam.target, cam.up)
    if mistake == "viewer-swapped":
        return lambda d: dataclasses.replace(d, local_viewer=not d.local_viewer)
    if mistake == "ambient-missing":
        return lambda d: _lights_changed(dataclasses.replace(d, global_ambient=BLACK), ambient=BLACK)
    if mistake == "phong-blinn-swapped":
        return lambda d: dataclasses.replace(
            d, specular_model="phong" if d.specular_model == "blinn" else "blinn")
    if mistake == "attenuation-ignored":
        if not any(light.is_attenuated for light in lights):
            return None
        return lambda d: _lights_changed(d, attenuation=(1.0, 0.0, 0.0))
    if mistake == "spot-ignored":
        if not any(light.is_spot for light in lights):
            return None
        return lambda d: _lights_changed(d, spot_cutoff=180.0)
    if mistake == "two-side-ignored":
        return (lambda d: dataclasses.replace(d, two_side=False)) if lm.two_side else None
    if mistake == "spot-direction-not-transformed":
        given = [_unit(light.spot_direction) for light in lights]
        if not any(light.is_spot and not np.allclose(view[:3, :3] @ s, s)
                   for light, s in zip(lights, given)):
            return None
        return lambda d: dataclasses.replace(d, lights=[
            dataclasses.replace(e, spot_direction=s) for e, s in zip(d.lights, given)])
    if mistake == "lights-in-world-space":
        world = [(np.asarray(light.position, dtype=np.float64), _unit(light.spot_direction))
                 for light in lights]
        if all(np.allclose(view @ p, p) and (not light.is_spot or np.allclose(view[:3, :3] @ s, s))
               for light, (p, s) in zip(lights, world)):
            return None
        return lambda d: dataclasses.replace(d, lights=[
            dataclasses.replace(e, position=p, spot_direction=s)
            for e, (p, s) in zip(d.lights, world)])
    if mistake == "light-colours-clamped":
        return _clamped if _outside_unit(scene) else None
    if mistake == "specular-from-diffuse":
        if all(np.allclose(light.colour("specular"), light.colour("diffuse")) for light in lights):
            return None
        return lambda d: dataclasses.replace(d, lights=[
            dataclasses.replace(e, specular=e.diffuse) for e in d.lights])
    if mistake == "light-ambient-missing":
        # with no global ambient it draws what ambient-missing draws: left to that entry
        if not any(light.colour("ambient").any() for light in lights) or not np.any(lm.ambient[:3]):
            return None
        return lambda d: _lights_changed(d, ambient=BLACK)
    if mistake == "lambert-over-pi":
        return _lambert_over_pi
    if mistake == "exponents-clamped-128":
        materials = [m for obj in scene.objects for m in (obj.material, obj.back_material)]
        if not any(m.shininess > 128 for m in materials) and not any(
                light.spot_exponent > 128 for light in lights if light.is_spot):
            return None
        return _exponents_clamped
    raise KeyError(mistake)


# -- recipes --------------------------------------------------------------------------------

@dataclass(frozen=True)
class Recipe:
    """How a mistaken image is made from the reference's samples (see the module docstring)."""

    change: Change | None = None
    flaws: int = 0
    method: tuple[str, str | None] | None = None
    rules: Rules | None = None
    image: Callable[[Image], Image] | None = None
    permutes: bool = False            # ``image`` moves values between pixels or channels
    scene: Scene | None = None        # drawn anew (the hint), with nothing else

    def then(self, other: Recipe) -> Recipe | None:
        """Both mistakes made, or None where they cannot be combined (two methods, two sets
        of rules, two image steps, a hint)."""
        rules = self.rules or other.rules
        if self.rules and other.rules:
            rules = self.rules.with_(other.rules)       # two rasterisers' choices at once
            if rules is None:
                return None
        if (self.scene is not None or other.scene is not None
                or (self.method and other.method) or (self.image and other.image)):
            return None
        first, second = self.change, other.change
        change = first or second
        if first and second:
            def change(d: ShadingInput) -> ShadingInput:
                return second(first(d))
        return Recipe(change, self.flaws | other.flaws, self.method or other.method,
                      rules, self.image or other.image, self.permutes or other.permutes)


def _image_step(mistake: str) -> Callable[[Image], Image]:
    if mistake == "srgb-encoded":
        return srgb_encode                       # IEC 61966-2-1 (refshade.encoding)
    if mistake == "gamma-2.2":
        return lambda c: np.power(np.clip(c, 0.0, 1.0), 1.0 / 2.2)
    if mistake == "gamma-2.2-as-srgb":           # written c^(1/2.2), read back as sRGB
        return lambda c: srgb_decode(np.power(np.clip(c, 0.0, 1.0), 1.0 / 2.2))
    if mistake == "channels-swapped":
        return lambda c: c[..., ::-1]
    if mistake == "flipped-vertically":
        return lambda c: c[::-1]
    raise KeyError(mistake)


def _raster_rules(scene: Scene, mistake: str) -> Rules | None:
    ss = scene.shading.supersample
    w, h = scene.image.width, scene.image.height
    if mistake == "half-pixel-shift":          # the sample at the pixel's top-left corner
        return Rules(offset=(-0.5 * ss, -0.5 * ss))
    if mistake == "snapped-to-pixels":         # a ray-cast scene has no vertices to snap
        return None if scene.shading.method == "exact" else Rules(snap=float(ss))
    if mistake == "truncated-to-pixels":
        return None if scene.shading.method == "exact" else Rules(snap=float(ss), truncate=True)
    if mistake == "viewport-off-by-half":
        return Rules(scale=((w - 0.5) / w, (h - 0.5) / h))
    if mistake == "fixed-point-spans":
        # colours stepped by a constant increment are linear in the window (eq. 3.9); only
        # an interpolated colour is stepped (Gouraud's)
        return Rules(screen_linear=True, span_bits=SPAN_BITS[0]) \
            if scene.shading.method == "gouraud" else None
    raise KeyError(mistake)


def recipes(scene: Scene, encoding: str = "linear") -> dict[str, Recipe]:
    """Each mistake of the catalogue that can show in ``scene`` (an image declared in
    ``encoding``), as its recipe. The equation mistakes of :data:`FLAWS` are left out of a
    per-vertex or flat scene (they are made per pixel), and so are the method mistakes that
    are the scene's own method."""
    method = scene.shading.method
    out: dict[str, Recipe] = {}
    for mistake in INPUT_MISTAKES:
        change = input_change(scene, mistake)
        if change is not None:
            out[mistake] = Recipe(change=change)
    if method in ("phong", "exact"):
        out |= {mistake: Recipe(flaws=int(flaw)) for mistake, flaw in FLAWS.items()}
    out["viewer-reversed"] = Recipe(flaws=int(Flaw.VIEWER_REVERSED))
    if scene.light_model.two_side:
        out["two-side-abs"] = Recipe(flaws=int(Flaw.TWO_SIDE_ABS))
    for mistake, instead in METHOD_MISTAKES.items():
        if instead[0] == method or (mistake == "per-vertex-lighting" and method not in ("phong", "exact")) \
                or (mistake == "per-pixel-lighting" and method != "gouraud"):
            continue
        out[mistake] = Recipe(method=instead)
    if method in ("phong", "gouraud"):
        out["flat-normals"] = Recipe(change=face_normals)
    if method in ("phong", "exact") and scene_has_highlights(scene):
        # three.js looks from the eye under a perspective camera (geometryViewDir), from
        # (0, 0, 1) under an orthographic one
        eye = not scene.camera.orthographic
        out["three-phong"] = Recipe(
            change=lambda d: dataclasses.replace(d, local_viewer=eye),
            flaws=int(Flaw.THREE_PHONG))
    for mistake in RASTER_MISTAKES:
        rules = _raster_rules(scene, mistake)
        if rules is not None:
            out[mistake] = Recipe(rules=rules)
    # a linear image can be written encoded; one declared sRGB, encoded with the wrong curve
    encodings = ("gamma-2.2-as-srgb",) if encoding == "srgb" else ("srgb-encoded", "gamma-2.2")
    for mistake in IMAGE_MISTAKES:
        if mistake in PERMUTING or mistake in encodings:
            out[mistake] = Recipe(image=_image_step(mistake), permutes=mistake in PERMUTING)
    analytic = all(SHAPES[obj.shape].analytic for obj in scene.objects) and scene.objects
    if analytic:
        other = "phong" if method == "exact" else "exact"
        out["analytic-vs-tessellated"] = Recipe(scene=with_overrides(scene, method=other))
    return {m: out[m] for m in MISTAKES if m in out}


class Passes:
    """The diagnosis's shading passes over the reference's samples (``sampled``, found here
    when not given): every variant and term image is a shading of the same rasterisation
    (or the same ray hits), at every sample of the scene; a rasterisation mistake's samples
    are found once per set of rules.

    (Shading the variants of a supersampled scene at one sample per pixel and adding their
    differences to the reference was tried: 4x cheaper on the die at 2 x 2, but the
    discontinuous variants lose their antialiasing, and ``flat-normals`` fell from 81 % to
    under the 50 % bar.)
    """

    def __init__(self, scene: Scene, sampled: Sampled | None = None):
        self.scene = scene
        self.sampled = sample(scene) if sampled is None else sampled
        self._rasterised: Sampled | None = None if scene.shading.method == "exact" else self.sampled
        self._under: dict[tuple[bool, Rules], Sampled] = {}

    def variants(self, requests: dict[str, tuple[Change | None, int]]) -> dict[str, Image]:
        """Terms' images, each the inputs changed and the equation flawed."""
        return {name: self.sampled.shade(change, flaws=flaws).image
                for name, (change, flaws) in requests.items()}

    def _base(self, rasterised: bool, rules: Rules | None) -> Sampled:
        if rasterised and self._rasterised is None:
            # the exact method's samples are ray hits: its scene is rasterised once for these
            self._rasterised = sample(with_overrides(self.scene, method="gouraud"))
        base = self._rasterised if rasterised else self.sampled
        assert base is not None
        if rules is None:
            return base
        key = (rasterised, rules)
        if key not in self._under:
            self._under[key] = base.under(rules)
        return self._under[key]

    def image(self, recipe: Recipe, reference: Image) -> Image:
        """The image ``recipe`` makes (``reference``: the scene's own render, for a recipe
        that only writes it wrongly)."""
        if recipe.scene is not None:
            return render(recipe.scene)
        if recipe.change is None and not recipe.flaws and recipe.method is None \
                and recipe.rules is None:
            shaded = reference
        else:
            base = self._base(recipe.method is not None and self.sampled.exact, recipe.rules)
            method, flat = recipe.method or (None, None)
            shaded = base.shade(recipe.change, method=method, flat=flat, flaws=recipe.flaws).image
        return shaded if recipe.image is None else recipe.image(shaded)


def variants(scene: Scene, reference: Image, passes: Passes | None = None,
             encoding: str = "linear") -> dict[str, Image]:
    """Each mistake's image of ``scene`` (linear, [0, 1]; :func:`recipes`), shaded by
    ``passes`` (over the reference's samples; made here when not given)."""
    passes = Passes(scene) if passes is None else passes
    found = recipes(scene, encoding)
    slices = shares(max(len(found), 1))
    out = {}
    for mistake, recipe in found.items():
        with next(slices):
            out[mistake] = passes.image(recipe, reference)
    return out


# -- the least-squares split onto the terms -------------------------------------------------

def _without_emission(data: ShadingInput) -> ShadingInput:
    """The inputs with no emission: the tables' zeroed, and no vertex colour taking its slot."""
    def table(t: MaterialTable) -> MaterialTable:
        return dataclasses.replace(t, emission=np.zeros_like(t.emission))

    def slots(s: np.ndarray | None) -> np.ndarray | None:
        if s is None:
            return None
        s = s.copy()
        s[..., 3] = False
        return s

    return dataclasses.replace(data, front=table(data.front), back=table(data.back),
                               color_front=slots(data.color_front),
                               color_back=slots(data.color_back))


def keeping(*, emission: bool = False, global_ambient: bool = False,
            lights: tuple[int, ...] | None = None, light_terms: tuple[str, ...] = ()) -> Change:
    """The change that keeps only the named terms of the equation: the emission, the global
    ambient, and of the lights ``lights`` (None: all) their ``light_terms`` (ambient,
    diffuse, specular)."""
    def change(data: ShadingInput) -> ShadingInput:
        dark: dict[str, Any] = {name: BLACK for name in ("ambient", "diffuse", "specular")
                                if name not in light_terms}
        kept = [dataclasses.replace(light, **dark)
                for i, light in enumerate(data.lights) if lights is None or i in lights]
        changed = data if emission else _without_emission(data)
        return dataclasses.replace(changed, lights=kept,
                                   global_ambient=data.global_ambient if global_ambient else BLACK)

    return change


MATERIAL_TERMS = {"emission": keeping(emission=True),
                  "ambient": keeping(global_ambient=True, light_terms=("ambient",)),
                  "diffuse": keeping(light_terms=("diffuse",)),
                  "specular": keeping(light_terms=("specular",))}
"""Each of a material's four colours alone, with every light (the report's term pictures)."""


def term_changes(scene: Scene) -> dict[str, Change]:
    """Each term of the equation alone, as a change of the inputs: emission, global ambient,
    light i ambient / diffuse / specular (lights counted from 1, as people count them)."""
    changes = {"emission": keeping(emission=True), "global ambient": keeping(global_ambient=True)}
    for i, light in enumerate(scene.lights):
        for term, colour in (("ambient", light.ambient), ("diffuse", light.diffuse),
                             ("specular", light.specular)):
            if colour is not None and any(colour[:3]):
                changes[f"light {i + 1} {term}"] = keeping(lights=(i,), light_terms=(term,))
    return changes


def term_images(scene: Scene, passes: Passes | None = None) -> dict[str, Image]:
    """Each term alone (:func:`term_changes`) shaded by ``passes`` (at the scene's samples
    when not given); terms that light no pixel are left out."""
    passes = Passes(scene) if passes is None else passes
    images = passes.variants({name: (change, 0) for name, change in term_changes(scene).items()})
    return {name: image for name, image in images.items() if image.any()}


@dataclass
class TermGroup:
    """Terms whose images are too alike over the object to be told apart: one factor for
    them together, with its standard error."""

    terms: list[str]
    factor: float                  # how many times refshade's terms theirs holds
    uncertainty: float             # the factor's standard error (least squares)

    @property
    def separable(self) -> bool:
        return len(self.terms) == 1

    @property
    def changed(self) -> bool:
        """Whether the factor differs from 1 by more than 5 % and twice its error."""
        return abs(self.factor - 1.0) > max(0.05, 2.0 * self.uncertainty)

    def words(self) -> str:
        name = " + ".join(self.terms)
        if abs(self.factor) <= max(0.05, 2.0 * self.uncertainty):
            said = f"{name} missing"
        else:
            said = f"{name} x {self.factor:.2f} +- {self.uncertainty:.2f}"
        return said if self.separable else f"{said} together (not separable in this scene)"


@dataclass
class TermSplit:
    """``theirs - ours`` as a sum of ``factor - 1`` times each group of terms' image."""

    groups: list[TermGroup]
    explained: float               # share of the squared difference the fit explains

    @property
    def factors(self) -> dict[str, float]:
        """Each term's factor (a group's members share it)."""
        return {term: g.factor for g in self.groups for term in g.terms}

    def words(self, limit: int = 3) -> list[str]:
        """The groups that differ most, in words: "light 2 diffuse missing",
        "light 1 specular x 0.80 +- 0.01", "... together (not separable in this scene)";
        none when the fit explains less than :data:`TERMS_FIT` (its factors then bend terms
        to imitate a difference of another shape: a fit, not a finding)."""
        if self.explained < TERMS_FIT:
            return []
        changed = sorted((g for g in self.groups if g.changed),
                         key=lambda g: -abs(g.factor - 1.0))
        return [g.words() for g in changed[:limit]]

    def as_json(self) -> dict[str, Any]:
        return {"factors": {k: round(v, 4) for k, v in self.factors.items()},
                "groups": [{"terms": g.terms, "factor": round(g.factor, 4),
                            "uncertainty": round(g.uncertainty, 4), "separable": g.separable}
                           for g in self.groups],
                "explained": round(self.explained, 4), "words": self.words()}


TERMS_FIT = 0.95
"""The share of the difference a term split must explain for its factors to be said."""
ALIKE = 0.95
"""Two term images (or groups) whose cosine over the object exceeds this are one group."""
CONDITION = 30.0
"""Groups are merged, the most alike first, until the fit's condition number is under this."""


def _grouped(a: np.ndarray) -> list[list[int]]:
    """Columns of ``a`` grouped until no two groups are more alike than :data:`ALIKE` and
    the matrix of the groups' summed columns has a condition number under :data:`CONDITION`."""
    groups = [[i] for i in range(a.shape[1])]
    while len(groups) > 1:
        g = np.stack([a[:, members].sum(axis=1) for members in groups], axis=1)
        unit = g / np.maximum(np.linalg.norm(g, axis=0), 1e-300)
        cosine = np.abs(unit.T @ unit)
        np.fill_diagonal(cosine, -1.0)
        i, j = np.unravel_index(int(np.argmax(cosine)), cosine.shape)
        if cosine[i, j] <= ALIKE and np.linalg.cond(unit) < CONDITION:
            break
        groups[min(i, j)] += groups[max(i, j)]
        del groups[max(i, j)]
    return groups


def term_split(scene: Scene, ours: Image, theirs: Image, mask: np.ndarray,
               passes: Passes | None = None) -> TermSplit | None:
    """Least-squares factors of the term images over ``mask``'s unsaturated pixels, terms
    that cannot be told apart grouped (:func:`_grouped`), each factor with its standard
    error ``sqrt(s^2 (G^T G)^-1)``, ``s^2`` the residual's variance."""
    usable = mask & (ours < 1.0).all(axis=-1) & (theirs < 1.0).all(axis=-1) & (ours > 0.0).any(-1)
    if usable.sum() < 8:
        return None
    terms = term_images(scene, passes)
    if not terms:
        return None
    a = np.stack([terms[n][usable].ravel() for n in terms], axis=1)
    norms = np.linalg.norm(a, axis=0)
    seen = norms > 1e-6 * norms.max()          # a term that lights none of these pixels is left out
    names = [n for n, keep in zip(terms, seen) if keep]
    a = a[:, seen]
    b = (theirs - ours)[usable].ravel()
    groups = _grouped(a)
    g = np.stack([a[:, members].sum(axis=1) for members in groups], axis=1)
    coefficients, *_ = np.linalg.lstsq(g, b, rcond=None)
    residual = b - g @ coefficients
    total = float(b @ b)
    explained = 1.0 - float(residual @ residual) / total if total > 0 else 1.0
    variance = float(residual @ residual) / max(len(b) - len(groups), 1)
    covariance = variance * np.linalg.pinv(g.T @ g)
    errors = np.sqrt(np.maximum(np.diag(covariance), 0.0))
    return TermSplit([TermGroup([names[i] for i in members], 1.0 + float(c), float(e))
                      for members, c, e in zip(groups, coefficients, errors)], explained)


# -- ranking --------------------------------------------------------------------------------

@dataclass
class Explanation:
    """A catalogue entry (or a pair, ``parts``) against the image under test: the share of
    the squared difference its image removes, and whether it is the cause (its image
    explains the image: see :func:`diagnose`) or only the nearest."""

    id: str
    explained: float
    description: str
    cause: bool = False
    parts: tuple[str, ...] = ()
    remains: str = ""       # why a near entry is not the cause: what still fails against it
    partial: bool = False   # the cause of most of the difference; the rest (remains) fails too
    rest_nearest: str = ""  # of a partial cause: the entry that explains most of the rest
    rest_explained: float = 0.0   # and the share of the rest it explains
    same_image: tuple[str, ...] = ()   # entries that draw the same image in this scene
    failing_left: float | None = None  # share of the judged pixels still failing against it

    @property
    def kind(self) -> str:
        """``lighting``, ``shading``, ``rasterisation``, ``encoding``, ``hint``
        (:data:`KINDS`), or ``pair`` for two mistakes together."""
        return "pair" if self.parts else KINDS[self.id]

    @property
    def kinds(self) -> list[str]:
        """The kinds of the mistakes it is made of."""
        return [KINDS[p] for p in self.parts] if self.parts else [self.kind]

    def as_json(self) -> dict[str, Any]:
        out = {"id": self.id, "kind": self.kind, "explained": round(self.explained, 4),
               "cause": self.cause, "description": self.description}
        if self.parts:
            out["parts"] = [{"id": p, "kind": KINDS[p]} for p in self.parts]
        if self.remains:
            out["remains"] = self.remains
        if self.same_image:
            out["same_image"] = list(self.same_image)
        if self.partial:
            out["partial"] = True
            out["rest"] = {"nearest": self.rest_nearest or None,
                           "explained": round(self.rest_explained, 4)}
        return out

    def share_text(self) -> str:
        """The share in percent, never rounded up to 100 when something is left."""
        percent = 100 * self.explained
        whole = f"{percent:.0f}"
        if whole == "100" and self.explained < 1.0:
            return f"{min(percent, 99.9):.1f}" if percent < 99.95 else "99.9+"
        return whole


CAUSE_SHARE = 0.95
"""A mistake that removes this share of the squared difference, leaving no failing region,
explains the image (issue 25)."""
PASSING_SHARE = 0.5
"""A mistake the image passes against is a cause only if it also removes this share (a pair,
:data:`CAUSE_SHARE`): a marginal failure may pass against an unrelated mistake's image too."""
PAIR_GAIN = 0.5
"""A pair is listed only if it removes this share of what the better of its mistakes alone
leaves."""
PAIR_REACH = 0.5
"""A pair is tried only if its two mistakes alone remove this much together: two mistakes
rarely explain more together than the sum of what each explains."""
TIES_SHARE = 0.3
"""A rasterisation mistake is tried under the other tie rules only if it removes this much."""
REMAINDER_SHARE = 0.9
"""An entry that removes this share of the judged squared difference, where no entry or
pair explains all of it, is named the cause of that part, and the rest is reported as
failing on its own (issue 34): the residual's RMS is then at most a third of the
difference's (sqrt(0.1)), so the entry's signature is most of what the eye sees; a real
renderer's lighting bug drawn by a rasteriser that also deviates lands here."""
REST_FAILING = 0.25
"""And against its image at most this share of the pixels that failed against refshade's
may still fail: the entry must move most pixels into the tolerance, not only remove most
of the squared difference (one large term put right can leave every pixel a little off)."""
NEAREST = 3
"""How many nearest entries are listed when no mistake explains the image."""
PAIR_POOL = 5
"""The best single entries tried two at a time (with every rasterisation mistake)."""


HIGHLIGHT_FAMILY = ("phong-blinn-swapped", "viewer-swapped", "viewer-reversed",
                    "specular-not-gated", "specular-times-diffuse", "specular-from-diffuse",
                    "exponents-clamped-128", "light-vector-not-normalised", "three-phong")
"""The entries that change the highlight alone: tried two at a time when the term split
finds only highlights changed and nothing else explains the image (two changes of the
highlight's shape, such as VTK's (R.V)^s with a local viewer, can each make it worse alone,
so neither is among the best single entries)."""


def _only_highlights_changed(terms: Any) -> bool:
    changed = [g for g in terms.groups if g.changed]
    return bool(changed) and all(t.endswith("specular") for g in changed for t in g.terms)


def _levels(image: Image) -> np.ndarray:
    return np.rint(np.clip(image, 0.0, 1.0) * 255.0).astype(np.int16)


def _same_images_together(causes: list[Explanation], drawn: dict[str, np.ndarray],
                          tolerance: float) -> list[Explanation]:
    """Causes whose images in this scene lie within ``tolerance`` levels of each other at
    every pixel as one entry, the others named beside it: no image can tell them apart
    there (the verdict's own tolerance), so they are not two causes."""
    def alike(a: str, b: str) -> bool:
        return a in drawn and b in drawn and int(np.abs(drawn[a] - drawn[b]).max()) <= tolerance

    kept: list[Explanation] = []
    for e in causes:
        twin = next((i for i, k in enumerate(kept) if alike(k.id, e.id)), None)
        if twin is None:
            kept.append(e)
        else:
            kept[twin] = dataclasses.replace(kept[twin], same_image=kept[twin].same_image + (e.id,))
    return kept


def diagnose(scene: Scene, ours: Image, passes: Passes, suspect: Any,
             terms: TermSplit | None = None) -> list[Explanation]:
    """The causes of the image under test (``suspect``, :class:`refshade.tools.check.Suspect`)
    differing from ``ours`` (refshade's linear render), then the nearest entries.

    Each entry's share is ``1 - sum(e(d_variant)) / sum(e(d_ours))``, ``e(d) = max(|d| - 1,
    0)^2``, in levels of 255, over the pixels the verdict judges (the object's away from
    outlines and colour jumps) with ``d`` the image's difference beyond the envelope's
    spread around each render (:meth:`refshade.tools.check.Suspect.energy`), so that
    another rasteriser's coverage along outlines neither makes a cause nor hides one; a
    rasterisation mistake is
    judged under the best fitting of the four tie rules (its pairs under that one). An entry
    is a cause when the image passes the verdict against its variant
    (``suspect.against(variant)``, :class:`refshade.tools.check.Suspect`: the same share,
    regions and bias, under the conformance envelope's spread), or when it removes
    :data:`CAUSE_SHARE` of the squared difference and leaves no failing region. When no
    single entry passes, pairs are tried
    (:data:`PAIR_POOL`). Returns the causes, those the image passes against first, then by
    share, or else the :data:`NEAREST` entries that remove anything, with ``cause`` false."""
    def remaining(image: Image, permuted: Callable[[Image], Image] | None = None
                  ) -> tuple[float, np.ndarray]:
        """The squared difference left against ``image`` over the judged pixels beyond the
        envelope's spread, and the difference (for the verdict against it)."""
        difference = suspect.difference(image, permuted)
        return suspect.energy(difference), difference

    total = suspect.energy(suspect.judged.difference)
    failing_before = 1.0 - suspect.judged.within
    if total == 0.0:
        return []
    found = recipes(scene, suspect.encoding)

    passing: set[str] = set()          # the causes whose image the image passes against
    drawn: dict[str, np.ndarray] = {}  # each cause's image, in 8-bit levels

    def judged(name: str, recipe: Recipe, parts: tuple[str, ...] = ()) -> Explanation:
        remains = ""
        failing_left = None
        permuted = recipe.image if recipe.permutes else None
        image = passes.image(recipe, ours)
        left, difference = remaining(image, permuted)
        explained = 1.0 - left / total
        rasterised = not passes.sampled.exact or recipe.method is not None
        if recipe.rules is not None and recipe.rules.span_bits is not None:
            # a rasteriser's own fraction bits: SPAN_BITS, then halving the step around
            # the best (the fit is unimodal in the bits: each bit halves the steps' error)
            tried = {recipe.rules.span_bits}
            candidates = list(SPAN_BITS)
            for step in (None, 2, 1):
                if step is not None:
                    best = recipe.rules.span_bits
                    candidates = [best - step, best + step]
                for bits in candidates:
                    if bits in tried or not 0 <= bits <= SPAN_BITS[0]:
                        continue
                    tried.add(bits)
                    stepped = dataclasses.replace(
                        recipe, rules=dataclasses.replace(recipe.rules, span_bits=bits))
                    twin = passes.image(stepped, ours)
                    twin_left, twin_difference = remaining(twin, permuted)
                    if 1.0 - twin_left / total > explained:
                        image, recipe = twin, stepped
                        explained, difference = 1.0 - twin_left / total, twin_difference
            if not parts:
                found[name] = recipe
        if recipe.rules is not None and rasterised and not parts and explained >= TIES_SHARE:
            # a mistaken rasterisation has its own tie rule: the best of the four is kept
            for ties in TIES:
                tied = dataclasses.replace(recipe, rules=dataclasses.replace(recipe.rules, ties=ties))
                twin = passes.image(tied, ours)
                twin_left, twin_difference = remaining(twin, permuted)
                if 1.0 - twin_left / total > explained:
                    image, found[name] = twin, tied
                    explained, difference = 1.0 - twin_left / total, twin_difference
        cause = explained >= CAUSE_SHARE
        # two mistakes fit more images than one: a pair must also come within CAUSE_SHARE
        if explained >= (CAUSE_SHARE if parts else PASSING_SHARE):
            verdict = suspect.against(image, permuted, difference)
            if verdict.passed:
                passing.add(name)
            cause = verdict.passed or (cause and not (verdict.regions and verdict.regions[0].eroded))
            failing_left = 1.0 - verdict.within
            if not cause:
                remains = verdict.reasons[0] if verdict.reasons else ""
        if cause:
            drawn[name] = _levels(image)
        description = (" and ".join(DESCRIPTIONS[p] for p in parts) if parts
                       else DESCRIPTIONS[name])
        if recipe.rules is not None and recipe.rules.span_bits is not None:
            description += f" ({recipe.rules.span_bits} fraction bits fit best)"
        return Explanation(name, explained, description, cause, parts, remains,
                           failing_left=failing_left)

    def by_strength(e: Explanation) -> tuple[bool, float]:
        return (e.id not in passing, -e.explained)

    singles: list[Explanation] = []
    hints = {m: r for m, r in found.items() if KINDS[m] == "hint"}
    slices = shares(3)
    with next(slices):
        mistakes = [(m, r) for m, r in found.items() if m not in hints]
        for part, (mistake, recipe) in zip(shares(max(len(mistakes), 1)), mistakes):
            with part:
                singles.append(judged(mistake, recipe))
    # a hint draws the whole scene anew: only where no mistake explains the image
    with next(slices):
        if not any(e.cause for e in singles):
            singles += [judged(m, r) for m, r in hints.items()]
    ranked = sorted(singles, key=by_strength)
    causes = [e for e in ranked if e.cause]
    lead = next((e for e in ranked if e.kind != "hint"), None)
    best_rest: tuple[str, float] = ("", 0.0)      # the entry that explains most of lead's rest
    # a single entry that only comes near (95 % of the energy) leaves room for a pair that
    # explains the image outright
    if not passing:
        with next(slices):
            share = {e.id: e.explained for e in singles}
            pool = [e.id for e in ranked if e.kind != "hint" and e.explained > 0.0][:PAIR_POOL]
            pool += [m for m in RASTER_MISTAKES if m in found and m not in pool]
            tried = list(itertools.combinations(pool, 2))
            if terms is not None and _only_highlights_changed(terms):
                family = [m for m in HIGHLIGHT_FAMILY if m in found]
                tried += [p for p in itertools.combinations(family, 2)
                          if p not in tried and p[::-1] not in tried]
            if lead is not None and lead.explained >= PASSING_SHARE:
                # the rest of an entry that explains most, diagnosed in turn: every other
                # entry on top of it (beside a large mistake a second one's own share is
                # small, so the best few alone would miss it)
                tried += [(lead.id, m) for m in found
                          if m not in hints and m != lead.id and m not in pool]
            pairs = []
            highlights = set(tried) - set(itertools.combinations(pool, 2))
            for a, b in tried:
                # colour stepped along runs depends on where the runs start, which the
                # other rasterisation entry moves: neither alone need come near
                stepped = "fixed-point-spans" in (a, b) and KINDS[a] == KINDS[b]
                if share[a] + share[b] < PAIR_REACH and (a, b) not in highlights and not stepped:
                    continue
                both = found[a].then(found[b])
                # two rasterisation entries together are one renderer's rasteriser
                if both is not None and ({KINDS[a], KINDS[b]} & {"lighting", "shading", "model"}
                                         or KINDS[a] == KINDS[b] == "rasterisation"):
                    alone = max(share[a], share[b])
                    pair = judged(f"{a}+{b}", both, (a, b))
                    if lead is not None and lead.id in (a, b) and lead.explained < 1.0:
                        gain = (pair.explained - lead.explained) / (1.0 - lead.explained)
                        if gain > best_rest[1]:
                            best_rest = (b if a == lead.id else a, gain)
                    if pair.explained - alone >= PAIR_GAIN * (1.0 - alone):   # both add to it
                        pairs.append(pair)
            ranked = sorted(singles + pairs, key=by_strength)
            causes = [e for e in ranked if e.cause]
    if causes:
        return _same_images_together(causes, drawn, suspect.tolerance)
    if (lead is not None and lead.explained >= REMAINDER_SHARE and lead.failing_left is not None
            and lead.failing_left <= REST_FAILING * failing_before):
        # most of the difference is this entry's; what is left fails on its own account
        return [dataclasses.replace(lead, cause=True, partial=True, rest_nearest=best_rest[0],
                                    rest_explained=best_rest[1])]
    return [e for e in ranked if e.explained > 0.0][:NEAREST]
