"""Method 0 of the lecture: the illumination equation at every point of the true surface.

Instead of tessellating, a ray is cast through every sample (pixel centre, or
sub-pixel centre when supersampling) and intersected with each object's analytic
surface (:meth:`refshade.shapes.Shape.intersect`): the sphere, the box (cube, sharp
die), the capped cylinder and the rounded box of the bevelled die (flat faces,
cylindrical edges, spherical corners) with exactly circular pips.
The exact position and normal there go into the same :func:`refshade.lighting.shade`
that Phong shading uses, so the only difference between the two is the surface.

Camera rays follow gluPerspective / gluLookAt: through the sample at NDC (x, y)
the eye-space direction is ``(x tan(fovy/2) aspect, y tan(fovy/2), -1)``, so the
ray parameter ``t`` is the eye-space depth ``-z`` and the near and far planes
clip at ``t = near`` and ``t = far`` as the rasteriser's clipping does.
A convex surface is met twice: the entry is front-facing, the exit back-facing;
culling and two-sided lighting treat them as OpenGL treats front and back faces.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .engines.records import Rules
from .lighting import normalize
from .scene import Scene, SceneError
from .shading import MaterialTable
from .shapes import SHAPES
from .transforms import apply_linear, apply_point, look_at, model_matrix, normal_matrix

if TYPE_CHECKING:
    from .engines.interface import Engine


def sample_rays(scene: Scene, width: int, height: int, rows: range | None = None,
                rules: Rules | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eye-space origins and directions (N, 3), z = -1, of the rays through the sample
    centres of ``rows`` (all by default), row by row, and the view matrix. ``rules``: the
    samples moved by its ``offset`` and seen through its ``scale`` (a ray through the
    point of the window that the scaled viewport maps onto the sample).

    Perspective: every ray starts at the eye, through NDC (x, y) at
    ``(x tan(fovy/2) aspect, y tan(fovy/2), -1)``. Orthographic (glOrtho's volume): rays
    parallel to -z from ``(x w/2, y h/2, 0)``; ``t`` is the eye-space depth either way."""
    cam = scene.camera
    aspect = scene.image.width / scene.image.height
    half = cam.height / 2.0 if cam.orthographic else np.tan(np.radians(cam.fovy) / 2.0)
    columns = np.arange(width) + 0.5
    lines = np.asarray(rows if rows is not None else range(height)) + 0.5
    if rules is None or not rules.moves_geometry:
        x = (2.0 * columns / width - 1.0) * half * aspect
        y = (1.0 - 2.0 * lines / height) * half
    else:       # GL's window coordinates (y up) of each sample, before the viewport's scale
        x_w = (columns + rules.offset[0]) / rules.scale[0]
        y_w = (height - (lines + rules.offset[1])) / rules.scale[1]
        x = (2.0 * x_w / width - 1.0) * half * aspect
        y = (2.0 * y_w / height - 1.0) * half
    grid = np.empty((len(y), len(x), 3))
    grid[..., 0], grid[..., 1] = x, y[:, None]
    grid[..., 2] = 0.0 if cam.orthographic else -1.0
    across = grid.reshape(-1, 3)
    if cam.orthographic:
        origins, directions = across, np.tile([0.0, 0.0, -1.0], (len(across), 1))
    else:       # every ray from the eye: one origin for all (read-only, broadcast)
        origins, directions = np.broadcast_to(0.0, across.shape), across
    return origins, directions, look_at(cam.eye, cam.target, cam.up)


def check_analytic(scene: Scene) -> None:
    analytic = [name for name, shape in SHAPES.items() if shape.analytic]
    for i, obj in enumerate(scene.objects):
        if not SHAPES[obj.shape].analytic:
            raise SceneError(scene.source, f"objects[{i}].shape",
                             f'method "exact" needs an analytic surface; a {obj.shape} has none '
                             f"(exact supports {', '.join(analytic)})")


