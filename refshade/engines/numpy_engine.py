"""The NumPy engine: the oracle. Every function here has the signature of its twin in
:mod:`refshade.engines.numba_engine` (the rasterisation's steps are :mod:`refshade._raster`'s
own functions); the arithmetic lives in the modules the lecture's steps are named after
(:mod:`refshade._raster` for OpenGL 2.1 chapter 3's rasterisation, :mod:`refshade.shading`
for the shading methods, :mod:`refshade.lighting` for section 2.14.1's equation, the
shapes' own ray intersections), which import no compiled code.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .. import _raster, shading
from .._raster import classify, depth_planes, owners, setup_triangles, weight_planes, weights
from .records import Fragments, Setup

__all__ = ["NAME", "classify", "setup_triangles", "depth_planes", "owners", "weight_planes",
           "weights", "shade_fragments", "shade_band", "shade_points", "box_mean", "intersect",
           "start_render"]

if TYPE_CHECKING:
    from ..shading import ShadingInput
    from ..shapes import Shape

NAME = "numpy"


def shade_fragments(data: ShadingInput, fragments: Fragments, rows: range, width: int,
                    method: str, flat: str, clear: np.ndarray, flaws: int = 0) -> np.ndarray:
    """The band's samples: the clear colour, and each fragment's colour by ``method``
    (:func:`refshade.shading.flat_shading`, ``gouraud_shading``, ``phong_shading``)."""
    image = np.empty((len(rows) * width, 3))
    image[:] = clear
    if len(fragments.pixel):
        if method == "flat":
            colour = shading.flat_shading(data, fragments, mode=flat, flaws=flaws)
        elif method == "gouraud":
            colour = shading.gouraud_shading(data, fragments, flaws=flaws)
        else:
            colour = shading.phong_shading(data, fragments, flaws=flaws)
        image[fragments.pixel - rows.start * width] = colour
    return image


def shade_band(data: ShadingInput, setup: Setup, owner: np.ndarray, rows: range, width: int,
               method: str, flat: str, clear: np.ndarray, flaws: int = 0,
               at: np.ndarray | None = None) -> np.ndarray:
    """(len(rows) * width, 3): the band's samples shaded by ``method`` from each pixel's owner
    (``owner``, :func:`owners`), ``flat`` the constant shading's mode, ``flaws`` the
    equation's :class:`~refshade.engines.records.Flaw` switches; with ``at`` (sample indices
    in the band), (len(at), 3): those samples alone, the others' fragments never made."""
    if at is not None:
        alone = np.full(len(owner), -1, dtype=owner.dtype)
        alone[at] = owner[at]
        return shade_band(data, setup, alone, rows, width, method, flat, clear, flaws)[at]
    fragments = _raster.fragments_of(setup, owner, rows, width, _raster.NUMPY_STEPS)
    return shade_fragments(data, fragments, rows, width, method, flat, clear, flaws)


def shade_points(data: ShadingInput, front_facing: np.ndarray, flaws: int = 0) -> np.ndarray:
    """The equation at the exact method's surface hits (:func:`refshade.shading.exact_shading`)."""
    return shading.exact_shading(data, front_facing, flaws=flaws)


def box_mean(samples: np.ndarray, ss: int, width: int, height: int) -> np.ndarray:
    """Each pixel's ``ss`` x ``ss`` samples summed in row order, then divided: (h, w) or
    (h, w, C) of (N,) or (N, C) samples, a whole image at a time (NumPy's mean over the
    two strided axes walks them 3 values at a time: 84 ms for 640 x 480 at 2 x 2)."""
    h, w = height // ss, width // ss
    grid = samples.reshape(h, ss, w, ss, *samples.shape[1:])
    total = grid[:, 0, :, 0].copy()
    for i in range(ss):
        for j in range(ss):
            if i or j:
                total += grid[:, i, :, j]
    total /= ss * ss
    return total


def intersect(shape: Shape, params: dict[str, object], o: np.ndarray,
              d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Entry and exit ``t`` of object-space rays: the shape's own NumPy intersection."""
    return shape.intersect(params, o, d)


def start_render() -> None:
    """Nothing to prepare: NumPy's own threads are its BLAS's (refshade calls none per pixel)."""
