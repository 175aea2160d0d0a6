"""The compiled engine: the NumPy engine's loops over pixels as compiled kernels
(:mod:`refshade.engines.numba_kernels`), called with contiguous arrays.

Its functions have the signatures of :mod:`refshade.engines.numpy_engine`'s (the oracle):
``classify``, ``setup_triangles``, ``depth_planes``, ``owners``, ``weight_planes``,
``weights``, ``shade_band``, ``shade_points``, ``box_mean``, ``intersect``. What stays in
NumPy is per triangle or per vertex (clipping the few triangles that cross a plane, vertex
lighting for Gouraud, face colours): linear in the mesh, not in the image.

The kernels are the ones :mod:`refshade.engines.lifecycle` started: built ahead of time
(:mod:`refshade.engines.ahead`, no numba imported; each call runs on one thread, so this
module splits a band, the exact method's points and its rays into parts that the threads
take as they finish, :func:`_in_threads`) or by numba when first called (in parallel over
tiles of rows on numba's threads). Either way the threads are chosen per render by
:func:`refshade.engines.threads.kernel_threads`, and both builds give the same bits.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from functools import partial
from types import SimpleNamespace
from typing import TYPE_CHECKING, TypeVar

import numpy as np
from numpy.typing import DTypeLike

from .._heap import keep_freed_memory
from ..lighting import normalize, spot_cos_cutoff
from . import lifecycle, numpy_engine
from .records import SLOT_BITS, LightArrays, MaterialArrays, Setup

if TYPE_CHECKING:
    from ..lighting import EyeLight
    from ..shading import MaterialTable, ShadingInput
    from ..shapes import Shape

NAME = "numba"
TILE_ROWS = 16
"""The fewest rows per tile (:func:`owners` uses four tiles per thread where rows allow)."""

keep_freed_memory()        # frames reuse the memory the last one freed (refshade._heap)

_T = TypeVar("_T")


def _k() -> SimpleNamespace:
    """The started kernels (each by the name it has in :mod:`.numba_kernels`)."""
    return lifecycle.kernels()


def _threads() -> int:
    """The threads one kernel call runs on: numba's count in the just-in-time build, else one."""
    if lifecycle.form() != "jit":
        return 1
    import numba

    return int(numba.get_num_threads())


PART = 8192
"""The fewest samples (or points, or rays) per thread for the ahead-of-time build: below
them a thread's hand-off (tens of microseconds) costs more than it saves."""

SPREAD = 4
"""Parts per thread: the threads take the next part as each finishes, so a band whose
object fills one half of the rows keeps both threads busy (with one part per thread the
Phong die's thread with the empty rows waited 1.7 ms of a 5.6 ms kernel)."""

_pool: ThreadPoolExecutor | None = None
_pool_pid = 0                # the process that started the pool: a forked child starts its own
_pool_lock = threading.Lock()


