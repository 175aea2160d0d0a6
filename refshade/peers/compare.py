"""Agreement between refshade and a peer renderer's 8-bit image, in levels of 255, and the
rows of ``refshade compare`` over every peer."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

import refshade
from refshade._progress import shares
from refshade._raster import SUBPIXEL
from refshade.image import level_difference, neighbours
from refshade.verify.judge import share_within

from . import PEERS, get_peer
from .base import Kept, PeerRow

LEVEL_BOUNDS = {"share_within_1": 0.999, "max_levels": 3, "share_one_only": 0.005,
                "share_edge_ties": 0.001}
"""Two renderers computing the same equations: at most 1 level of 255 on 99.9 % of the pixels
both cover, 3 anywhere, 0.5 % of the pixels covered by one only, 0.1 % edge ties."""

ROUNDING_TIE = 0.01
"""A value within this many levels of a rounding boundary (k + 1/2) may round either way in
a peer that computes in float32: a one-level difference there is a rounding tie."""

TIE_MARGIN = 1.0 / SUBPIXEL
"""A sample closer than one snapping step to its triangle's edge is a coverage tie: a
peer that transforms vertices in float32 (Mesa does) may snap a vertex to the
neighbouring 1/256 pixel and give the sample to the triangle across the edge."""


@dataclass
class LevelAgreement:
    """Per-pixel difference between two 8-bit images.

    Attributes
    ----------
    both : pixels covered by both renderers
    share_within_1 : share of ``both`` whose largest channel difference is <= 1 level
    max_levels : largest channel difference over ``both``
    share_one_only : pixels covered by exactly one renderer, over the union
    off_tie_one_level : channels that differ by one level although refshade's value
        (``exact``) is more than :data:`ROUNDING_TIE` from a rounding boundary; -1
        when no exact image was given
    edge_ties : pixels left out of the two statistics above because they are coverage
        ties (:data:`TIE_MARGIN`) and the peer's colour there is, within a level, the
        colour refshade gives a neighbouring pixel: the sample went to the triangle
        across the edge, nothing else
    """

    scene: str
    method: str
    both: int
    share_within_1: float
    max_levels: int
    share_one_only: float
    edge_ties: int
    difference: np.ndarray = field(repr=False)
    off_tie_one_level: int = -1

    def passes(self, bounds: dict[str, float] = LEVEL_BOUNDS) -> bool:
        return (self.share_within_1 >= bounds["share_within_1"]
                and self.max_levels <= bounds["max_levels"]
                and self.share_one_only <= bounds["share_one_only"]
                and self.edge_ties <= bounds["share_edge_ties"] * max(self.both, 1))

    def row(self) -> str:
        verdict = "pass" if self.passes() else "FAIL"
        return (f"{self.scene:<28} {self.method:<8} {self.both:>7} {100 * self.share_within_1:>8.3f}% "
                f"{self.max_levels:>4} {100 * self.share_one_only:>7.3f}% {self.edge_ties:>5}  {verdict}")


HEADER = (f"{'scene':<28} {'method':<8} {'pixels':>7} {'<=1 lvl':>9} {'max':>4} {'1 only':>8} "
          f"{'ties':>5}")


def _neighbour_distance(ours: np.ndarray, theirs: np.ndarray) -> np.ndarray:
    """Per pixel, the smallest largest-channel difference between ``theirs`` and one of
    the 8 neighbours of the pixel in ``ours``."""
    return np.min([level_difference(shifted, theirs) for shifted in neighbours(ours)], axis=0)


def level_agreement(name: str, method: str, ours: np.ndarray, our_cover: np.ndarray,
                    theirs: np.ndarray, their_cover: np.ndarray,
                    edge_margin: np.ndarray | None = None,
                    exact: np.ndarray | None = None) -> LevelAgreement:
    """Compare two 8-bit images over the pixels both cover (see :class:`LevelAgreement`)."""
    both = our_cover & their_cover
    union = our_cover | their_cover
    diff = level_difference(ours, theirs)
    diff = np.where(both, diff, 0)
    ties = np.zeros_like(both)
    if edge_margin is not None:
        ties = both & (diff > 1) & (edge_margin < TIE_MARGIN)
        ties &= _neighbour_distance(ours, theirs) <= 1
    counted = both & ~ties
    off_tie = -1
    if exact is not None:
        one_level = (np.abs(ours.astype(np.int16) - theirs.astype(np.int16)) == 1) & counted[..., None]
        scaled = np.clip(exact, 0.0, 1.0) * 255.0
        off_tie = int((one_level & (np.abs(scaled - np.floor(scaled) - 0.5) > ROUNDING_TIE)).sum())
    n = int(counted.sum())
    return LevelAgreement(
        scene=name, method=method, both=int(both.sum()),
        share_within_1=share_within(diff[counted], 1),
        max_levels=int(diff[counted].max()) if n else 0,
        share_one_only=float((union & ~both).sum() / max(int(union.sum()), 1)),
        edge_ties=int(ties.sum()), difference=diff, off_tie_one_level=off_tie)


def compare_all(scene: refshade.Scene, names: list[str] | None = None,
                kept: dict[str, Kept] | None = None) -> list[PeerRow]:
    """Every peer's rows for ``scene`` (``names``: some peers only); ``kept`` receives each
    peer's images and difference maps by peer name."""
    rows = []
    chosen = names or list(PEERS)
    slices = shares(len(chosen))
    for name in chosen:
        with next(slices):
            peer = get_peer(name)
            keep = Kept()
            rows += peer.compare(scene, keep)
            if kept is not None:
                kept[name] = keep
    return rows
