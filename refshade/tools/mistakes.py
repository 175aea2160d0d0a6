"""The classic shading mistakes as substitutions, and the split onto the terms.

The catalogue (:data:`MISTAKES`, :data:`DESCRIPTIONS`) says what each mistake changes;
this module holds no lighting arithmetic. Every variant is a shading pass over the
reference's own samples (:class:`refshade._pipeline.Sampled`: rasterised, or ray cast,
once), by whichever engine renders the scene. Four kinds:

* input mistakes, the shading's inputs changed (:data:`INPUT_MISTAKES`: the viewer, the
  specular model, no ambient, attenuation or spot ignored, one-sided lighting);
* method mistakes, another shading method over the same rasterisation (per-vertex
  lighting, face normals);
* equation mistakes, one step of OpenGL 2.1's equation switched
  (:class:`refshade.engines.records.Flaw`: no ``n . l > 0`` gate on the highlight, the
  interpolated normal or the light vector not normalised, Lambert not clamped, the
  highlight tinted by the diffuse colour), made per pixel, so only in Phong and exact
  scenes;
* image mistakes, the right image written wrongly (sRGB or gamma 2.2 encoded, R and B
  swapped, upside down, sampled at pixel corners instead of centres: the one variant
  rendered anew, since its samples are others).

:func:`term_split` fits the difference, by least squares, as a combination of the
images of each term alone (emission, global ambient, and each light's ambient, diffuse
and specular), each also an input substitution, so that a difference reads
"light 1 specular x 0.80".
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._pipeline import Sampled, render, sample, with_overrides
from .._progress import shares
from ..encoding import srgb_encode
from ..engines.records import Flaw
from ..scene import Scene
from ..shading import MaterialTable, ShadingInput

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

KINDS = {
    **dict.fromkeys(("specular-not-gated", "light-vector-not-normalised", "viewer-swapped",
                     "ambient-missing", "lambert-not-clamped", "specular-times-diffuse",
                     "phong-blinn-swapped", "attenuation-ignored", "spot-ignored",
                     "two-side-ignored"), "lighting"),
    **dict.fromkeys(("normal-not-renormalised", "per-vertex-lighting", "flat-normals"), "shading"),
    "half-pixel-shift": "rasterisation",
    **dict.fromkeys(("srgb-encoded", "gamma-2.2", "channels-swapped", "flipped-vertically"),
                    "encoding"),
}
"""Each mistake's kind: ``lighting`` (the equation or its inputs), ``shading``
(interpolation and normals), ``rasterisation`` (where samples are taken), ``encoding``
(how the right colours are written)."""

Image = np.ndarray
Change = Callable[[ShadingInput], ShadingInput]

INPUT_MISTAKES = ("viewer-swapped", "ambient-missing", "phong-blinn-swapped", "attenuation-ignored",
                  "spot-ignored", "two-side-ignored")
METHOD_MISTAKES = {"per-vertex-lighting": ("gouraud", None), "flat-normals": ("flat", "polygon")}
"""Mistake -> (shading method, constant shading's mode) it shades with instead."""
FLAWS = {"specular-not-gated": Flaw.SPECULAR_NOT_GATED,
         "normal-not-renormalised": Flaw.NORMAL_NOT_RENORMALISED,
         "light-vector-not-normalised": Flaw.LIGHT_VECTOR_NOT_NORMALISED,
         "lambert-not-clamped": Flaw.LAMBERT_NOT_CLAMPED,
         "specular-times-diffuse": Flaw.SPECULAR_TIMES_DIFFUSE}
IMAGE_MISTAKES = ("srgb-encoded", "gamma-2.2", "channels-swapped", "flipped-vertically",
                  "half-pixel-shift")
BLACK = np.zeros(3)


def _lights_changed(data: ShadingInput, **fields: Any) -> ShadingInput:
    return dataclasses.replace(data, lights=[dataclasses.replace(light, **fields)
                                             for light in data.lights])


def input_change(scene: Scene, mistake: str) -> Change | None:
    """How ``mistake`` changes the shading's inputs, or None when it cannot show in the scene
    (no attenuated light for ``attenuation-ignored``, an orthographic viewer that is at
    infinity either way for ``viewer-swapped``...)."""
    lights, lm = scene.lights, scene.light_model
    if mistake == "viewer-swapped":
        if scene.camera.orthographic:
            return None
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
    raise KeyError(mistake)


# -- image mistakes ------------------------------------------------------------------------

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
        return srgb_encode(reference)             # IEC 61966-2-1 (refshade.encoding)
    if mistake == "gamma-2.2":
        return np.power(np.clip(reference, 0.0, 1.0), 1.0 / 2.2)
    if mistake == "channels-swapped":
        return reference[..., ::-1]
    if mistake == "flipped-vertically":
        return reference[::-1]
    if mistake == "half-pixel-shift":
        return corner_sampled(scene)
    raise KeyError(mistake)


class Passes:
    """The diagnosis's shading passes over the reference's samples (``sampled``, found here
    when not given): every variant and term image is a shading of the same rasterisation
    (or the same ray hits), at every sample of the scene.

    (Shading the variants of a supersampled scene at one sample per pixel and adding their
    differences to the reference was tried: 4x cheaper on the die at 2 x 2, but the
    discontinuous variants lose their antialiasing, and ``flat-normals`` fell from 81 % to
    under the 50 % bar.)
    """

    def __init__(self, scene: Scene, sampled: Sampled | None = None):
        self.scene = scene
        self.sampled = sample(scene) if sampled is None else sampled
        self._rasterised: Sampled | None = None if scene.shading.method == "exact" else self.sampled

    def variants(self, requests: dict[str, tuple[Change | None, int]]) -> dict[str, Image]:
        """Mistakes' or terms' images, each the inputs changed and the equation flawed."""
        return {name: self.sampled.shade(change, flaws=flaws).image
                for name, (change, flaws) in requests.items()}

    def by_method(self, method: str, flat: str | None) -> Image:
        """The image shaded by another rasterising method over the same rasterisation (the
        exact method's samples are ray hits: its scene is rasterised once for these)."""
        if self._rasterised is None:
            self._rasterised = sample(with_overrides(self.scene, method="gouraud"))
        return self._rasterised.shade(method=method, flat=flat).image



def variants(scene: Scene, reference: Image, passes: Passes | None = None) -> dict[str, Image]:
    """Each mistake's image of ``scene`` (linear, [0, 1]), shaded by ``passes`` (over the
    reference's samples; made here when not given). Mistakes that cannot show in the scene
    are left out, and so are the equation mistakes of a per-vertex or flat scene (they are
    made per pixel) and the method mistakes that are the scene's own method."""
    passes = Passes(scene) if passes is None else passes
    method = scene.shading.method
    out: dict[str, Image] = {}
    slices = shares(3)
    with next(slices):
        requests: dict[str, tuple[Change | None, int]] = {}
        for mistake in INPUT_MISTAKES:
            change = input_change(scene, mistake)
            if change is not None:
                requests[mistake] = (change, 0)
        if method in ("phong", "exact"):      # the equation is evaluated per pixel
            requests |= {mistake: (None, int(flaw)) for mistake, flaw in FLAWS.items()}
        out |= passes.variants(requests)
    with next(slices):
        for mistake, (instead, flat) in METHOD_MISTAKES.items():
            if instead == method or (mistake == "per-vertex-lighting" and method != "phong"
                                     and method != "exact"):
                continue
            out[mistake] = passes.by_method(instead, flat)
    with next(slices):
        for mistake in IMAGE_MISTAKES:
            out[mistake] = _image_variant(scene, reference, mistake)
    return {m: out[m] for m in MISTAKES if m in out}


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


def term_split(scene: Scene, ours: Image, theirs: Image, mask: np.ndarray,
               passes: Passes | None = None) -> TermSplit | None:
    """Least-squares factors of the term images over ``mask``'s unsaturated pixels."""
    usable = mask & (ours < 1.0).all(axis=-1) & (theirs < 1.0).all(axis=-1) & (ours > 0.0).any(-1)
    if usable.sum() < 8:
        return None
    terms = term_images(scene, passes)
    if not terms:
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

    @property
    def kind(self) -> str:
        """``lighting``, ``shading``, ``rasterisation`` or ``encoding`` (:data:`KINDS`)."""
        return KINDS[self.id]


EXPLAINS = 0.5
"""An explanation is offered when it accounts for at least half of the squared difference."""


def _squared_levels(theirs_levels: Image, image: Image) -> float:
    """``sum((theirs - q)^2)`` with ``q`` the image's 8-bit levels (``round(255 clip(c))``,
    as :func:`refshade.image.to_8bit` rounds), in one buffer."""
    d = np.clip(image, 0.0, 1.0) * 255.0
    np.rint(d, out=d)
    np.subtract(theirs_levels, d, out=d)
    np.multiply(d, d, out=d)
    return float(d.sum())


def diagnose(scene: Scene, ours: Image, theirs: Image,
             passes: Passes | None = None) -> list[Explanation]:
    """The catalogue's mistakes ranked by the share of ``sum((theirs - ours)^2)`` that each
    removes: ``1 - sum((theirs - variant)^2) / sum((theirs - ours)^2)`` over the image,
    in levels of 255 (each variant rounded as an 8-bit image would be)."""
    theirs_levels = theirs * 255.0
    total = _squared_levels(theirs_levels, ours)
    if total == 0.0:
        return []
    found = []
    for mistake, image in variants(scene, ours, passes).items():
        left = _squared_levels(theirs_levels, image)
        found.append(Explanation(mistake, 1.0 - left / total, DESCRIPTIONS[mistake]))
    found.sort(key=lambda e: -e.explained)
    return [e for e in found if e.explained >= EXPLAINS]
