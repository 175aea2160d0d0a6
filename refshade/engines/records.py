"""The records the engines exchange, in one leaf module (NumPy only): named fields, no
positional tuples, so that the NumPy engine (:mod:`refshade.engines.numpy_engine`) and the
compiled one (:mod:`refshade.engines.numba_engine`) read the same names.

* :class:`Setup`: triangles after clipping, culling and snapping (OpenGL 2.1, 2.13 and 3.5).
* :class:`Fragments`: the visible fragment of every covered sample.
* :class:`LightArrays` and :class:`MaterialArrays`: a light set and a material table as
  arrays, as the compiled kernels take them (numba passes named tuples of arrays).
* :class:`Rules`: the rasterisation's choices (where samples are taken, the sub-pixel grid,
  the tie rule, the interpolation): OpenGL 2.1's freedoms and the rasterisation mistakes.
* :class:`Flaw`: the equation mistakes of the diagnosis catalogue, each a switch of one
  step of OpenGL 2.1's equation (section 2.14.1), taken by both engines.
"""

from __future__ import annotations

import dataclasses
import enum
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

__all__ = ["Setup", "Fragments", "LightArrays", "MaterialArrays", "Flaw", "Rules", "SLOT_BITS"]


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


@dataclass(frozen=True)
class Rules:
    """How a frame is rasterised; the default is refshade's own render.

    Each field is a choice OpenGL 2.1 leaves to the implementation, or a mistake:

    * ``offset``: every sample moved by (dx, dy) samples (image axes: right, down); GL
      samples at pixel centres (section 3.3), so an offset stands for the vertices' snapping
      (section 3.5: at least 4 sub-pixel bits) or for a multisample pattern (3.2.1); half a
      pixel is the corner-sampling mistake;
    * ``scale``: window coordinates (GL's, origin at the bottom left) multiplied by (sx, sy)
      after the viewport transform: ``(W - 1/2) / W`` is the viewport-off-by-half mistake;
    * ``snap``: window x and y rounded to multiples of ``snap`` samples before refshade's
      own grid of 1/256 (None: not); 1/16 of a pixel is GL's coarsest allowed grid, a
      whole pixel the snapped-to-pixels mistake; with ``truncate``, truncated instead of
      rounded, toward the image's top left (x down to the multiple, y of the image, which
      runs down, likewise), as a rasteriser that casts window coordinates to integers does;
    * ``ties``: which triangle takes a sample exactly on a shared edge (3.5.1 asks only for a
      consistent rule): ``(s_a, s_b)``, an edge ``E = a x + b y + c`` (``a = -dy``,
      ``b = dx`` in the image's axes) owns its samples where ``s_a a > 0``, or ``a = 0``
      and ``s_b b > 0``. refshade's own is ``(1, -1)``; the other three are the rule
      mirrored (``(-1, 1)``) and the two mixed ones, as other rasterisers choose;
    * ``screen_linear``: attributes interpolated linearly in window coordinates, as eq. 3.9
      approximates eq. 3.8 (allowed under GL_PERSPECTIVE_CORRECTION_HINT, section 5.6);
    * ``depth_bits``: the depth test compares window z kept in fixed point of this many
      bits, ``rint(z_w (2^m - 1))`` (section 2.11.1: z_w is kept to at least the depth
      buffer's precision, whose bits are the implementation's; 4.1.5: GL_LESS, so on equal
      stored values the first drawn stays), None: refshade's float64 depth;
    * ``span_bits``: colour stepped along each row's run of a triangle in fixed point with
      this many fraction bits below a level of 255 (a mistake of software rasterisers,
      :func:`refshade._raster.fixed_point_spans`; GL's colours are interpolated, eq. 3.8 or
      3.9, and converted once, 2.14.9), None: interpolated exactly.
    """

    offset: tuple[float, float] = (0.0, 0.0)
    scale: tuple[float, float] = (1.0, 1.0)
    snap: float | None = None
    ties: tuple[int, int] = (1, -1)
    screen_linear: bool = False
    truncate: bool = False
    depth_bits: int | None = None
    span_bits: int | None = None

    @property
    def moves_geometry(self) -> bool:
        """Whether the window coordinates of the vertices change."""
        return self.offset != (0.0, 0.0) or self.scale != (1.0, 1.0) or self.snap is not None

    @property
    def same_coverage_as(self) -> Rules:
        """The rules with the same samples and owners (interpolation and colour steps aside)."""
        return dataclasses.replace(self, screen_linear=False, span_bits=None)

    def with_(self, other: Rules) -> Rules | None:
        """Both sets of rules at once (two rasterisation mistakes together), or None where
        they set the same choice two ways."""
        default = Rules()
        fields = {}
        for name in (f.name for f in dataclasses.fields(Rules)):
            mine, theirs, plain = getattr(self, name), getattr(other, name), getattr(default, name)
            if mine != plain and theirs != plain and mine != theirs:
                return None
            fields[name] = mine if mine != plain else theirs
        return Rules(**fields)

    @property
    def depth_levels(self) -> float:
        """The depth buffer's largest stored value ``2^m - 1`` (0: refshade's float64)."""
        return 0.0 if self.depth_bits is None else float(2 ** self.depth_bits - 1)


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
    VIEWER_REVERSED = 32            # v = (0, 0, -1), or p - eye normalised: the viewer behind
    TWO_SIDE_ABS = 64               # two-sided back faces: |n . l|, the front material
    # another engine's lighting model in place of OpenGL's (the catalogue's kind "model")
    THREE_PHONG = 512               # three.js MeshPhongMaterial's highlight: see lighting.py
