"""Agreement between refshade and a peer renderer's 8-bit image, in levels of 255."""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np

import refshade
from refshade._pipeline import render_detailed
from refshade._raster import SUBPIXEL
from refshade.image import level_difference

# Bounds of the OpenGL cross-check (issue: "to one level in 255")
OPENGL_BOUNDS = {"share_within_1": 0.999, "max_levels": 3, "share_one_only": 0.005,
                 "share_edge_ties": 0.001}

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
    difference: np.ndarray = dataclasses.field(repr=False)
    off_tie_one_level: int = -1

    def passes(self, bounds=OPENGL_BOUNDS) -> bool:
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
    h, w, _ = ours.shape
    padded = np.pad(ours.astype(np.int16), ((1, 1), (1, 1), (0, 0)), mode="edge")
    best = np.full((h, w), np.iinfo(np.int16).max, dtype=np.int16)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            if dy or dx:
                shifted = padded[1 + dy:1 + dy + h, 1 + dx:1 + dx + w]
                best = np.minimum(best, level_difference(shifted, theirs))
    return best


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
        share_within_1=float((diff[counted] <= 1).mean()) if n else 1.0,
        max_levels=int(diff[counted].max()) if n else 0,
        share_one_only=float((union & ~both).sum() / max(int(union.sum()), 1)),
        edge_ties=int(ties.sum()), difference=diff, off_tie_one_level=off_tie)


def like_for_like(scene: refshade.Scene, method: str) -> refshade.Scene:
    """The refshade settings that match what OpenGL computes: Blinn, one sample, GL_FLAT."""
    shading = dataclasses.replace(scene.shading, method=method, specular="blinn", supersample=1,
                                  flat="provoking")
    return dataclasses.replace(scene, shading=shading)


def compare_opengl(scene: refshade.Scene, methods=("gouraud", "flat"),
                   keep: dict | None = None) -> list[LevelAgreement]:
    """refshade's Gouraud and GL_FLAT renders against Mesa's, level by level (``keep``
    receives Mesa's Gouraud image as ``"opengl"``)."""
    from . import opengl

    results = []
    for method in methods:
        matched = like_for_like(scene, method)
        ours = render_detailed(matched)
        gl = opengl.render(matched, method)
        if keep is not None and method == "gouraud":
            keep["opengl"] = gl.image
        results.append(level_agreement(scene.name or scene.source, method,
                                       refshade.to_8bit(ours.image), ours.coverage > 0,
                                       gl.image, gl.covered, ours.edge_margin, ours.image))
    return results


# -- pyrender and Mitsuba: metrics records, model gap apart from implementation error ------

PYRENDER_IMPLEMENTATION = {"ssim": 0.999, "levels": 2, "share": 0.99}
PYRENDER_RASTERISATION = {"levels": 1, "share": 0.999}
MITSUBA_BOUNDS = {"mean_abs": 0.005, "ssim": 0.999, "ciede2000_mean": 0.5}
MITSUBA_SPP = 256
"""At 256 samples per pixel Mitsuba's noise at a pixel straddling a pip edge (reflectance
0.8 against 0.03, so a per-sample standard deviation up to 0.4) is 0.4 / 16 = 0.025, and
far less inside faces: the interior's mean absolute error stays well under 0.005
(measured 0.0011 on the matte die), and SSIM above 0.999 (0.9989 at 64 spp)."""
REFERENCE_SUPERSAMPLE = 8


@dataclass
class PeerRow:
    """One line of ``refshade compare``: a peer, which comparison, its verdict and numbers."""

    scene: str
    peer: str
    comparison: str
    verdict: str              # "pass", "FAIL", "gap" (model gap: reported, not bounded), "n/a"
    numbers: dict = dataclasses.field(default_factory=dict)
    note: str = ""
    seconds: float | None = None    # the peer's render time

    def row(self) -> str:
        shown = "  ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}"
                          for k, v in self.numbers.items())
        return (f"{self.scene:<22} {self.peer:<9} {self.comparison:<15} {self.verdict:<5} {shown}"
                + (f"  ({self.note})" if self.note else ""))


def _levels(a: np.ndarray, b: np.ndarray, mask: np.ndarray) -> np.ndarray:
    return level_difference(a, b)[mask]


