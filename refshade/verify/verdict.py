"""The verdict as typed, frozen records: what the judge, the diagnosis and the term split
found, with no words. The words (the text of ``refshade check``, its JSON, the report's
and the sheet's sentences) are made from these records in one place,
:mod:`refshade.tools.words`.

* :class:`Region`, :class:`BackgroundOff`: where the image fails;
* the failures, one record per rule the image breaks (:data:`Failure`):
  :class:`ShareFailure`, :class:`RegionFailure`, :class:`BiasFailure`,
  :class:`BackgroundFailure`;
* :class:`Explanation`: a catalogue entry (or a pair) against the image;
* :class:`TermGroup`, :class:`TermSplit`: the least-squares split onto the terms;
* :class:`Verdict`: all of it for one image.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from .catalogue import KINDS


@dataclass(frozen=True)
class Region:
    """A connected region of failing object pixels: its bounding box (inclusive) and size."""

    x0: int
    y0: int
    x1: int
    y1: int
    pixels: int
    eroded: int             # pixels left after the 3 x 3 erosion (0: a thin line)


def most_common(pixels: np.ndarray) -> tuple[int, ...]:
    """The most common 8-bit colour (the smallest of equally common ones)."""
    packed = pixels.reshape(-1, 3).astype(np.int64) @ np.array([1 << 16, 1 << 8, 1])
    value = int(np.argmax(np.bincount(packed, minlength=1)))
    return (value >> 16, (value >> 8) & 255, value & 255)


@dataclass(frozen=True)
class BackgroundOff:
    """The background's pixels beyond the tolerance: how many, their bounding box
    (inclusive), the largest difference in levels, and their most common colour."""

    pixels: int
    x0: int
    y0: int
    x1: int
    y1: int
    max_levels: float
    theirs: tuple[int, ...]

    @classmethod
    def of(cls, off: np.ndarray, levels: np.ndarray, actual: np.ndarray) -> BackgroundOff | None:
        """``off``: (H, W) the background's pixels beyond tolerance; ``levels``: (H, W) each
        pixel's difference; ``actual``: (H, W, 3) the image as stored."""
        ys, xs = np.nonzero(off)
        if not len(ys):
            return None
        return cls(len(ys), int(xs.min()), int(ys.min()), int(xs.max()), int(ys.max()),
                   float(levels[off].max()), most_common(actual[off]))


# -- the rules an image breaks ---------------------------------------------------------------

@dataclass(frozen=True)
class ShareFailure:
    """Fewer than ``share`` of the judged items within ``tolerance`` (``within`` are):
    ``of`` says which items, the object's pixels away from edges or a set of lit colours."""

    within: float
    share: float
    tolerance: float
    of: Literal["pixels", "colours"] = "pixels"


@dataclass(frozen=True)
class RegionFailure:
    """A region of wrong pixels that survives the erosion: not a line along an edge."""

    region: Region


@dataclass(frozen=True)
class BiasFailure:
    """The judged items shifted on average by ``bias`` (levels, per channel) beyond ``bound``."""

    bias: tuple[float, ...]
    bound: float
    of: Literal["pixels", "colours"] = "pixels"


@dataclass(frozen=True)
class BackgroundFailure:
    """The background differs from the scene's (fewer than the share of its pixels match)."""


Failure = ShareFailure | RegionFailure | BiasFailure | BackgroundFailure
"""One rule the image breaks."""


# -- the diagnosis ---------------------------------------------------------------------------

@dataclass(frozen=True)
class Explanation:
    """A catalogue entry (or a pair, ``parts``) against the image under test: the share of
    the squared difference its image removes, and whether it is the cause (its image
    explains the image: see :func:`refshade.verify.diagnose.diagnose`) or only the nearest."""

    id: str
    explained: float
    description: str
    cause: bool = False
    parts: tuple[str, ...] = ()
    remains: Failure | None = None   # why a near entry is not the cause: what still fails
    partial: bool = False   # the cause of most of the difference; the rest (remains) fails too
    rest_nearest: str = ""  # of a partial cause: the entry that explains most of the rest
    rest_explained: float = 0.0   # and the share of the rest it explains
    same_image: tuple[str, ...] = ()   # entries that draw the same image in this scene
    failing_left: float | None = None  # share of the judged pixels still failing against it

    @property
    def kind(self) -> str:
        """``lighting``, ``model``, ``shading``, ``rasterisation``, ``encoding``, ``hint``
        (:data:`refshade.verify.catalogue.KINDS`), or ``pair`` for two mistakes together."""
        return "pair" if self.parts else KINDS[self.id]

    @property
    def kinds(self) -> list[str]:
        """The kinds of the mistakes it is made of."""
        return [KINDS[p] for p in self.parts] if self.parts else [self.kind]


