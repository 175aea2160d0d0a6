"""A clearly failing image judged on a fixed sample of tiles: the envelope and the diagnosis
shaded only there.

An image that fails against refshade's render on many pixels fails for certain when, on
any subset of its pixels, more fail against the conformance envelope than the whole image
may have fail (:data:`~refshade.verify.judge.DEFAULT_SHARE`): pixels found failing on the
subset fail in the whole image too. Such an image needs neither the envelope nor the
diagnosis's mistaken renders at every pixel: both are shaded on :class:`Tiles` (the
shading of the other pixels skipped, :meth:`refshade._pipeline.Sampled.shade_tiles`) and
judged there, by the same judge, on the tiles laid side by side (:meth:`Tiles.mosaic`).

The tiles are :data:`TILE` x :data:`TILE` pixels on a grid over the upper half of the image,
each with its mirror image in the lower half, drawn at random (a fixed seed: the same image
is always judged on the same tiles) among the pairs that hold pixels the verdict judges.
Laid out as ``t_0 .. t_(K-1), m_(K-1) .. m_0`` (each mirror ``m_i`` in its own orientation),
the mosaic of a vertically flipped image is the flipped mosaic, and a per-pixel change (a
channel swap, an encoding) commutes with it: every image step of the catalogue
(:mod:`refshade.verify.catalogue`) applies to the mosaic as to the image. Only a tile's
inner pixels, :data:`BORDER` from its sides, are judged: a pixel's colour jump
(:func:`refshade.verify.judge.jumps`) is decided by pixels at most two away and a region's
erosion by pixels one away, so neither reads a neighbouring tile.

The shares the verdict and the diagnosis give are then estimates over the tiles' pixels.
Their standard error is that of a ratio estimate over pairs drawn without replacement
(cluster sampling: Cochran, *Sampling Techniques*, 3rd ed., section 6.5, eq. 6.13, with
the finite-population correction), estimated in strata of the difference from refshade's
render (:data:`STRATA`); the bound given is 1.96 of them.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from .._pipeline import Sampled
from .envelope import Envelope, envelope
from .judge import Judgement, broken, judge, mean_shift
from .verdict import Failure, TileEstimate

__all__ = ["BORDER", "PAIRS", "TILE", "OnTiles", "Tiles", "on_tiles"]

TILE = 16
"""A tile's side in pixels."""
BORDER = 2
"""Pixels along a tile's sides that are shaded but not judged (a jump is decided two pixels
away)."""
PAIRS = 24
"""Pairs of tiles drawn (48 tiles of 256 pixels: 12,288 shaded, up to 6,912 judged); a
smaller image draws as many as a third of the pairs holding judged pixels, at least
:data:`FEWEST` (a smaller one is judged whole: a sample would be most of it, or too few
pairs to estimate a share's error from). Measured on the check scenes' mistaken renders at
640 x 480 (``bench/verdict_rates.py --size 640x480`` against ``--whole``): 16, 24 and 32
pairs all name the whole image's cause in every case; the within share fell outside its
bound in 9 of 90, 4 of 89 and 4 of 96 verdicts judged on tiles; the failing check of the
die took 0.43, 0.52 and 0.61 s (whole: 2.46 s, alternating in one process)."""
AT_LEAST = 3
FEWEST = 16
SEED = 20261225


