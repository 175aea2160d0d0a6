"""The records the engines exchange, in one leaf module (NumPy only): named fields, no
positional tuples, so that the NumPy engine (:mod:`refshade.engines.numpy_engine`) and the
compiled one (:mod:`refshade.engines.numba_engine`) read the same names.

* :class:`Setup`: triangles after clipping, culling and snapping (OpenGL 2.1, 2.13 and 3.5).
* :class:`Fragments`: the visible fragment of every covered sample.
* :class:`LightArrays` and :class:`MaterialArrays`: a light set and a material table as
  arrays, as the compiled kernels take them (numba passes named tuples of arrays).
* :class:`Flaw`: the equation mistakes of the diagnosis catalogue, each a switch of one
  step of OpenGL 2.1's equation (section 2.14.1), taken by both engines.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

__all__ = ["Setup", "Fragments", "LightArrays", "MaterialArrays", "Flaw", "SLOT_BITS"]


@dataclass
class Setup:
    """Triangles after clipping and culling, positively oriented, with edge functions."""

    x: np.ndarray            # (T, 3) image coordinates, float
    y: np.ndarray
    z: np.ndarray            # window depth in [0, 1]
    w: np.ndarray            # clip w
    weights: np.ndarray      # (T, 3, 3) weights of the original vertices
    origin: np.ndarray       # (T,) original triangle
    front: np.ndarray        # (T,) front-facing
    edges: np.ndarray        # (3, T, 3): a, b, c of E = a sx + b sy + c per edge (fixed point)
    box: np.ndarray          # (4, T): first column, first row, columns, rows


@dataclass
class Fragments:
    """The visible fragment of every covered pixel.

    Attributes
    ----------
    pixel : (K,) int64
        Flat index ``y * width + x`` (row 0 at the top), increasing.
    face : (K,) int64
        Index of the original triangle.
    weights : (K, 3) float64
        Perspective-correct barycentric weights of the triangle's three vertices.
    front : (K,) bool
        Whether the triangle is front-facing in the window.
    edge_margin : (K,) float
        Distance in pixels from the sample to the nearest edge of its triangle.
        Below a snapping step (1/256 pixel) another rasteriser may give the
        sample to the neighbouring triangle: cross-checks use it to tell such
        ties from real disagreements.
    """

    pixel: np.ndarray
    face: np.ndarray
    weights: np.ndarray
    front: np.ndarray
    width: int
    height: int
    edge_margin: np.ndarray | None = None


class LightArrays(NamedTuple):
    """Eye-space lights, one row each (see :func:`refshade.engines.numba_engine.light_arrays`)."""

    point: np.ndarray           # (L, 4): a positional light's point (x/w, y/w, z/w) and w
    direction: np.ndarray       # (L, 3): a directional light's unit vector towards it
    ambient: np.ndarray         # (L, 3)
    diffuse: np.ndarray
    specular: np.ndarray
    spot_direction: np.ndarray  # (L, 3) unit
    spot_exponent: np.ndarray   # (L,)
    spot_cutoff: np.ndarray     # (L,) degrees, 180: no spot
    cos_cutoff: np.ndarray      # (L,)
    attenuation: np.ndarray     # (L, 3): k_c, k_l, k_q


class MaterialArrays(NamedTuple):
    """A material table as contiguous arrays: (M, 3) colours and (M,) shininess."""

    ambient: np.ndarray
    diffuse: np.ndarray
    specular: np.ndarray
    emission: np.ndarray
    shininess: np.ndarray


SLOT_BITS = {"ambient": 1, "diffuse": 2, "specular": 4, "emission": 8}
"""GL_COLOR_MATERIAL per vertex as a bit mask: which material slots take the colour."""


class Flaw(enum.IntFlag):
    """One step of the equation done wrong (the diagnosis catalogue's equation mistakes).

    ``NONE`` is OpenGL 2.1's equation (section 2.14.1). Both engines take the same flags,
    so that the diagnosis shades its variants over one rasterisation.
    """

    NONE = 0
    SPECULAR_NOT_GATED = 1          # f_i = 1 everywhere, not only where n . l > 0
    NORMAL_NOT_RENORMALISED = 2     # the interpolated normal used as interpolated
    LIGHT_VECTOR_NOT_NORMALISED = 4  # VP_pli used unnormalised (positional lights)
    LAMBERT_NOT_CLAMPED = 8         # n . l instead of n (.) l in the diffuse term
    SPECULAR_TIMES_DIFFUSE = 16     # s_cm d_cm instead of s_cm