def compare_pyrender(scene: refshade.Scene, keep: dict | None = None) -> list[PeerRow]:
    """Model gap, implementation (NumPy prediction of pyrender's BRDF) and rasterisation.

    ``keep``, if given, receives the images: ``"pyrender"`` (8-bit), and the difference
    maps ``"pyrender model gap"`` (linear) and ``"pyrender implementation"`` (levels)."""
    from . import pyrender
    from .metrics import compare_images, interior_mask

    name = scene.name or scene.source
    reason = pyrender.can_render(scene)
    if reason:
        return [PeerRow(name, "pyrender", "all", "n/a", note=reason)]
    single = dataclasses.replace(scene, shading=dataclasses.replace(scene.shading, supersample=1))
    t0 = time.perf_counter()
    theirs = pyrender.render(single)
    seconds = time.perf_counter() - t0
    keep = {} if keep is None else keep
    keep["pyrender"] = theirs.image
    rows = []
    # 1. the model gap: the lecture's Lambert + Phong against pyrender's PBR, both linear
    lecture = render_detailed(single, specular="phong")
    mask = interior_mask(lecture.coverage, theirs.covered.astype(float))
    # pyrender encodes what it shades; its clear colour (the background) is written as is
    decoded = np.where(theirs.covered[..., None], (theirs.image / 255.0) ** 2.2, theirs.image / 255.0)
    gap = compare_images(lecture.image, decoded, mask)
    keep["pyrender model gap"] = np.abs(lecture.image - decoded).max(axis=2) * 255.0
    rows.append(PeerRow(name, "pyrender", "model gap", "gap",
                        {"ssim": gap.ssim, "dE2000": gap.ciede2000_mean, "mean_abs": gap.mean_abs},
                        "lecture Phong vs metallic-roughness PBR, gamma 2.2 decoded", seconds))
    # 2. the implementation: pyrender's own model predicted in NumPy
    predicted, covered = pyrender.predict(single)
    mask = interior_mask(covered.astype(float), theirs.covered.astype(float))
    levels = _levels(predicted, theirs.image, mask)
    keep["pyrender implementation"] = level_difference(predicted, theirs.image)
    m = compare_images(predicted / 255.0, theirs.image / 255.0, mask)
    b = PYRENDER_IMPLEMENTATION
    ok = m.ssim >= b["ssim"] and np.mean(levels <= b["levels"]) >= b["share"]
    rows.append(PeerRow(name, "pyrender", "implementation", "pass" if ok else "FAIL",
                        {"ssim": m.ssim, "<=2 lvl": float(np.mean(levels <= 2)),
                         "max lvl": int(levels.max())}, seconds=seconds))
    # 3. rasterisation: refshade's vertex colours, pyrender's interpolation
    drawn = pyrender.render_gouraud_colours(single)
    ours = render_detailed(single, method="gouraud")
    mask = interior_mask(ours.coverage, drawn.covered.astype(float))
    levels = _levels(refshade.to_8bit(ours.image), drawn.image, mask)
    b = PYRENDER_RASTERISATION
    ok = np.mean(levels <= b["levels"]) >= b["share"]
    rows.append(PeerRow(name, "pyrender", "rasterisation", "pass" if ok else "FAIL",
                        {"<=1 lvl": float(np.mean(levels <= 1)), "max lvl": int(levels.max())}))
    return rows


def compare_mitsuba(scene: refshade.Scene, spp: int = MITSUBA_SPP,
                    keep: dict | None = None) -> list[PeerRow]:
    """refshade's exact method, box-filtered 8 x 8, against Mitsuba at ``spp``; ``keep``
    receives ``"mitsuba"`` (linear image) and ``"mitsuba difference"`` (levels)."""
    from . import mitsuba
    from .metrics import compare_images, interior_mask

    name = scene.name or scene.source
    reason = mitsuba.can_render(scene)
    if reason:
        return [PeerRow(name, "mitsuba", "diffuse", "n/a", note=reason)]
    reference = render_detailed(scene, method="exact", supersample=REFERENCE_SUPERSAMPLE)
    image, seconds = mitsuba.render(scene, spp=spp)
    image = np.clip(image, 0.0, 1.0)
    if keep is not None:
        keep["mitsuba"] = image
        keep["mitsuba difference"] = np.abs(reference.image - image).max(axis=2) * 255.0
    m = compare_images(reference.image, image, interior_mask(reference.coverage))
    b = MITSUBA_BOUNDS
    ok = m.mean_abs <= b["mean_abs"] and m.ssim >= b["ssim"] and m.ciede2000_mean <= b["ciede2000_mean"]
    return [PeerRow(name, "mitsuba", "diffuse", "pass" if ok else "FAIL",
                    {"mean_abs": m.mean_abs, "ssim": m.ssim, "dE2000": m.ciede2000_mean,
                     "spp": spp}, f"{mitsuba.variant()}", seconds)]


def compare_opengl_rows(scene: refshade.Scene, keep: dict | None = None) -> list[PeerRow]:
    """Mesa's GL_SMOOTH and GL_FLAT against refshade; ``keep`` receives ``"opengl"`` (Mesa's
    Gouraud image) and ``"opengl gouraud"``, ``"opengl flat"`` (level differences)."""
    from . import opengl

    name = scene.name or scene.source
    reason = opengl.unavailable()
    rows = []
    for method in ("gouraud", "flat"):
        why_not = reason or opengl.can_render(scene, method)
        if why_not:
            rows.append(PeerRow(name, "opengl", method, "n/a", note=why_not))
            continue
        t0 = time.perf_counter()
        [r] = compare_opengl(scene, methods=(method,), keep=keep)
        if keep is not None:
            keep[f"opengl {method}"] = r.difference
        rows.append(PeerRow(name, "opengl", method, "pass" if r.passes() else "FAIL",
                            {"<=1 lvl": r.share_within_1, "max lvl": r.max_levels,
                             "1 only": r.share_one_only, "ties": r.edge_ties},
                            seconds=time.perf_counter() - t0))
    return rows


PEERS = {"opengl": compare_opengl_rows, "pyrender": compare_pyrender, "mitsuba": compare_mitsuba}


def mitsuba_convergence(scene: refshade.Scene, spps=(1, 4, 16, 64, 256, 1024)) -> list[dict]:
    """Mitsuba's error against the exact reference, and its render time, at each spp."""
    from . import mitsuba
    from .metrics import compare_images, interior_mask

    reference = render_detailed(scene, method="exact", supersample=REFERENCE_SUPERSAMPLE)
    mask = interior_mask(reference.coverage)
    rows = []
    for spp in spps:
        image, seconds = mitsuba.render(scene, spp=spp)
        m = compare_images(reference.image, np.clip(image, 0.0, 1.0), mask)
        rows.append({"spp": spp, "seconds": seconds, "rmse": m.rmse, "mean_abs": m.mean_abs,
                     "ssim": m.ssim, "ciede2000_mean": m.ciede2000_mean})
    return rows
