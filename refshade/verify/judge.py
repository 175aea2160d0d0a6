"""The one judge: an image (or a set of colours) against an envelope of permitted values.

The object passes when all three hold (the image check's rules, docs/check.md):

1. at least ``share`` (99.9 %) of its pixels are within ``tolerance`` (2) levels, away
   from the jumps of refshade's image (pixels within one pixel of a jump of more than
   :data:`JUMP_LEVELS` between neighbours: pip outlines, creases, a spot's cone, where
   sampling decides the value);
2. no two-dimensional region fails: what fails, eroded by a 3 x 3 square, is empty
   (correct rasterisers differ along polygon edges in lines one or two pixels wide; a
   blob of wrong pixels is a bug however small);
3. the signed mean difference of every channel over the object's pixels away from the
   jumps (as the share is counted) is within :data:`BIAS_LEVELS` of a level (a uniform
   shift below the per-pixel tolerance is still a bug; a shift along edges is sampling).

A set of colours without an image's neighbourhoods (a renderer's lit vertices) is judged
by the same share and bias (:func:`judge_colours`), and a peer's agreement counts its share
the same way (:func:`share_within`). :class:`Suspect` is the image under test as the
diagnosis judges it against a mistaken render.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np

from ..image import (
    channel_max,
    connected_regions,
    dilate_square,
    erode_square,
    level_difference,
    to_8bit,
)
from .envelope import Envelope, stored
from .verdict import BiasFailure, Failure, Region, RegionFailure, ShareFailure

DEFAULT_TOLERANCE = 2
DEFAULT_SHARE = 0.999
BIAS_LEVELS = 0.75
"""Truncating instead of rounding shifts every channel by half a level on average (measured
-0.51 on the die): a correct choice, so the bound is above it; a shift of a whole level
(an ambient or emission a level off) fails."""
ERODE = 3
JUMP_LEVELS = 16
"""Measured on ``scenes/check``: every pixel where a 2 x 2 or 4 x 4 supersampled render
differs from the one-sample one by more than the tolerance lies within one pixel of a
jump of more than 16 levels; smooth shading changes by a few levels a pixel. Away from
those jumps, no correct render tried (supersampled, float32, truncated, Mesa's) has a
single pixel off by more than the tolerance: hence the share of 99.9 %."""


def in_levels(theirs: np.ndarray, ours: np.ndarray, bits: int | None) -> np.ndarray:
    """theirs - ours in levels of 255; integer images differ by whole levels of their own
    precision (computed on integers, so an 8-bit difference is exact)."""
    if bits is None:
        return (theirs - ours) * 255.0
    top = float((1 << bits) - 1)
    steps = np.rint(theirs * top) - np.rint(ours * top)
    return steps if bits == 8 else steps * (255.0 / top)


def failing_regions(failing: np.ndarray) -> list[Region]:
    """Connected (8-neighbour) regions of ``failing``, largest first, each with the pixels
    left after a 3 x 3 erosion (:func:`refshade.image.connected_regions`)."""
    found = connected_regions(failing, erode_square(failing))
    regions = [Region(*values) for values in found]
    regions.sort(key=lambda r: (-r.eroded, -r.pixels))
    return regions


def jumps(levels: np.ndarray) -> np.ndarray:
    """Pixels within one pixel of a jump of more than :data:`JUMP_LEVELS` to a neighbour."""
    levels = levels.astype(np.int16)
    steep = np.zeros(levels.shape[:2], dtype=bool)
    # each of the 4 directions marks both ends of a steep step: the 8 neighbours, each once
    for dy, dx in ((0, 1), (1, 0), (1, 1), (1, -1)):
        h, w = levels.shape[0] - dy, levels.shape[1] - abs(dx)
        a = levels[:h, max(0, -dx):max(0, -dx) + w]
        b = levels[dy:dy + h, max(0, dx):max(0, dx) + w]
        step = level_difference(a, b) > JUMP_LEVELS
        steep[:h, max(0, -dx):max(0, -dx) + w] |= step
        steep[dy:dy + h, max(0, dx):max(0, dx) + w] |= step
    return dilate_square(steep)


@dataclass
class Judgement:
    """An image judged against an envelope (:func:`judge`): what the object's rules say."""

    difference: np.ndarray        # (H, W, 3) levels of 255 outside the envelope, signed
    levels: np.ndarray            # (H, W) the largest channel's |difference|
    failing: np.ndarray           # (H, W) object pixels off by more than the tolerance
    within: float                 # share of the pixels away from jumps within the tolerance
    bias: tuple[float, ...]
    regions: list[Region]
    failures: tuple[Failure, ...]

    @property
    def passed(self) -> bool:
        return not self.failures


def share_within(levels: np.ndarray, tolerance: float) -> float:
    """The share of the judged items (pixels, vertices) whose largest channel difference
    ``levels`` is within ``tolerance``; 1 for none."""
    return 1.0 - float(np.count_nonzero(levels > tolerance)) / levels.size if levels.size else 1.0


def mean_shift(difference: np.ndarray) -> tuple[float, ...]:
    """The signed mean of the judged items' ``difference`` (N, 3) per channel (the bias)."""
    return tuple(float(b) for b in difference.mean(axis=0)) if len(difference) else (0.0, 0.0, 0.0)


def broken(within: float, bias: tuple[float, ...], share: float, tolerance: float,
            of: Literal["pixels", "colours"], region: Region | None = None) -> tuple[Failure, ...]:
    """The rules broken, in the order they are said: the share, a region (images only), the
    bias."""
    failures: list[Failure] = []
    if within < share:
        failures.append(ShareFailure(within, share, tolerance, of))
    if region is not None:
        failures.append(RegionFailure(region))
    if any(abs(b) > BIAS_LEVELS for b in bias):
        failures.append(BiasFailure(bias, BIAS_LEVELS, of))
    return tuple(failures)


def judge_colours(ours: np.ndarray, theirs: np.ndarray, tolerance: float, share: float
                  ) -> tuple[float, float, int, np.ndarray, tuple[Failure, ...]]:
    """(share within, max, worst row, bias, failures) of (N, 3) colours in [0, 1] (a
    renderer's lit vertices): the image's share and bias, without regions (colours have no
    neighbours)."""
    difference = (theirs - ours) * 255.0
    levels = np.abs(difference).max(axis=-1) if len(difference) else np.zeros(0)
    within, bias = share_within(levels, tolerance), mean_shift(difference)
    worst = int(np.argmax(levels)) if len(levels) else 0
    return (within, float(levels.max()) if len(levels) else 0.0, worst, np.asarray(bias),
            broken(within, bias, share, tolerance, "colours"))


def judge(values: np.ndarray, bounds: Envelope, bits: int | None, obj: np.ndarray,
          smooth: np.ndarray, tolerance: float, share: float,
          difference: np.ndarray | None = None) -> Judgement:
    """The object's verdict for stored ``values`` against the envelope ``bounds``: the
    share away from jumps (``smooth``), the regions that survive erosion, the bias
    (``difference``: the values' difference from the envelope, where already at hand)."""
    if difference is None:
        difference = in_levels(values, bounds.nearest(values), bits)
    levels = channel_max(np.abs(difference))
    failing = obj & (levels > tolerance)
    # the share and the bias away from the jumps: a shift along edges is sampling, not a bug
    within = share_within(levels[smooth], tolerance)
    bias = mean_shift(difference[smooth if smooth.any() else obj])
    regions = failing_regions(failing)
    blob = regions[0] if regions and regions[0].eroded else None
    return Judgement(difference, levels, failing, within, bias, regions,
                     broken(within, bias, share, tolerance, "pixels", blob))


ROUNDING_LEVELS = 1.0
"""The part of a pixel's difference that two 8-bit roundings of one colour may make."""


@dataclass
class Suspect:
    """The image under test as the diagnosis judges a mistake: does the render with the
    mistake, under the envelope's spread, pass where refshade's did not?"""

    values: np.ndarray
    bounds: Envelope
    ours: np.ndarray              # refshade's render, stored as the image is
    encoding: str
    bits: int | None
    obj: np.ndarray
    smooth: np.ndarray
    tolerance: float
    share: float
    judged: Judgement            # the verdict against the envelope itself

    def difference(self, image: np.ndarray,
                   permuted: Callable[[np.ndarray], np.ndarray] | None = None) -> np.ndarray:
        """The image's difference (levels of 255, signed) from the envelope's spread around
        ``image`` (linear) in place of refshade's render; ``permuted``: how the mistake moved
        pixels or channels (the spread moves too)."""
        mistaken = stored(image, self.encoding, self.bits)
        bounds = self.bounds.around(mistaken, self.ours, permuted)
        return in_levels(self.values, bounds.nearest(self.values), self.bits)

    def energy(self, difference: np.ndarray) -> float:
        """``sum(max(|d| - 1, 0)^2)`` over the pixels the verdict judges (the object's, away
        from outlines and colour jumps), ``d`` a :meth:`difference`: what a diagnosis entry's
        share is taken over. Outline pixels are another rasteriser's coverage, which the
        verdict does not judge, so they neither make nor block a cause; one level is what
        rounding both images may make (:data:`ROUNDING_LEVELS`)."""
        d = np.abs(difference[self.smooth])
        np.subtract(d, ROUNDING_LEVELS, out=d)
        np.maximum(d, 0.0, out=d)
        return float(np.einsum("ij,ij->", d, d))

    def against(self, image: np.ndarray,
                permuted: Callable[[np.ndarray], np.ndarray] | None = None,
                difference: np.ndarray | None = None) -> Judgement:
        """The verdict on the image against ``image`` (linear) in place of refshade's render
        (``difference``: its :meth:`difference`, where already at hand)."""
        if difference is None:
            difference = self.difference(image, permuted)
        mistaken = stored(image, self.encoding, self.bits)
        # away from the edges of both images: a mistake may move the edges
        smooth = self.smooth & ~jumps(to_8bit(mistaken))
        return judge(self.values, self.bounds, self.bits, self.obj, smooth, self.tolerance,
                     self.share, difference)
