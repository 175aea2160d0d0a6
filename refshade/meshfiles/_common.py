"""What a mesh file reader returns, and the error it raises."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..material import ColorMaterial, Material


class MeshFileError(ValueError):
    """A mesh file that cannot be read as its format says; the message starts with
    ``file:line`` or ``file: key``."""


@dataclass
class MeshFile:
    """A mesh as its file describes it, in the file's own coordinates.

    Attributes
    ----------
    positions : (V, 3) float
    faces : (F, 3) int, counter-clockwise front, in the file's order
    normals : (V, 3) float or None
        Unit normals (from the file, or as the format says to compute them); ``None``
        leaves them to refshade's average of the adjacent polygons.
    colors : (V, 4) float or None
    material_ids : (F,) int or None, into ``materials``
    materials : list of Material, dict or None: a whole material; the fields a file sets
        over the scene object's own material (glTF sets no specular); or ``None``, the
        object's material itself (faces the file gives no material)
    color_material : what the vertex colours stand for when the format defines it (glTF's
        COLOR_0 multiplies the base colour); ``None`` leaves it to the scene object
    """

    positions: np.ndarray
    faces: np.ndarray
    normals: np.ndarray | None = None
    colors: np.ndarray | None = None
    material_ids: np.ndarray | None = None
    materials: Sequence[Material | dict[str, Any] | None] | None = None
    color_material: ColorMaterial | None = None
    faceted: bool = False         # an OBJ with neither vn nor s lines: facets, as B1 says
