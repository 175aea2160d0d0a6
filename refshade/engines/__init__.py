"""The engines: one interface, two implementations, chosen once per render.

Like pytorch3d's naive rasteriser beside its fast one, :mod:`.numpy_engine` (the oracle,
NumPy over the modules named after the lecture's steps) and :mod:`.numba_engine` (the same
steps compiled) are modules of functions with identical signatures::

    classify(clip, faces, guard)                     -> per face: inside, crossing, outside
    setup_triangles(clip, faces, width, height, cull) -> records.Setup
    depth_planes(setup)                              -> per triangle z0, dz/dx, dz/dy
    owners(setup, planes, width, height, rows, depth_levels) -> each pixel's triangle, the depth test
    weight_planes(setup, triangles), weights(pixel, planes, slot, width)
    shade_band(data, setup, owner, rows, width, method, flat, clear, flaws) -> colours
    shade_points(data, front, flaws)                 -> the exact method's colours
    box_mean(samples, ss, width, height)             -> the supersampling filter
    intersect(shape, params, o, d)                   -> ray entry and exit
    start_render()

typed as :class:`.interface.Engine` (a Protocol both modules are checked against).
:func:`choose_engine` is the one place a scene's ``shading.engine`` is read; the pipeline
(:class:`refshade._pipeline.Sampled`) passes the module it returns down. Nothing below the
pipeline imports the compiled engine.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .lifecycle import ahead_built, compiled_available, numba_installed, started

if TYPE_CHECKING:
    from ..scene import Scene
    from .interface import Engine

__all__ = ["choose_engine", "by_name", "numba_installed"]

AUTO_SAMPLES = 1 << 22
AUTO_TRIANGLES = 100_000
"""``engine = "auto"`` compiles from this many samples or triangles on, in a process that has
not started the compiled engine: below them, the NumPy render takes less time than starting
numba (about 0.95 s: its import and its cached kernels' loading, 2-core machine)."""



def by_name(name: str) -> Engine:
    """The engine module called ``name`` (``"numpy"`` or ``"numba"``)."""
    from . import numpy_engine

    if name == "numpy":
        return numpy_engine
    if name == "numba":
        from . import numba_engine

        return numba_engine
    raise ValueError(f"unknown engine {name!r} (numpy or numba)")


def choose_engine(scene: Scene) -> Engine:
    """The engine that renders ``scene``: ``shading.engine``, where ``"auto"`` is numba when
    its kernels are built ahead of time (:mod:`refshade.engines.ahead`: they start at once),
    or it is started in this process
    (:func:`refshade.engines.lifecycle.start_compiled_engine`: by a tool, or by a process's second
    render), or the render is worth starting numba's own build for
    (:data:`AUTO_SAMPLES`, :data:`AUTO_TRIANGLES`), and NumPy otherwise (also where numba is
    not installed). float32 shading is NumPy's. Both engines give the same image."""
    from .._checks import SceneError
    from ..shapes import SHAPES
    from . import numpy_engine

    wanted = scene.shading.engine
    if scene.shading.precision == "float32":
        if wanted == "numba":
            raise SceneError(scene.source, "shading.precision",
                             "float32 shading runs in the NumPy engine (set engine to numpy or auto)")
        return numpy_engine
    if wanted == "numpy":
        return numpy_engine
    if wanted == "numba":
        if not compiled_available():
            raise SceneError(scene.source, "shading.engine",
                             "the numba engine needs numba: pip install 'refshade[fast]'")
        return by_name("numba")
    if started() or ahead_built():
        return by_name("numba")
    if not numba_installed():
        return numpy_engine
    samples = scene.image.width * scene.image.height * scene.shading.supersample ** 2
    triangles = sum(SHAPES[o.shape].triangle_count(o.params) for o in scene.objects)
    if samples >= AUTO_SAMPLES or triangles >= AUTO_TRIANGLES:
        return by_name("numba")
    return numpy_engine
