"""The diagnosis's shading passes: a mistaken image as a :class:`Recipe` over the
reference's own samples (:class:`refshade._pipeline.Sampled`: rasterised, or ray cast,
once), by whichever engine renders the scene:

* ``change``: the shading's inputs changed (the viewer, the specular model, no ambient,
  attenuation or spot ignored, one-sided lighting, lights in world space, the spot
  direction untransformed, colours clamped on input);
* ``method``: another shading method over the same rasterisation (per-vertex lighting,
  face normals);
* ``flaws``: one step of OpenGL 2.1's equation switched
  (:class:`refshade.engines.records.Flaw`);
* ``rules``: the samples taken under other rasterisation rules
  (:class:`refshade.engines.records.Rules`);
* ``image``: the right image written wrongly (encoded, channels swapped, upside down);
* ``scene``: the scene drawn anew (the hint ``analytic-vs-tessellated``).

A pair of recipes composes (:meth:`Recipe.then`: the changes one after the other, the flaws
together, at most one method, one set of rules, merged, and one image step).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .._pipeline import Sampled, TileSet, render, sample, with_overrides
from ..engines.records import Rules
from ..scene import Scene
from ..shading import ShadingInput

Image = np.ndarray
Change = Callable[[ShadingInput], ShadingInput]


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

    def __init__(self, scene: Scene, sampled: Sampled | None = None, tiles: TileSet | None = None):
        self.scene, self.tiles = scene, tiles
        self.sampled = sample(scene) if sampled is None else sampled
        self._rasterised: Sampled | None = None if scene.shading.method == "exact" else self.sampled
        self._under: dict[tuple[bool, Rules], Sampled] = {}

    def variants(self, requests: dict[str, tuple[Change | None, int]]) -> dict[str, Image]:
        """Terms' images, each the inputs changed and the equation flawed."""
        return {name: self.sampled.image(change, flaws=flaws, tiles=self.tiles)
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
        that only writes it wrongly; with tiles, every image is their mosaic, ``reference``
        too: the catalogue's image steps are per pixel or a vertical flip, which the
        mosaic keeps, :mod:`refshade.verify.tiles`)."""
        if recipe.scene is not None:
            if self.tiles is not None:
                return sample(recipe.scene).image(tiles=self.tiles)
            return render(recipe.scene)
        if recipe.change is None and not recipe.flaws and recipe.method is None \
                and recipe.rules is None:
            shaded = reference
        else:
            base = self._base(recipe.method is not None and self.sampled.exact, recipe.rules)
            method, flat = recipe.method or (None, None)
            shaded = base.image(recipe.change, method=method, flat=flat, flaws=recipe.flaws,
                                tiles=self.tiles)
        return shaded if recipe.image is None else recipe.image(shaded)
