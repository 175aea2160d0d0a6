"""What a shape is: its keys and checks, its tessellation and count, its exact surface.

A new shape is one module with a subclass of :class:`Shape` and one line in the
registry (:data:`refshade.shapes.SHAPES`); nothing else in refshade branches on a
shape's name.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from .._checks import Check, Context, SceneError, join, type_name
from ..material import Material

if TYPE_CHECKING:
    from .._object import SceneObject
    from ..mesh import Mesh

Rays = tuple[np.ndarray, np.ndarray]
"""(entry t, exit t) per ray, ``inf`` where the ray misses."""


class Shape:
    """One kind of object. Subclasses set the class attributes and override what applies.

    Attributes
    ----------
    name : the ``shape`` value in a scene file
    parameters : the shape's own keys and the check of each
    defaults : the value of each key that has one (the others are optional)
    analytic : whether :meth:`intersect`, :meth:`normal` and :meth:`material_index`
        give the true surface for ``method = "exact"``
    convex : whether the surface is convex (no self-occlusion, no self-shadowing): peers
        that shadow or occlude (Mitsuba, POV-Ray) agree with OpenGL lighting only then
    """

    name: ClassVar[str]
    parameters: ClassVar[dict[str, Check]] = {}
    defaults: ClassVar[dict[str, Any]] = {}
    analytic: ClassVar[bool] = False
    convex: ClassVar[bool] = False

    # -- keys ---------------------------------------------------------------------------

    def read_params(self, params: Any, path: str, context: Context) -> dict[str, Any]:
        """Check every key, fill in the defaults, then the cross-key checks."""
        if not isinstance(params, dict):
            raise SceneError(context.source, path, f"must be a table, got {type_name(params)}")
        unknown = sorted(str(k) for k in params if k not in self.parameters)
        if unknown:
            allowed = ", ".join(sorted(self.parameters)) or "none"
            raise SceneError(context.source, join(path, unknown[0]),
                             f"unknown key for a {self.name} (its keys: {allowed})")
        out = dict(self.defaults)
        for key, value in params.items():
            out[key] = self.parameters[key](value, join(path, key), context.source)
        self.check(out, path, context)
        return out

    def check(self, params: dict[str, Any], path: str, context: Context) -> None:
        """Checks that involve several keys (raise :class:`SceneError`)."""

    # -- materials ----------------------------------------------------------------------

    def materials(self, obj: SceneObject) -> list[Material]:
        """The front materials that the object's ``material_ids`` index."""
        return [obj.material]

    # -- tessellation -------------------------------------------------------------------

    def triangle_count(self, params: dict[str, Any]) -> int:
        """Exactly the number of triangles :meth:`tessellate` makes (before allocating)."""
        raise NotImplementedError

    def reading_bytes(self, params: dict[str, Any]) -> int:
        """Peak memory of reading the shape's input file, from the file's own numbers
        (0: the shape reads no file)."""
        return 0

    def tessellate(self, obj: SceneObject, source: str, path: str) -> Mesh:
        """The object's triangles in its own coordinates (before the modelling transform)."""
        raise NotImplementedError

    def fine_params(self, params: dict[str, Any]) -> dict[str, Any]:
        """Parameters of a tessellation fine enough to stand for the true surface (for a peer
        that can only draw triangles)."""
        return params

    # -- the exact surface (method 0), object space -------------------------------------

    def intersect(self, params: dict[str, Any], o: np.ndarray, d: np.ndarray) -> Rays:
        """Entry and exit ``t`` of rays ``o + t d`` (``o``, ``d``: (N, 3))."""
        raise NotImplementedError

    def normal(self, params: dict[str, Any], p: np.ndarray) -> np.ndarray:
        """The outward unit normal at surface points ``p`` (N, 3)."""
        raise NotImplementedError

    def material_index(self, obj: SceneObject, p: np.ndarray, n: np.ndarray) -> np.ndarray:
        """Index into :meth:`materials` at surface points ``p`` with normals ``n``."""
        return np.zeros(len(p), dtype=np.int64)

    # -- hints for peers ----------------------------------------------------------------

    def primitive(self, params: dict[str, Any]) -> tuple[str, dict[str, float]] | None:
        """The shape's surface as a renderer's built-in primitive, when it is one:
        ``("sphere", {"radius": r})``, ``("box", {"half": h})``, ``("cylinder", {"radius": r,
        "height": h})``, ``("rounded_box", {"half": h, "radius": r})`` (the points within r
        of the box of half-width h); ``None`` otherwise (then a peer draws the tessellation).
        Where the surface carries several materials, :meth:`material_regions` says where."""
        return None

    def material_regions(self, obj: SceneObject) -> list[tuple[int, dict[str, Any]]] | None:
        """Where materials other than the first are painted on the primitive: ``(material
        index, {"disc": centre, "normal": n, "radius": r})`` entries in object space, or
        ``None`` when the layout cannot be said so. One-material shapes have none."""
        return [] if len(self.materials(obj)) == 1 else None
