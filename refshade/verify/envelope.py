"""The conformance envelope: every image an OpenGL 2.1 implementation may draw of a scene.

OpenGL does not fix one image. Where the specification leaves a choice to the
implementation, refshade renders the choice's extremes: the envelope is that **set of
permitted images**. A pixel of the image under test is within it when it is within the
tolerance of one of them there, and its difference is taken from the nearest one (the one
whose largest channel difference is smallest), not from anywhere between their lowest and
highest values: a value between two permitted images (a highlight half on) is what no
choice draws (:func:`refshade.tools.check.check_image`, on the same rules: share, regions,
bias). The lowest and highest values are kept as well, as the spread the diagnosis moves
around each mistaken render (:meth:`Envelope.around`). The freedoms covered, each a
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
  arithmetic; elsewhere the two are the same image. Only where the scene has a highlight;
  under a perspective camera each also with the attributes linear in window coordinates
  (a renderer may make both choices: as members of a set, the combination is rendered).
* **the depth buffer's bits** (2.11.1 keeps window z to the buffer's precision, the bits
  the implementation's; 4.1.5's GL_LESS keeps the first drawn of equal stored values):
  the depth test on z rounded to 16 bits (:data:`DEPTH_BITS`), rendered only where it
  gives a sample another owner (surfaces within 2^-16 of each other in depth).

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

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .._pipeline import Sampled, TileSet
from ..encoding import encode
from ..engines.records import Rules
from ..image import channel_max, quantise
from ..scene import Scene
from ..shading import ShadingInput

__all__ = ["FREEDOMS", "Envelope", "envelope", "envelope_rules"]

TIES = ((-1, 1), (1, 1), (-1, -1))
"""The tie rules other than refshade's ``(1, -1)``: all four consistent ones are rendered."""
SNAP = 1.0 / 16.0
"""OpenGL's coarsest sub-pixel grid (4 bits), in pixels."""
GATE_PRECISION = 1e-5
"""How far from 0 ``n . l`` may be misjudged: OpenGL 2.1 section 2.1.1 asks floating-point
results to be accurate to about 1 part in 10^5, and ``n . l`` of unit vectors is at most 1."""
DEPTH_BITS = 16
"""The coarsest depth buffer the envelope allows: the bits are the implementation's
(OpenGL 2.1 section 2.11.1 keeps window z to the buffer's precision; 16 bits is the least
that GL implementations and window systems offer for a depth buffer in common use, and what
software rasterisers keep)."""

