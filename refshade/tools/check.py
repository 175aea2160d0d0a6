"""``refshade check``: is somebody else's rendering of a scene right?

The other image (a PNG from a shader, an engine, a GL port) is compared with
refshade's render of the same scene, level by level of 255, leaving out the pixels
within one pixel of an object's outline (where rasterisers legitimately sample
silhouettes differently).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._pipeline import render_detailed
from ..image import level_difference, load_image, save_image, silhouette_band, to_8bit
from ..scene import Scene

DEFAULT_TOLERANCE = 2
DEFAULT_SHARE = 0.99
TOLERANCE_HELP = (
    "A pixel passes when every channel is within TOLERANCE levels of 255 (default 2): Mesa's "
    "fixed-function OpenGL, computing the same equations in float32, stays within 1 level of "
    "refshade on 99.9 %% of the pixels of the OpenGL catalogue, and one more level allows for "
    "a different but correct interpolation order. The image passes when at least SHARE of the "
    "compared pixels pass (default 0.99): a rasteriser may give a pixel on an internal "
    "polygon edge to the neighbouring polygon. Pixels within one pixel of an outline are left "
    "out.")


class CheckError(ValueError):
    """Bad input to a check (unreadable image, wrong size): a one-line message."""


@dataclass
class Verdict:
    passed: bool
    compared: int
    share_within: float
    max_levels: int
    rmse: float
    mean_abs: float
    tolerance: int
    share: float
    difference: np.ndarray      # (H, W) largest channel difference in levels

    def report(self) -> str:
        return (f"pixels compared {self.compared}, within {self.tolerance} levels "
                f"{100 * self.share_within:.3f} % (needed {100 * self.share:g} %), "
                f"max {self.max_levels} levels, RMSE {self.rmse:.5f}, mean abs {self.mean_abs:.5f}"
                f"\n{'PASS' if self.passed else 'FAIL'}")


def read_other_image(image, expected: tuple[int, int]) -> np.ndarray:
    """The other image as 8-bit (H, W, 3); a path, a uint8 or a float array in [0, 1]."""
    if isinstance(image, (str, os.PathLike)):
        try:
            pixels = to_8bit(load_image(image))
        except FileNotFoundError:
            raise CheckError(f"{image}: no such file") from None
        except Exception as exc:       # Pillow raises several types for a bad file
            raise CheckError(f"{image}: not a readable image ({type(exc).__name__})") from None
    else:
        array = np.asarray(image)
        pixels = array[..., :3] if array.dtype == np.uint8 else to_8bit(array[..., :3])
    if pixels.shape[:2] != expected:
        raise CheckError(f"{image if isinstance(image, (str, os.PathLike)) else 'image'}: "
                         f"{pixels.shape[1]}x{pixels.shape[0]} pixels, the scene is "
                         f"{expected[1]}x{expected[0]}")
    return pixels


def check_image(scene: Scene, image, tolerance: int = DEFAULT_TOLERANCE,
                share: float = DEFAULT_SHARE) -> Verdict:
    """Compare ``image`` with refshade's render of ``scene`` (see :data:`TOLERANCE_HELP`)."""
    reference = render_detailed(scene, margins=False)
    ours = to_8bit(reference.image)
    theirs = read_other_image(image, ours.shape[:2])
    levels = level_difference(ours, theirs)
    compared = ~silhouette_band(reference.coverage)
    diff = (ours.astype(np.float64) - theirs)[compared] / 255.0
    within = float(np.mean(levels[compared] <= tolerance)) if compared.any() else 1.0
    return Verdict(passed=within >= share, compared=int(compared.sum()), share_within=within,
                   max_levels=int(levels[compared].max()) if compared.any() else 0,
                   rmse=float(np.sqrt(np.mean(diff**2))) if diff.size else 0.0,
                   mean_abs=float(np.mean(np.abs(diff))) if diff.size else 0.0,
                   tolerance=tolerance, share=share, difference=np.where(compared, levels, 0))


def save_difference(verdict: Verdict, path: Path) -> Path:
    """The difference as an image: black where equal, red where over the tolerance, grey
    levels below it (x 255 / tolerance so that small differences show)."""
    levels = verdict.difference.astype(np.float64)
    grey = np.clip(levels / max(verdict.tolerance, 1), 0, 1)[..., None] * 0.6
    image = np.repeat(grey, 3, axis=2)
    image[levels > verdict.tolerance] = (1.0, 0.1, 0.1)
    return save_image(image, path)