# -- the term split --------------------------------------------------------------------------

@dataclass(frozen=True)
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

    @property
    def missing(self) -> bool:
        """Whether the factor is 0 within 5 % and twice its error (the terms left out)."""
        return abs(self.factor) <= max(0.05, 2.0 * self.uncertainty)


TERMS_FIT = 0.95
"""The share of the difference a term split must explain for its factors to be said."""


@dataclass(frozen=True)
class TermSplit:
    """``theirs - ours`` as a sum of ``factor - 1`` times each group of terms' image."""

    groups: list[TermGroup]
    explained: float               # share of the squared difference the fit explains

    @property
    def factors(self) -> dict[str, float]:
        """Each term's factor (a group's members share it)."""
        return {term: g.factor for g in self.groups for term in g.terms}

    def most_changed(self, limit: int = 3) -> list[TermGroup]:
        """The groups that differ most; none when the fit explains less than
        :data:`TERMS_FIT` (its factors then bend terms to imitate a difference of another
        shape: a fit, not a finding)."""
        if self.explained < TERMS_FIT:
            return []
        changed = sorted((g for g in self.groups if g.changed), key=lambda g: -abs(g.factor - 1.0))
        return changed[:limit]


# -- the verdict -----------------------------------------------------------------------------

@dataclass(frozen=True)
class TileEstimate:
    """A clearly failing image judged on a sample of tiles (:mod:`refshade.verify.tiles`):
    ``tiles`` of ``side`` x ``side`` pixels holding ``judged`` of the image's ``of`` judged
    pixels; the within share and the diagnosis's shares are estimates there, the within
    share to ``bound`` (1.96 standard errors)."""

    tiles: int
    side: int
    judged: int
    of: int
    bound: float


@dataclass(frozen=True)
class Verdict:
    """An image judged against refshade's render of a scene (the conformance envelope's
    where needed), diagnosed where it fails."""

    failures: tuple[Failure, ...]
    object_pixels: int
    share_within: float                       # over the object's pixels away from jumps
    max_levels: float
    bias: tuple[float, ...]                   # signed mean (theirs - ours) per channel, levels,
                                              # over the object's pixels away from jumps
    regions: list[Region]                     # failing regions, largest first
    background_pixels: int
    background_share_within: float
    background_theirs: tuple[int, ...]        # the most common colour of their background
    background_scene: tuple[int, ...]
    tolerance: float
    share: float
    difference: np.ndarray = field(repr=False)    # (H, W, 3) float, theirs - ours, levels of 255
    reference: np.ndarray = field(repr=False)     # (H, W, 3) uint8, refshade's image, encoded
    actual: np.ndarray = field(repr=False)        # (H, W, 3) uint8, theirs, as stored
    failing: np.ndarray = field(repr=False)       # (H, W) bool
    diagnosis: tuple[Explanation, ...] = ()   # causes first, or the nearest entries
    diagnosed: bool = False                   # whether the diagnosis ran
    terms: TermSplit | None = None
    rmse: float = 0.0
    mean_abs: float = 0.0
    smooth_pixels: int = 0                    # the object's pixels away from jumps
    bits: int | None = 8                      # the image's precision (None: floats)
    encoding: str = "linear"
    size: tuple[int, int] = (0, 0)            # (width, height) compared
    renders: int = 1                          # renders in the envelope
    strict: bool = False                      # compared with refshade's one render only
    enveloped: bool = False                   # failed against it and compared with the envelope
    freedoms: tuple[str, ...] = ()            # the envelope's freedoms
    notes: tuple[str, ...] = ()               # what was done to the image (alpha)
    smooth: np.ndarray | None = field(default=None, repr=False)   # (H, W) the judged pixels
    background_off: BackgroundOff | None = None   # the background's pixels beyond tolerance
    outline_pixels: int = 0                   # along outlines and colour jumps: not judged
    outline_off: int = 0                      # of those, beyond the tolerance (and envelope)
    estimated: TileEstimate | None = None     # judged on tiles: the shares are estimates

    @property
    def passed(self) -> bool:
        return not self.failures

    @property
    def object_failed(self) -> bool:
        """Whether a rule of the object fails (not only the background)."""
        return any(not isinstance(f, BackgroundFailure) for f in self.failures)

    @property
    def causes(self) -> list[Explanation]:
        """The diagnosis's entries that explain the image (``cause`` true)."""
        return [e for e in self.diagnosis if e.cause]

    @property
    def precision(self) -> str:
        return "float" if self.bits is None else f"{self.bits}-bit"

    @property
    def background_matches(self) -> bool:
        return self.background_share_within >= self.share
