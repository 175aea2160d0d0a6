"""The engine interface, typed: what the pipeline asks of an engine.

An engine is a module of functions (:mod:`.numpy_engine`, the oracle; :mod:`.numba_engine`,
the same steps compiled); mypy checks each module against :class:`Engine` where
:func:`refshade.engines.by_name` hands it out, so that a function missing or of another
signature in either is a type error, not a test failure. :class:`RasterSteps` is the part
a frame's rasterisation uses (:class:`refshade._raster.Frame`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol

import numpy as np

from .records import Setup

if TYPE_CHECKING:
    from ..shading import ShadingInput
    from ..shapes import Shape


class RasterSteps(Protocol):
    """The depth test and the weights of a frame's set-up triangles."""

    def depth_planes(self, setup: Setup) -> np.ndarray:
        """Per triangle ``(z0, dz/dx, dz/dy)``."""

    def owners(self, setup: Setup, planes: np.ndarray, width: int, height: int, rows: range,
               depth_levels: float = 0.0) -> np.ndarray:
        """Each pixel's owning triangle of ``rows`` (-1: none), flat from ``rows.start``."""

    def weight_planes(self, setup: Setup, triangles: np.ndarray) -> np.ndarray:
        """Perspective-correct weight planes of the set-up triangles ``triangles``."""

    def weights(self, pixel: np.ndarray, planes: np.ndarray, slot: np.ndarray,
                width: int) -> np.ndarray:
        """The original vertices' weights at each pixel's centre."""


class Engine(RasterSteps, Protocol):
    """Every step of the pipeline that an engine implements (the module docstring of
    :mod:`refshade.engines` lists them)."""

    NAME: str

    def classify(self, clip: np.ndarray, faces: np.ndarray, guard: float) -> np.ndarray:
        """Per face: inside, crossing or outside the guard band."""

    def setup_triangles(self, clip: np.ndarray, faces: np.ndarray, width: int, height: int,
                        cull: str = "none") -> Setup:
        """Clip, project, cull, snap and set up the edge functions."""

    def shade_band(self, data: ShadingInput, setup: Setup, owner: np.ndarray, rows: range,
                   width: int, method: str, flat: str, clear: np.ndarray,
                   flaws: int = 0, at: np.ndarray | None = None) -> np.ndarray:
        """A band's samples shaded by ``method`` from each pixel's owner (``at``: only those
        samples, in that order)."""

    def shade_points(self, data: ShadingInput, front_facing: np.ndarray,
                     flaws: int = 0) -> np.ndarray:
        """The equation at the exact method's surface hits."""

    def box_mean(self, samples: np.ndarray, ss: int, width: int, height: int) -> np.ndarray:
        """Each pixel's ``ss`` x ``ss`` samples averaged."""

    def intersect(self, shape: Shape, params: dict[str, object], o: np.ndarray,
                  d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Ray entry and exit distances of an analytic shape."""

    def start_render(self) -> None:
        """Ready the engine for a render (its threads)."""
