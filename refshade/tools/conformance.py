"""The conformance envelope: every image an OpenGL 2.1 implementation may draw of a scene.

OpenGL does not fix one image. Where the specification leaves a choice to the
implementation, refshade renders the choice's extremes and keeps, per pixel, the lowest
and the highest value any of them gives; an image is judged by how far it lies outside
that range (:func:`refshade.tools.check.check_image`), on the same rules (share, regions,
bias) as against one render. The freedoms covered, each a
:class:`~refshade.engines.records.Rules`:

* **sub-pixel precision** (OpenGL 2.1 section 3.5 and the invariance rules of appendix A:
  at least 4 bits): vertices snapped to 1/16 of a pixel (round to nearest), and every sample
  moved by 1/16 of a pixel along both diagonals both ways. Snapping moves a vertex by less
  than 1/16 in x and y whatever the rounding, so an edge moves by less than
  ``(|n_x| + |n_y|) / 16`` along its normal; one of the four diagonal moves goes at least
  that far towards either side. refshade's own grid of 1/256 stands for exact coordinates.
* **the tie rule** for samples exactly on a shared edge (3.5.1 asks only for a consistent
  rule): each of the four rules that give an edge its samples by the signs of its
  coefficients (refshade's, its mirror image and the two mixed ones,
  :class:`~refshade.engines.records.Rules` ``ties``).
* **colour interpolation** (3.5.1: eq. 3.9 may approximate the perspective-correct eq. 3.8;
  GL_PERSPECTIVE_CORRECTION_HINT, section 5.6): each render also with its attributes
  linear in window coordinates (a perspective camera only: under glOrtho they agree).
* **the sample pattern** of a supersampled scene (multisampling, 3.2.1, leaves the sample
  locations to the implementation): the regular grid moved by half a sample along both
  diagonals both ways, on top of the 1/16.
* **the highlight's gate** ``f_i = (n . l > 0)`` (2.14.1) decided to OpenGL's precision
  (2.1.1: about 1 part in 10^5): two more shadings, with the gate at ``n . l > -10^-5`` and
  ``n . l > 10^-5``. Where ``n . l`` is zero but for rounding (a light in the plane of the
  surface) the highlight is on or off by the last bits of each implementation's
  arithmetic; elsewhere the two are the same image. Only where the scene has a highlight.

Not rendered, because the tolerance covers them: the conversion to fixed point (2.14.9:
each component is rounded to nearest to at least as many bits as the framebuffer has, so
a lit vertex's colour may be off by half a level before it is interpolated, and an
interpolated value may be truncated, as many rasterisers do: up to 1.5 levels in all,
under the tolerance of 2; truncation's mean of -0.5 is under the bias bound of 0.75);
float32 arithmetic. Not covered at all: polygon antialiasing (GL_POLYGON_SMOOTH), a
sample pattern with other than the scene's count of samples, clipping's new vertices at
other positions than the exact intersections, and (for ``method = "exact"``, which casts
rays through pixel centres) any rasterisation freedom but a supersampled scene's pattern.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .._pipeline import Sampled
from ..encoding import encode
from ..engines.records import Flaw, Rules
from ..image import quantise

__all__ = ["FREEDOMS", "Envelope", "envelope", "envelope_rules"]

TIES = ((-1, 1), (1, 1), (-1, -1))
"""The tie rules other than refshade's ``(1, -1)``: all four consistent ones are rendered."""
SNAP = 1.0 / 16.0
"""OpenGL's coarsest sub-pixel grid (4 bits), in pixels."""

FREEDOMS = {
    "subpixel-4-bit": "vertices snapped to 1/16 pixel, samples moved by 1/16 pixel (3.5, appendix A)",
    "tie-rule": "each consistent rule for samples on shared edges (3.5.1)",
    "screen-linear": "attributes interpolated linearly in window coordinates (3.5.1 eq. 3.9, 5.6)",
    "sample-pattern": "a supersampled scene's samples moved by half a sample (3.2.1)",
    "specular-gate": "the highlight's gate n.l > 0 decided to 1 part in 10^5 (2.1.1, 2.14.1)",
}
"""The freedoms of the envelope, by id, with OpenGL 2.1's sections."""