FREEDOMS = {
    "subpixel-4-bit": "vertices snapped to 1/16 pixel, samples moved by 1/16 pixel (3.5, appendix A)",
    "tie-rule": "each consistent rule for samples on shared edges (3.5.1)",
    "screen-linear": "attributes interpolated linearly in window coordinates (3.5.1 eq. 3.9, 5.6)",
    "sample-pattern": "a supersampled scene's samples moved by half a sample (3.2.1)",
    "specular-gate": "the highlight's gate n.l > 0 decided to 1 part in 10^5 (2.1.1, 2.14.1)",
    "depth-16-bit": "window z kept in a 16-bit depth buffer: surfaces within 2^-16 of each "
                    "other in depth may show either (2.11.1, 4.1.5)",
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
class Apart:
    """Renders kept apart from the spread, only where they differ from the render they were
    taken beside (the highlight's gate: a few pixels where ``n . l`` is zero but for
    rounding): at the flat pixel indices ``at``, their ``values`` (k, n, 3)."""

    at: np.ndarray
    values: np.ndarray

    @classmethod
    def of(cls, members: list[np.ndarray], beside: list[np.ndarray]) -> Apart | None:
        """The ``members`` where each differs from the image ``beside`` it."""
        flat = [m.reshape(-1, 3) for m in members]
        differs = np.zeros(len(flat[0]), dtype=bool)
        for m, b in zip(flat, beside):
            differs |= (m != b.reshape(-1, 3)).any(axis=1)
        at = np.flatnonzero(differs)
        return cls(at, np.stack([m[at] for m in flat])) if len(at) else None

    def moved(self, image: np.ndarray, centre: np.ndarray,
              permuted: Callable[[np.ndarray], np.ndarray] | None) -> Apart | None:
        """The same differences from ``centre`` around ``image`` (``permuted``: moved as an
        image mistake moves pixels or channels)."""
        flat_image, flat_centre = image.reshape(-1, 3), centre.reshape(-1, 3)
        if permuted is None:
            return Apart(self.at, np.clip(flat_image[self.at] + (self.values - flat_centre[self.at]),
                                          0.0, 1.0))
        members = []
        for values in self.values:
            offset = np.zeros_like(flat_centre)
            offset[self.at] = values - flat_centre[self.at]
            members.append(np.clip(image + permuted(offset.reshape(image.shape)), 0.0, 1.0))
        return Apart.of(members, [image] * len(members))


@dataclass
class Envelope:
    """The envelope's renders as the image under test stores them (encoded, in its
    precision): per pixel and channel their lowest and highest value (``low``, ``high``);
    for the image they were built for (``values``), per pixel the value of the nearest
    render (``chosen``); and, for the spread the diagnosis moves around each mistaken
    render, the renders of the highlight's gate kept apart (``apart``: between them lies
    what no choice draws) beside the lowest and highest of the others (``spread``, narrow:
    the rasterisation freedoms move values by a few levels away from edges; None: the same
    as ``low`` and ``high``)."""

    low: np.ndarray             # (H, W, 3) in [0, 1]
    high: np.ndarray
    renders: int
    freedoms: list[str]
    values: np.ndarray | None = None    # the image under test the set was matched to
    chosen: np.ndarray | None = None    # (H, W, 3) per pixel the render nearest to it
    spread: tuple[np.ndarray, np.ndarray] | None = None
    apart: Apart | None = None

    def nearest(self, values: np.ndarray) -> np.ndarray:
        """The permitted values nearest to ``values``: for the image the set was matched to,
        each pixel's nearest render; for any other, per pixel the nearer of the values
        between the spread's lowest and highest and each render kept apart."""
        if self.chosen is not None and values is self.values:
            return self.chosen
        low, high = self.spread or (self.low, self.high)
        nearest = np.clip(values, low, high)
        if self.apart is not None:
            at = self.apart.at
            flat, theirs = nearest.reshape(-1, 3), values.reshape(-1, 3)[at]
            near = _Nearest(theirs, flat[at])
            for member in self.apart.values:
                near.offer(member)
            flat[at] = near.chosen
        return nearest

    def around(self, image: np.ndarray, centre: np.ndarray,
               permuted: Callable[[np.ndarray], np.ndarray] | None = None) -> Envelope:
        """The same envelope around another stored image: ``image + (low - centre)``, each
        render kept apart likewise (a mistaken render's envelope, without rendering each
        mistake under every rule); ``permuted`` moves the differences as an image mistake
        moves pixels or channels. Its ``low`` and ``high`` are the moved spread's."""
        def moved(values: np.ndarray) -> np.ndarray:
            offset = values - centre
            return np.clip(image + (offset if permuted is None else permuted(offset)), 0.0, 1.0)

        low, high = self.spread or (self.low, self.high)
        return Envelope(moved(low), moved(high), self.renders, self.freedoms,
                        apart=None if self.apart is None
                        else self.apart.moved(image, centre, permuted))


class _Nearest:
    """Per pixel, the member of a set of images nearest to ``values`` (largest channel
    difference; the first of equally near ones), kept as the members arrive; images or
    (n, 3) pixels alike."""

    def __init__(self, values: np.ndarray, first: np.ndarray):
        self.values, self.chosen = values, np.array(first, dtype=np.float64)
        self.scratch = np.empty_like(self.chosen)
        self.distance = self._distance(first)

    def _distance(self, member: np.ndarray) -> np.ndarray:
        d = np.subtract(self.values, member, out=self.scratch)
        np.abs(d, out=d)
        return channel_max(d)

    def offer(self, member: np.ndarray) -> None:
        distance = self._distance(member)
        closer = distance < self.distance
        np.copyto(self.chosen, member, where=closer[..., None])
        np.minimum(self.distance, distance, out=self.distance)


def _gated(gate: float) -> Callable[[ShadingInput], ShadingInput]:
    """The shading pass with the highlight's gate at ``n . l > gate`` (an input of the pass,
    :attr:`refshade.shading.ShadingInput.specular_gate`: a freedom, not a mistake)."""
    return lambda data: dataclasses.replace(data, specular_gate=gate)


def stored(image: np.ndarray, encoding: str, bits: int | None) -> np.ndarray:
    """A linear render as an image of ``encoding`` and ``bits`` stores it."""
    return quantise(encode(image, encoding), bits)


def envelope(sampled: Sampled, reference: np.ndarray, encoding: str,
             bits: int | None, values: np.ndarray | None = None,
             onto: np.ndarray | None = None, tiles: TileSet | None = None) -> Envelope:
    """The envelope of ``sampled``'s scene (``reference``: its render under refshade's own
    rules, at hand) as an image of ``encoding`` and ``bits`` stores it, matched to the
    image under test ``values`` (stored) where given; with ``onto`` (stored), every render
    moved by its difference from the reference onto that image (a stored reference's
    envelope). With ``tiles``, on those alone: ``reference``, ``values`` and ``onto`` are
    their mosaics, and so is every render (:meth:`Sampled.image`)."""
    first = stored(reference, encoding, bits)
    rules, freedoms = envelope_rules(sampled)
    centre = first
    if onto is not None:
        first = onto
    low, high = first.copy(), first.copy()
    near = None if values is None else _Nearest(values, first)

    def widen(image: np.ndarray) -> np.ndarray:
        image = stored(image, encoding, bits)
        if onto is not None:
            image = np.clip(onto + (image - centre), 0.0, 1.0)
        np.minimum(low, image, out=low)
        np.maximum(high, image, out=high)
        if near is not None:
            near.offer(image)
        return image

    rasterised = {sampled.rules: sampled}        # a rasterisation per coverage, shaded twice
    linear = Rules(screen_linear=True)
    beside = {sampled.rules: first}          # the renders the gate's are kept apart beside
    made = {sampled.rules: first}            # each member's stored image
    for rule in rules[1:]:
        coverage = rule.same_coverage_as
        if coverage not in rasterised:
            rasterised[coverage] = sampled.under(coverage)
        # a tie rule that gives no sample another owner draws the image its twin under
        # refshade's rule draws: that member is the same image, not shaded again
        untied = dataclasses.replace(rule, ties=Rules().ties)
        if (rule.ties != untied.ties and untied in made and sampled.keep
                and rasterised[coverage].same_owners(rasterised[untied.same_coverage_as])):
            image = made[untied]
        else:
            image = widen(rasterised[coverage].under(rule).image(tiles=tiles))
        made[rule] = image
        if rule == linear:
            beside[rule] = image
    renders = len(rules)
    depth = None if sampled.exact else sampled.under(Rules(depth_bits=DEPTH_BITS))
    if depth is not None and not depth.same_owners(sampled):
        # only where surfaces lie within 2^-16 of each other does the coarse buffer decide
        # otherwise: coincident or touching surfaces, closed meshes along their outlines
        widen(depth.image(tiles=tiles))
        renders += 1
        freedoms = freedoms + ["depth-16-bit"]
    spread = None
    apart = None
    if has_highlights(sampled):
        spread = (low.copy(), high.copy())
        gated, centres = [], []
        for rule, centre_of_rule in beside.items():
            gate_base = rasterised[rule.same_coverage_as].under(rule)
            for gate in (-GATE_PRECISION, GATE_PRECISION):
                gated.append(widen(gate_base.image(_gated(gate), tiles=tiles)))
                centres.append(centre_of_rule)
                renders += 1
        # beside the render of its own interpolation a gate decides only a few pixels;
        # elsewhere that render, a member of the spread, stands for it
        apart = Apart.of(gated, centres)
        freedoms = freedoms + ["specular-gate"]
    return Envelope(low, high, renders, freedoms, values,
                    None if near is None else near.chosen, spread, apart)


def lights_have_highlights(scene: Scene) -> bool:
    """Whether the scene is lit in RGBA and a light has a specular colour."""
    return scene.shading.color_mode == "rgba" and any(
        light.specular is not None and any(light.specular[:3]) for light in scene.lights)


def scene_has_highlights(scene: Scene) -> bool:
    """Whether a light and a material of ``scene``'s objects both have a specular colour
    (the materials as the scene gives them: no glColorMaterial tracking)."""
    return lights_have_highlights(scene) and any(
        any(m.specular[:3]) for obj in scene.objects for m in (obj.material, obj.back_material))


def has_highlights(sampled: Sampled) -> bool:
    """Whether a light and a material of ``sampled``'s scene both have a specular colour (a
    matte scene's gate decides nothing)."""
    scene = sampled.scene
    data = sampled.data
    if data is None:                  # ray cast: the materials of the scene's objects
        return scene_has_highlights(scene)
    if not lights_have_highlights(scene):
        return False
    tracked = data.colors is not None and any(
        slots is not None and slots[..., 2].any() for slots in (data.color_front, data.color_back))
    return bool(tracked or data.front.specular.any() or data.back.specular.any())