def _plan(count: int) -> tuple[int, int]:
    """The threads and the parts the ahead-of-time build splits ``count`` items into
    (:func:`refshade.engines.threads.kernel_threads`, at least :data:`PART` items a thread);
    one of each in the just-in-time build, whose kernels spread ``prange`` over numba's
    threads themselves."""
    if lifecycle.form() == "jit" or count < 2 * PART:
        return 1, 1
    from .threads import kernel_threads

    threads = max(1, min(kernel_threads(), count // PART))
    return threads, threads * SPREAD if threads > 1 else 1


def _bounds(count: int, parts: int, step: int = 1) -> list[tuple[int, int]]:
    """``parts`` consecutive ranges covering ``0 .. count``, each a multiple of ``step`` long
    but the last."""
    cuts = [min(count, -(-count * k // (parts * step)) * step) for k in range(parts + 1)]
    return [(a, b) for a, b in zip(cuts, cuts[1:]) if b > a] or [(0, count)]


def _pixels(kernel: Callable[[np.ndarray, np.ndarray, int, np.ndarray], None], at: np.ndarray,
            owner: np.ndarray, width: int, first_row: int, image: np.ndarray) -> None:
    """A pixel kernel ``kernel(at, owner, first_row, image)`` over parts of a band, in
    threads: of ``at`` (the samples chosen, and their rows of ``image``) where it is given,
    else of whole rows (their ``owner`` and ``image``, the first row's index)."""
    if len(at):
        threads, parts = _plan(len(at))
        calls = [partial(kernel, at[a:b], owner, first_row, image[a:b])
                 for a, b in _bounds(len(at), parts)]
    else:
        threads, parts = _plan(len(owner))
        calls = [partial(kernel, at, owner[r0 * width:r1 * width], first_row + r0,
                         image[r0 * width:r1 * width])
                 for r0, r1 in _bounds(len(owner) // width, parts)]
    _in_threads(calls, threads)


def _in_threads(calls: Sequence[Callable[[], _T]], threads: int) -> list[_T]:
    """Each call's result, in order, the calls run by ``threads`` threads (this one and the
    kernels' pool's), each taking the next call as it finishes one: the ahead-of-time
    kernels let other threads run (their wrappers release the GIL)."""
    global _pool, _pool_pid
    if threads <= 1 or len(calls) == 1:
        return [call() for call in calls]
    with _pool_lock:
        # a child forked from a process with the pool inherits its record of threads that
        # do not exist in the child: handed work, that pool would never run it
        if _pool is None or _pool_pid != os.getpid():
            from .threads import usable_cores

            _pool = ThreadPoolExecutor(max_workers=usable_cores(), thread_name_prefix="refshade-kernel")
            _pool_pid = os.getpid()
    results: list[_T | None] = [None] * len(calls)
    queue = iter(range(len(calls)))
    taking = threading.Lock()

    def work() -> None:
        while True:
            with taking:
                i = next(queue, None)
            if i is None:
                return
            results[i] = calls[i]()

    helpers = [_pool.submit(work) for _ in range(min(threads, len(calls)) - 1)]
    try:
        work()
    finally:
        for helper in helpers:
            helper.result()
    return results  # type: ignore[return-value]   # every slot filled: each index was taken


def _each_part(kernel: Callable[..., _T], count: int, split: tuple[np.ndarray, ...],
               *rest: object) -> list[_T]:
    """``kernel(*parts of split, *rest)`` over consecutive parts of the arrays ``split``
    (each ``count`` long), in threads: a kernel that works item by item."""
    threads, parts = _plan(count)
    return _in_threads([partial(kernel, *(array[a:b] for array in split), *rest)
                        for a, b in _bounds(count, parts)], threads)


# -- the engine interface (the signatures of refshade.engines.numpy_engine) ---------------

def _contiguous(*arrays: np.ndarray, dtype: DTypeLike | None = None) -> list[np.ndarray]:
    return [np.ascontiguousarray(a, dtype=dtype) for a in arrays]


def classify(clip: np.ndarray, faces: np.ndarray, guard: float) -> np.ndarray:
    """Per face: 0 inside every clip plane, 1 crossing one, 2 wholly outside one."""
    clip, = _contiguous(clip, dtype=np.float64)
    faces, = _contiguous(faces, dtype=np.int64)
    return _k()._classify(clip, faces, guard)


def setup_triangles(clip: np.ndarray, faces: np.ndarray, width: int, height: int,
                    cull: str = "none") -> Setup:
    """:func:`refshade.engines.numpy_engine.setup_triangles`: the triangles that cross a clip
    plane clipped in NumPy, every per-triangle step after it compiled (:func:`_setup`)."""
    from .._raster import GUARD_BAND, SUBPIXEL, clip_to_window

    clip, faces = np.asarray(clip, np.float64), np.asarray(faces)
    kept, given, origin = clip_to_window(clip, faces, classify(clip, faces, GUARD_BAND),
                                         gather=False)
    if given is None:            # nothing clipped: the corners straight from the vertices
        points, corners, weights = clip, faces[origin], np.zeros((0, 3, 3))
    else:
        points, corners, weights = kept.reshape(-1, 4), np.arange(3 * len(kept)).reshape(-1, 3), given
    x, y, z, w, weights_out, origin_out, front, edges, box = _k()._setup(
        np.ascontiguousarray(points, dtype=np.float64), np.ascontiguousarray(corners, dtype=np.int64),
        np.ascontiguousarray(weights), given is None,
        np.ascontiguousarray(origin, dtype=np.int64), width, height,
        {"none": 0, "back": 1, "front": 2}[cull], SUBPIXEL)
    return Setup(x=x, y=y, z=z, w=w, weights=weights_out, origin=origin_out, front=front,
                 edges=edges, box=box)


def depth_planes(setup: Setup) -> np.ndarray:
    """Per triangle ``(z0, dz/dx, dz/dy)`` (:func:`_depth_planes`)."""
    return _k()._depth_planes(*_contiguous(setup.x, setup.y, setup.z, dtype=np.float64))


def owners(setup: Setup, planes: np.ndarray, width: int, height: int, rows: range,
           depth_levels: float = 0.0) -> np.ndarray:
    """The set-up triangle owning each pixel of ``rows`` (-1: none), flat from ``rows.start``
    (``depth_levels``: :attr:`refshade.engines.records.Rules.depth_levels`)."""
    from .._raster import SUBPIXEL

    a, b, c = _contiguous(*setup.edges, dtype=np.int64)
    box, = _contiguous(setup.box, dtype=np.int64)
    # enough tiles to balance the threads, few enough that each tile's walk over the
    # triangle list stays short beside its pixels (every tile reads every bounding box)
    planes = np.ascontiguousarray(planes, dtype=np.float64)

    def band(first: int, count: int) -> np.ndarray:
        tiles = max(1, min(-(-count // TILE_ROWS), 4 * _threads()))
        return _k()._owners(a, b, c, box, planes, width, first, count, -(-count // tiles),
                            SUBPIXEL, float(depth_levels))

    threads, parts = _plan(len(rows) * width)
    found = _in_threads([partial(band, rows.start + r0, r1 - r0)
                         for r0, r1 in _bounds(len(rows), parts, TILE_ROWS)], threads)
    return found[0] if len(found) == 1 else np.concatenate(found)


def weight_planes(setup: Setup, triangles: np.ndarray) -> np.ndarray:
    """Perspective-correct weight planes of the set-up triangles ``triangles`` (:func:`_weight_planes`)."""
    x, y, w, weights = _contiguous(setup.x, setup.y, setup.w, setup.weights, dtype=np.float64)
    return _k()._weight_planes(x, y, w, weights, np.ascontiguousarray(triangles, dtype=np.int64))


def weights(pixel: np.ndarray, planes: np.ndarray, slot: np.ndarray, width: int) -> np.ndarray:
    """The weights of the original vertices at each pixel's centre (:func:`_weights`)."""
    pixel, planes, slot = _contiguous(pixel, planes, slot)
    return _k()._weights(pixel, planes, slot, width)


def owned(owner: np.ndarray, triangles: int) -> np.ndarray:
    """The set-up triangles that own a pixel of ``owner``, increasing."""
    return np.flatnonzero(_k()._owned(owner, triangles))


def material_arrays(table: MaterialTable) -> MaterialArrays:
    """A :class:`refshade.shading.MaterialTable` as the kernels read it."""
    return MaterialArrays(*_contiguous(table.ambient, table.diffuse, table.specular,
                                       table.emission, table.shininess, dtype=np.float64))


def slot_bits(slots: np.ndarray | None) -> np.ndarray:
    """(V, 4) bool colour-material slots (ambient, diffuse, specular, emission) as (V,)
    :data:`~refshade.engines.records.SLOT_BITS` masks."""
    if slots is None:
        return np.zeros(0, dtype=np.int64)
    bits = np.array([SLOT_BITS[name] for name in ("ambient", "diffuse", "specular", "emission")])
    return np.ascontiguousarray(slots.astype(np.int64) @ bits)


def light_arrays(lights: list[EyeLight]) -> LightArrays:
    """Eye-space lights as arrays; the positional lights' points (``position[:3] / w``, with
    ``w`` kept in column 3), the directional lights' unit vectors and the spot cones' cosines
    computed by the same NumPy calls as :func:`refshade.lighting.shade` makes."""
    count = len(lights)

    def rows(name: str, width: int) -> np.ndarray:
        return np.array([getattr(light, name) for light in lights], dtype=np.float64).reshape(count, width)

    position = rows("position", 4)
    directional = normalize(position[:, :3]) if count else np.zeros((0, 3))
    # a positional light's point, divided by w once as refshade.lighting.towards_light does
    positional = position[:, 3] != 0.0
    position[positional, :3] = position[positional, :3] / position[positional, 3:]
    cutoff = np.array([light.spot_cutoff for light in lights], dtype=np.float64)
    return LightArrays(
        point=position, direction=np.ascontiguousarray(directional), ambient=rows("ambient", 3),
        diffuse=rows("diffuse", 3), specular=rows("specular", 3),
        spot_direction=rows("spot_direction", 3),
        spot_exponent=np.array([light.spot_exponent for light in lights], dtype=np.float64),
        spot_cutoff=cutoff, cos_cutoff=np.array([spot_cos_cutoff(c) for c in cutoff]),
        attenuation=np.array([light.attenuation for light in lights],
                             dtype=np.float64).reshape(count, 3))


def _lighting(d: ShadingInput) -> tuple[MaterialArrays, MaterialArrays, LightArrays, np.ndarray,
                                        bool, bool, float]:
    """What :func:`_shade` reads of a scene besides the point: front and back materials,
    lights, global ambient, the local viewer, the specular model, the highlight's gate."""
    return (material_arrays(d.front), material_arrays(d.back), light_arrays(d.lights),
            np.asarray(d.global_ambient, dtype=np.float64), bool(d.local_viewer),
            d.specular_model == "phong", float(d.specular_gate))


def shade_band(data: ShadingInput, setup: Setup, owner: np.ndarray, rows: range, width: int,
               method: str, flat: str, clear: np.ndarray, flaws: int = 0,
               at: np.ndarray | None = None) -> np.ndarray:
    """:func:`refshade.engines.numpy_engine.shade_band` with no fragment arrays: each pixel's
    owner (the depth test) is shaded straight into the band's image by a per-pixel kernel.
    What is per vertex or per face (Gouraud's lit vertices, flat colours) is lit in NumPy
    as the NumPy engine lights it (:func:`refshade.shading.lit_vertices`,
    :func:`refshade.shading.face_colors`), for the triangles that own a pixel, a side at a
    time. Colour-index lighting (a different equation, :mod:`refshade.colorindex`) is the
    NumPy engine's band."""
    from ..shading import distinct, face_colors, lit_vertices

    if data.color_index:
        return numpy_engine.shade_band(data, setup, owner, rows, width, method, flat, clear,
                                       flaws, at)
    s = setup
    chosen = np.zeros(0, dtype=np.int64) if at is None else np.ascontiguousarray(at, dtype=np.int64)
    image = np.empty((len(owner) if at is None else len(chosen), 3))
    if at is not None and not len(chosen):      # the kernels read an empty `at` as "every sample"
        return image
    clear = np.array(np.broadcast_to(clear, 3), dtype=np.float64)        # writable: as declared
    kept = owned(owner if at is None else np.ascontiguousarray(owner[chosen]), len(s.origin))
    use_back = np.ascontiguousarray(data.sides(s.front))
    faces_of_side = [] if method == "phong" else [
        distinct(s.origin[kept[side]], len(data.faces))[0] for side in (~use_back[kept], use_back[kept])]
    if method == "flat":
        colours = []
        for back, faces in enumerate(faces_of_side):
            colour = np.zeros((len(data.faces), 3))
            colour[faces] = face_colors(data, faces, bool(back), flat, flaws) if len(faces) else 0.0
            colours.append(colour)
        front_colour, back_colour = _contiguous(*colours, dtype=np.float64)
        _pixels(lambda at_, owner_, _, image_: _k()._flat_pixels(
            at_, owner_, s.origin, use_back, front_colour, back_colour, clear, image_),
            chosen, owner, width, rows.start, image)
        return image
    slot = np.empty(len(s.origin), dtype=np.int64)
    slot[kept] = np.arange(len(kept))
    planes = weight_planes(s, kept)
    faces = np.ascontiguousarray(data.faces)
    if method == "gouraud":
        lit = [lit_vertices(data, data.faces[f], bool(back), flaws)
               for back, f in enumerate(faces_of_side)]
        lit_front, lit_back = _contiguous(*lit, dtype=np.float64)
        _pixels(lambda at_, owner_, first, image_: _k()._gouraud_pixels(
            at_, owner_, width, first, slot, planes, s.origin, use_back, faces, lit_front,
            lit_back, True, clear, image_), chosen, owner, width, rows.start, image)
        return image
    tracked = data.colors is not None
    front_table, back_table, lights, a_cs, local_viewer, phong_model, gate = _lighting(data)
    material_ids = np.ascontiguousarray(data.material_ids)
    attributes = np.ascontiguousarray(data.vertex_attributes)
    colors = np.ascontiguousarray(data.colors) if tracked else np.zeros((0, 3))
    slots_front, slots_back = slot_bits(data.color_front), slot_bits(data.color_back)
    _pixels(lambda at_, owner_, first, image_: _k()._phong_pixels(
        at_, owner_, width, first, slot, planes, s.origin, use_back, faces, material_ids, clear,
        image_, attributes, front_table, back_table, colors, slots_front, slots_back, lights,
        a_cs, local_viewer, phong_model, gate, int(flaws)), chosen, owner, width, rows.start, image)
    return image


def shade_points(data: ShadingInput, front_facing: np.ndarray, flaws: int = 0) -> np.ndarray:
    """:func:`refshade.engines.numpy_engine.shade_points`, compiled (colour index in NumPy)."""
    if data.color_index:
        return numpy_engine.shade_points(data, front_facing, flaws)
    p, n = _contiguous(data.positions, data.normals)
    front, back, lights, a_cs, local_viewer, phong_model, gate = _lighting(data)
    split = (p, n, np.ascontiguousarray(data.material_ids),
             np.ascontiguousarray(data.sides(front_facing)))
    found = _each_part(_k()._points, len(p), split, front, back, lights, a_cs, local_viewer,
                       phong_model, gate, int(flaws))
    return found[0] if len(found) == 1 else np.concatenate(found)


def box_mean(samples: np.ndarray, ss: int, width: int, height: int) -> np.ndarray:
    """:func:`_box_mean` of (N,) or (N, C) samples: (h, w) or (h, w, C)."""
    flat = np.ascontiguousarray(samples.reshape(len(samples), -1), dtype=np.float64)
    out = _k()._box_mean(flat, ss, width, height)
    return out[..., 0] if samples.ndim == 1 else out


def intersect(shape: Shape, params: dict[str, object], o: np.ndarray,
              d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Entry and exit ``t`` (inf on a miss) of object-space rays ``o + t d`` (N, 3): the
    compiled twin of the shape's intersection (:mod:`refshade.engines.numba_rays`, the same
    ``t`` to the last bit), or the shape's own NumPy one for a shape that has none
    (:meth:`refshade.shapes.Shape.primitive`). Constants the NumPy twin computes in Python
    (squares by ``**``) are computed here the same way."""
    primitive = shape.primitive(params)
    if primitive is None:
        return shape.intersect(params, o, d)
    kind, values = primitive
    o, d = _contiguous(o, d, dtype=np.float64)
    constants: tuple[float, ...]
    if kind == "sphere":
        kernel, constants = _k()._sphere, (float(values["radius"]) ** 2,)
    elif kind == "box":
        kernel, constants = _k()._box, (float(values["half"]),)
    elif kind == "cylinder":
        radius, half = float(values["radius"]), float(values["height"]) / 2.0
        eps = 1e-12 * (radius + half)
        kernel, constants = _k()._cylinder, (radius, half, eps, (radius + eps) ** 2)
    elif kind == "rounded_box":
        radius = float(values["radius"])
        kernel, constants = _k()._rounded_box, (float(values["half"]), radius, radius ** 2)
    else:
        raise ValueError(f"no compiled intersection for a {kind}")
    found = _each_part(kernel, len(o), (o, d), *constants)
    if len(found) == 1:
        return found[0]
    return np.concatenate([f[0] for f in found]), np.concatenate([f[1] for f in found])


def start_render() -> None:
    """Before a render: the just-in-time kernels' thread count for it
    (:func:`refshade.engines.threads.kernel_threads`; the ahead-of-time build runs on one)."""
    if lifecycle.form() != "jit":
        return
    import numba

    from .threads import kernel_threads

    numba.set_num_threads(min(kernel_threads(), int(numba.config.NUMBA_NUM_THREADS)))  # type: ignore[attr-defined]