def envelope_rules(sampled: Sampled) -> tuple[list[Rules], list[str]]:
    """The rasterisation rules whose renders make the envelope of ``sampled``'s scene, and
    the ids of the freedoms they cover (:data:`FREEDOMS`); the first rules are refshade's."""
    scene, ss = sampled.scene, sampled.ss
    pattern = 0.5 if ss > 1 else 0.0                     # in samples
    if sampled.exact:
        if not pattern:
            return [Rules()], []
        return [Rules()] + [Rules(offset=(sx * pattern, sy * pattern))
                            for sx in (-1, 1) for sy in (-1, 1)], ["sample-pattern"]
    move = SNAP * ss + pattern
    rules = [Rules(), *(Rules(ties=t) for t in TIES), Rules(snap=SNAP * ss)]
    rules += [Rules(offset=(sx * move, sy * move)) for sx in (-1, 1) for sy in (-1, 1)]
    freedoms = ["subpixel-4-bit", "tie-rule"] + (["sample-pattern"] if pattern else [])
    if not scene.camera.orthographic:
        rules += [Rules(r.offset, r.scale, r.snap, r.ties, True) for r in rules]
        freedoms.append("screen-linear")
    return rules, freedoms


@dataclass
class Envelope:
    """Per pixel and channel, the lowest and highest value of the envelope's renders, as the
    image under test stores them (encoded, in its precision)."""

    low: np.ndarray             # (H, W, 3) in [0, 1]
    high: np.ndarray
    renders: int
    freedoms: list[str]

    def nearest(self, values: np.ndarray) -> np.ndarray:
        """The values of the envelope nearest to ``values`` (``values`` inside it stay)."""
        return np.clip(values, self.low, self.high)

    def around(self, image: np.ndarray, centre: np.ndarray,
               permuted: Callable[[np.ndarray], np.ndarray] | None = None) -> Envelope:
        """The same spread around another stored image: ``image + (low - centre)`` ...
        (a mistaken render's envelope, without rendering each mistake under every rule);
        ``permuted`` moves the spread as an image mistake moves pixels or channels."""
        below, above = self.low - centre, self.high - centre
        if permuted is not None:
            below, above = permuted(below), permuted(above)
        return Envelope(np.clip(image + below, 0.0, 1.0), np.clip(image + above, 0.0, 1.0),
                        self.renders, self.freedoms)


def stored(image: np.ndarray, encoding: str, bits: int | None) -> np.ndarray:
    """A linear render as an image of ``encoding`` and ``bits`` stores it."""
    return quantise(encode(image, encoding), bits)


def envelope(sampled: Sampled, reference: np.ndarray, encoding: str,
             bits: int | None) -> Envelope:
    """The envelope of ``sampled``'s scene (``reference``: its render under refshade's own
    rules, at hand) as an image of ``encoding`` and ``bits`` stores it."""
    first = stored(reference, encoding, bits)
    rules, freedoms = envelope_rules(sampled)
    low, high = first.copy(), first.copy()

    def widen(image: np.ndarray) -> None:
        image = stored(image, encoding, bits)
        np.minimum(low, image, out=low)
        np.maximum(high, image, out=high)

    rasterised = {sampled.rules: sampled}        # a rasterisation per coverage, shaded twice
    for rule in rules[1:]:
        coverage = rule.same_coverage_as
        if coverage not in rasterised:
            rasterised[coverage] = sampled.under(coverage)
        widen(rasterised[coverage].under(rule).shade().image)
    renders = len(rules)
    if has_highlights(sampled):
        for gate in (Flaw.GATE_OPEN, Flaw.GATE_CLOSED):
            widen(sampled.shade(flaws=int(gate)).image)
        renders += 2
        freedoms = freedoms + ["specular-gate"]
    return Envelope(low, high, renders, freedoms)


def has_highlights(sampled: Sampled) -> bool:
    """Whether a light and a material of ``sampled``'s scene both have a specular colour (a
    matte scene's gate decides nothing)."""
    scene = sampled.scene
    if scene.shading.color_mode != "rgba" or not any(
            light.specular is not None and any(light.specular[:3]) for light in scene.lights):
        return False
    data = sampled.data
    if data is None:                  # ray cast: the materials of the scene's objects
        return any(any(m.specular[:3]) for obj in scene.objects
                   for m in (obj.material, obj.back_material))
    tracked = data.colors is not None and any(
        slots is not None and slots[..., 2].any() for slots in (data.color_front, data.color_back))
    return bool(tracked or data.front.specular.any() or data.back.specular.any())
