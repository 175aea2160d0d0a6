"""Shapes: one module each, and the registry that maps a scene file's ``shape`` to it.

To add a shape, write a module with a :class:`Shape` subclass (its keys, defaults and
checks, tessellation and exact triangle count, and for the exact method its analytic
surface) and add one line to :data:`SHAPES`.
"""

from __future__ import annotations

from ._base import Shape
from .cube import Cube
from .cylinder import Cylinder
from .die import Die
from .mesh import TriangleMesh
from .sphere import Sphere

SHAPES: dict[str, Shape] = {shape.name: shape for shape in (
    Die(),
    Cube(),
    Sphere(),
    TriangleMesh(),
    Cylinder(),
)}

__all__ = ["SHAPES", "Shape"]