def trace(scene: Scene, width: int, height: int, rows: range | None = None,
          engine: Engine | None = None, rules: Rules | None = None,
          only: np.ndarray | None = None) -> tuple[
        np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, tuple[MaterialTable, MaterialTable]]:
    """Nearest allowed hit of every sample: eye-space points, normals, materials, facing.

    Returns ``(hit (N,) bool, p_eye (K, 3), n_eye (K, 3), front (K,) bool,
    material (K,) int into the scene-wide table, tables)`` for the K hit samples.
    ``engine`` (a module of :mod:`refshade.engines`, NumPy's by default) intersects: the
    compiled engine's twins of the shapes' intersections give the same ``t`` to the last bit.
    ``only`` (increasing sample indices in ``rows``): those rays alone, the others missing.
    """
    if engine is None:
        from .engines import by_name

        engine = by_name("numpy")
    check_analytic(scene)
    o_eye, d_eye, view = sample_rays(scene, width, height, rows, rules)
    samples = len(d_eye)
    if only is not None:
        o_eye, d_eye = o_eye[only], d_eye[only]
    rotation = view[:3, :3]
    eye = np.asarray(scene.camera.eye, dtype=np.float64)
    d_world = apply_linear(rotation.T, d_eye)
    perspective = not scene.camera.orthographic
    o_world = np.broadcast_to(eye, d_eye.shape) if perspective else eye + apply_linear(rotation.T, o_eye)
    count = len(d_eye)
    best_t = np.full(count, np.inf)
    best_object = np.full(count, -1)
    best_front = np.zeros(count, dtype=bool)
    cam, cull = scene.camera, scene.shading.cull
    inverses = []
    for index, obj in enumerate(scene.objects):
        m = model_matrix(obj.translate, obj.rotate, obj.scale)
        m_inv = np.linalg.inv(m)
        inverses.append((m, m_inv))
        if perspective:     # one origin, moved once
            o = np.broadcast_to(apply_point(m_inv[:3], eye), d_world.shape)
        else:
            o = apply_point(m_inv[:3], o_world)
        d = apply_linear(m_inv[:3, :3], d_world)
        entry, exit_ = engine.intersect(SHAPES[obj.shape], obj.params, o, d)
        # the entry is the outside, front-facing as in the tessellation (whose winding is
        # kept counter-clockwise from outside, mirrored or not); the exit is a back face
        for t, front in ((entry, True), (exit_, False)):
            allowed = not ((cull == "back" and not front) or (cull == "front" and front))
            ok = allowed & (t >= cam.near) & (t <= cam.far) & (t < best_t)
            best_t = np.where(ok, t, best_t)
            best_object = np.where(ok, index, best_object)
            best_front = np.where(ok, front, best_front)
    hit = best_object >= 0
    k = np.flatnonzero(hit)
    p_eye = o_eye[k] + best_t[k, None] * d_eye[k]
    n_eye = np.zeros((len(k), 3))
    material = np.zeros(len(k), dtype=np.int64)
    fronts, backs, offset = [], [], 0
    for index, obj in enumerate(scene.objects):
        shape = SHAPES[obj.shape]
        materials = shape.materials(obj)
        sel = best_object[k] == index
        if np.any(sel):
            m, m_inv = inverses[index]
            p_world = o_world[k[sel]] + best_t[k[sel], None] * d_world[k[sel]]
            p_obj = apply_point(m_inv[:3], p_world)
            n_obj = shape.normal(obj.params, p_obj)
            n_eye[sel] = apply_linear(rotation, normalize(apply_linear(normal_matrix(m), n_obj)))
            material[sel] = offset + shape.material_index(obj, p_obj, n_obj)
        fronts += materials
        backs += [obj.back_material] * len(materials)
        offset += len(materials)
    if only is not None:
        hit = np.zeros(samples, dtype=bool)
        hit[only[k]] = True
    return hit, p_eye, n_eye, best_front[k], material, (MaterialTable.of(fronts),
                                                         MaterialTable.of(backs))