@dataclass(frozen=True, eq=False)
class Tiles:
    """The tiles of an image of ``size`` (height, width): ``corners`` (2K, 2), each tile's
    top-left pixel (y, x) in mosaic order; ``pairs_in_image``: the pairs they were drawn from."""

    corners: np.ndarray
    size: tuple[int, int]
    pairs_in_image: int

    @classmethod
    def choose(cls, judged: np.ndarray, pairs: int = PAIRS) -> Tiles | None:
        """Tiles over the pixels ``judged`` (H, W), or None where the image has too few pairs
        holding any for a sample to be worth taking."""
        height, width = judged.shape
        inner = np.zeros((TILE, TILE), dtype=bool)
        inner[BORDER:TILE - BORDER, BORDER:TILE - BORDER] = True
        candidates = []
        for y in range(0, height // 2 - TILE + 1, TILE):
            mirror = height - y - TILE
            for x in range(0, width - TILE + 1, TILE):
                if (judged[y:y + TILE, x:x + TILE] & inner).any() \
                        or (judged[mirror:mirror + TILE, x:x + TILE] & inner).any():
                    candidates.append((y, x))
        pairs = min(pairs, len(candidates) // AT_LEAST)
        if pairs < FEWEST:
            return None
        rng = np.random.default_rng(SEED)
        drawn = sorted(rng.choice(len(candidates), size=pairs, replace=False))
        top = [candidates[i] for i in drawn]
        mirrors = [(height - y - TILE, x) for y, x in reversed(top)]
        return cls(np.array(top + mirrors, dtype=np.int64), (height, width), len(candidates))

    @property
    def count(self) -> int:
        return len(self.corners)

    @property
    def side(self) -> int:
        return TILE

    @functools.cached_property
    def _index(self) -> tuple[np.ndarray, np.ndarray]:
        """Per mosaic pixel its row and column in the image: (count * TILE, TILE) each."""
        offset = np.arange(TILE)
        rows = (self.corners[:, 0, None] + offset).reshape(-1, 1).repeat(TILE, axis=1)
        cols = np.broadcast_to(self.corners[:, 1, None, None] + offset, (self.count, TILE, TILE))
        return rows, cols.reshape(-1, TILE)

    def mosaic(self, image: np.ndarray) -> np.ndarray:
        """The tiles of ``image`` (H, W, ...) stacked: (count * TILE, TILE, ...)."""
        rows, cols = self._index
        return image[rows, cols]

    def mask(self) -> np.ndarray:
        """(H, W): the pixels the tiles cover."""
        covered = np.zeros(self.size, dtype=bool)
        covered[self._index] = True
        return covered

    def inner(self) -> np.ndarray:
        """(count * TILE, TILE): the mosaic's judged part, each tile's pixels away from its
        sides (:data:`BORDER`)."""
        inner = np.zeros((self.count, TILE, TILE), dtype=bool)
        inner[:, BORDER:TILE - BORDER, BORDER:TILE - BORDER] = True
        return inner.reshape(-1, TILE)

    @functools.cached_property
    def _bands(self) -> dict[tuple[int, int, int, int], tuple[np.ndarray, np.ndarray]]:
        return {}

    def band_samples(self, rows: range, ss: int, width: int) -> tuple[np.ndarray, np.ndarray]:
        """For a band of sample ``rows`` (whole pixel rows) of an image ``width`` samples wide,
        the tiles' pixels in it: each one's ``ss`` x ``ss`` sample indices in the band, in
        row order (k, ss * ss), and its flat position in the mosaic (k,); kept per band (every
        pass of a check asks again)."""
        key = (rows.start, rows.stop, ss, width)
        if key not in self._bands:
            self._bands[key] = self._band_samples(rows, ss, width)
        return self._bands[key]

    def _band_samples(self, rows: range, ss: int, width: int) -> tuple[np.ndarray, np.ndarray]:
        pixel_rows, pixel_cols = self._index
        first, stop = rows.start // ss, rows.stop // ss
        at = np.flatnonzero((pixel_rows.ravel() >= first) & (pixel_rows.ravel() < stop))
        y, x = pixel_rows.ravel()[at] - first, pixel_cols.ravel()[at]
        block = (np.arange(ss)[:, None] * width + np.arange(ss)[None, :]).ravel()
        return (y * ss * width + x * ss)[:, None] + block[None, :], at

    def ratio(self, part: np.ndarray, whole: np.ndarray) -> tuple[float, float]:
        """The share ``part`` / ``whole`` (mosaic masks, (count * TILE, TILE), ``part`` within
        ``whole``) and its variance as a ratio estimate over the pairs drawn (Cochran eq.
        6.13, with the finite-population correction), never under that of a share of
        ``(part + 1) / (whole + 2)`` among ``whole`` independent pixels (a share seen as 0
        or 1 on the tiles is not known to be exactly that)."""
        k = self.count // 2
        tile = np.arange(self.count)
        pair = np.minimum(tile, self.count - 1 - tile)
        f = np.bincount(pair, part.reshape(self.count, -1).sum(axis=1), minlength=k)
        n = np.bincount(pair, whole.reshape(self.count, -1).sum(axis=1), minlength=k)
        total = float(n.sum())
        if k < 2 or total == 0:
            return 0.0, 0.25
        share = float(f.sum()) / total
        spread = float(np.sum((f - share * n) ** 2)) / (k - 1)
        clustered = (1.0 - k / self.pairs_in_image) * spread / (k * n.mean() ** 2)
        smoothed = (f.sum() + 1.0) / (total + 2.0)
        return share, max(clustered, smoothed * (1.0 - smoothed) / total)


STRATA = (1.0, 2.0, 4.0, 8.0)
"""Levels beyond the tolerance against refshade's render that bound the strata in which the
share the envelope brings within is estimated apart: the envelope's renders differ from
refshade's by a few levels, so a pixel just beyond the tolerance is brought within far more
often than one far beyond it (post-stratification: each stratum's count is known in the
whole image, only its rate is estimated)."""


def _rescued(tiles: Tiles, strict_levels: np.ndarray, smooth: np.ndarray,
             smooth_t: np.ndarray, rescued_t: np.ndarray, tolerance: float) -> tuple[float, float]:
    """The share of the image's judged pixels (``smooth``; on the tiles, ``smooth_t``) that
    fail against refshade's render (``strict_levels``, (H, W)) and that the envelope brings
    within, estimated from the tiles' (``rescued_t``, mosaic) stratum by stratum
    (:data:`STRATA`), and 1.96 standard errors of it."""
    excess = strict_levels - tolerance
    excess_t = tiles.mosaic(excess)
    edges = (0.0, *STRATA, np.inf)
    judged = max(int(smooth.sum()), 1)
    estimate = variance = 0.0
    for low, high in zip(edges[:-1], edges[1:]):
        stratum = smooth & (excess > low) & (excess <= high)
        count = int(stratum.sum())
        if not count:
            continue
        stratum_t = smooth_t & (excess_t > low) & (excess_t <= high)
        rate, rate_variance = tiles.ratio(rescued_t & stratum_t, stratum_t)
        weight = count / judged
        estimate += weight * rate
        variance += weight ** 2 * rate_variance
    return estimate, 1.96 * float(np.sqrt(variance))


TRIED_FROM = 0.01
"""The share of judged pixels failing against refshade's own render from which an image is
first judged on tiles (ten times what may fail): below it, the envelope may well rescue
enough of them that the whole image is needed anyway."""


@dataclass(frozen=True, eq=False)
class OnTiles:
    """A clearly failing image judged on :class:`Tiles`: the mosaics of the image under
    test (``values``, stored), of refshade's render (``ours``, stored; ``own``, linear),
    of the object's and the judged pixels (``obj``, ``smooth``: inner pixels only), the
    envelope there (``bounds``) and the verdict there (``judged``, its ``within`` share);
    the whole image's ``failures``, with the share estimated (``estimate``)."""

    tiles: Tiles
    values: np.ndarray
    ours: np.ndarray
    own: np.ndarray
    obj: np.ndarray
    smooth: np.ndarray
    bounds: Envelope
    judged: Judgement
    within: float                 # the whole image's share within the envelope, estimated
    failures: tuple[Failure, ...]
    bias: tuple[float, ...]       # the whole image's bias against the envelope, estimated
    estimate: TileEstimate


def on_tiles(sampled: Sampled, own: np.ndarray, ours: np.ndarray, values: np.ndarray,
             encoding: str, bits: int | None, obj: np.ndarray, smooth: np.ndarray,
             tolerance: float, share: float, strict: Judgement,
             onto: np.ndarray | None = None) -> OnTiles | None:
    """The image ``values`` (stored) judged on tiles against the envelope there, where it
    fails against refshade's render (``strict``, its judgement; ``own``, linear, and
    ``ours``, stored: that render) on at least :data:`TRIED_FROM` of the judged pixels
    ``smooth`` and, on the tiles, more pixels fail against the envelope than the whole image
    may have fail: then it fails for certain. None otherwise (the whole image is needed).

    The failures are the judge's rules (:func:`refshade.verify.judge.broken`) applied to the
    whole image's estimates: the within share is the whole image's against refshade's
    render plus the share the envelope brings within, estimated on the tiles (a difference
    estimate: the known part is not sampled), and the bias likewise; a failing region is
    the whole image's largest against refshade's render, reported where the tiles, judged
    against the envelope (:func:`refshade.verify.judge.judge`), hold one too."""
    judged_count = int(smooth.sum())
    if 1.0 - strict.within < TRIED_FROM or not judged_count:
        return None
    tiles = Tiles.choose(obj & smooth)
    if tiles is None:
        return None
    inner = tiles.inner()
    mosaic = tiles.mosaic
    values_t, ours_t, own_t = mosaic(values), mosaic(ours), mosaic(own)
    obj_t, smooth_t = mosaic(obj) & inner, mosaic(smooth) & inner
    bounds = envelope(sampled, own_t, encoding, bits, values_t,
                      onto=None if onto is None else mosaic(onto), tiles=tiles)
    judged = judge(values_t, bounds, bits, obj_t, smooth_t, tolerance, share)
    failing = smooth_t & (judged.levels > tolerance)
    if int(failing.sum()) <= (1.0 - share) * judged_count:
        return None
    # the whole image's share within refshade's render is known; the envelope's part, the
    # pixels it brings within (a few along edges, where it spreads), is what is estimated
    rescued = smooth_t & (mosaic(strict.levels) > tolerance) & ~failing
    brought, bound = _rescued(tiles, strict.levels, smooth, smooth_t, rescued, tolerance)
    within = strict.within + brought
    # the bias likewise: refshade's render's, moved by the envelope's part on the tiles
    moved = mean_shift(judged.difference[smooth_t] - mosaic(strict.difference)[smooth_t])
    bias = tuple(b + m for b, m in zip(strict.bias, moved))
    blob = None
    if judged.regions and judged.regions[0].eroded and strict.regions and strict.regions[0].eroded:
        blob = strict.regions[0]
    estimate = TileEstimate(tiles.count, TILE, int(smooth_t.sum()), judged_count,
                            bound)
    return OnTiles(tiles, values_t, ours_t, own_t, obj_t, smooth_t, bounds, judged, within,
                   broken(within, bias, share, tolerance, "pixels", blob), bias, estimate)
