"""Method 0 of the lecture: the illumination equation at every point of the true surface.

Instead of tessellating, a ray is cast through every sample (pixel centre, or
sub-pixel centre when supersampling) and intersected with the analytic shape:
the sphere, the box (cube, sharp die) and the rounded box of the bevelled die
(flat faces, cylindrical edges, spherical corners) with exactly circular pips.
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

import numpy as np

from ._scene import Scene, SceneError, SceneObject
from .lighting import normalize
from .shading import MaterialTable
from .shapes import die as die_shape
from .shapes import object_materials
from .transforms import look_at, model_matrix, normal_matrix

ANALYTIC_SHAPES = ("sphere", "cube", "die")


def sample_rays(scene: Scene, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """Eye-space directions (N, 3), z = -1, through the sample centres, and the view matrix."""
    cam = scene.camera
    t = np.tan(np.radians(cam.fovy) / 2.0)
    aspect = scene.image.width / scene.image.height
    x = (2.0 * (np.arange(width) + 0.5) / width - 1.0) * t * aspect
    y = (1.0 - 2.0 * (np.arange(height) + 0.5) / height) * t
    xx, yy = np.meshgrid(x, y)
    d = np.stack([xx.ravel(), yy.ravel(), -np.ones(xx.size)], axis=1)
    return d, look_at(cam.eye, cam.target, cam.up)


# -- ray / surface intersections, object space; each returns (entry t, exit t), inf = none --

def _quadratic_roots(a, b, c):
    """Both roots of a t^2 + 2 b t + c = 0 (nan where none), in the stable form."""
    disc = b * b - a * c
    ok = disc >= 0.0
    root = np.sqrt(np.where(ok, disc, 0.0))
    q = -(b + np.copysign(root, b))
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = q / a, c / q
    t1 = np.where(ok, t1, np.nan)
    t2 = np.where(ok & (q != 0), t2, np.where(ok, t1, np.nan))
    return np.fmin(t1, t2), np.fmax(t1, t2)


def intersect_sphere(o: np.ndarray, d: np.ndarray, radius: float):
    """|o + t d| = radius."""
    t0, t1 = _quadratic_roots(np.sum(d * d, 1), np.sum(o * d, 1), np.sum(o * o, 1) - radius**2)
    return np.where(np.isnan(t0), np.inf, t0), np.where(np.isnan(t1), np.inf, t1)


def intersect_box(o: np.ndarray, d: np.ndarray, half: float):
    """The slab method for |x|, |y|, |z| <= half."""
    with np.errstate(divide="ignore", invalid="ignore"):
        lo = (-half - o) / d
        hi = (half - o) / d
    near = np.nanmax(np.fmin(lo, hi), axis=1)
    far = np.nanmin(np.fmax(lo, hi), axis=1)
    hit = near <= far
    return np.where(hit, near, np.inf), np.where(hit, far, np.inf)


def intersect_rounded_box(o: np.ndarray, d: np.ndarray, half: float, radius: float):
    """The set at distance ``radius`` from the box of half-width ``half``.

    Candidates: the 6 face planes (valid over the flat square), both roots of the
    12 edge cylinders (valid along the edge, in its quadrant) and of the 8 corner
    spheres (valid in their octant); entry and exit are the nearest and farthest
    valid ones. A tolerance of 1e-9 of the size closes the seams between pieces.
    """
    entry = np.full(len(o), np.inf)
    exit_ = np.full(len(o), np.inf)
    outer = np.isfinite(intersect_box(o, d, half + radius)[0])     # only rays that can hit
    if np.any(outer):
        entry[outer], exit_[outer] = _rounded_box_hits(o[outer], d[outer], half, radius)
    return entry, exit_


def _rounded_box_hits(o: np.ndarray, d: np.ndarray, half: float, radius: float):
    eps = 1e-9 * (half + radius)
    candidates = []

    def keep(t, valid):
        candidates.append(np.where(valid & np.isfinite(t), t, np.nan))

    with np.errstate(divide="ignore", invalid="ignore"):
        for k in range(3):
            i, j = [a for a in range(3) if a != k]
            for s in (-1.0, 1.0):
                t = (s * (half + radius) - o[:, k]) / d[:, k]
                p = o + t[:, None] * d
                keep(t, (np.abs(p[:, i]) <= half + eps) & (np.abs(p[:, j]) <= half + eps))
            for si in (-1.0, 1.0):
                for sj in (-1.0, 1.0):
                    oi, oj = o[:, i] - si * half, o[:, j] - sj * half
                    roots = _quadratic_roots(d[:, i]**2 + d[:, j]**2, oi * d[:, i] + oj * d[:, j],
                                             oi * oi + oj * oj - radius**2)
                    for t in roots:
                        p = o + t[:, None] * d
                        keep(t, (np.abs(p[:, k]) <= half + eps) & ((p[:, i] - si * half) * si >= -eps)
                             & ((p[:, j] - sj * half) * sj >= -eps))
        for corner in np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).T.reshape(-1, 3):
            oc = o - corner * half
            for t in _quadratic_roots(np.sum(d * d, 1), np.sum(oc * d, 1),
                                      np.sum(oc * oc, 1) - radius**2):
                p = o + t[:, None] * d
                keep(t, np.all((p - corner * half) * corner >= -eps, axis=1))
    stack = np.stack(candidates, axis=1)
    entry, exit_ = np.nanmin(np.where(np.isnan(stack), np.inf, stack), axis=1), \
        np.nanmax(np.where(np.isnan(stack), -np.inf, stack), axis=1)
    hit = np.isfinite(entry)
    return np.where(hit, entry, np.inf), np.where(hit, exit_, np.inf)


# -- shapes: intersection, normal and material at the hit ---------------------------------

def _die_size(obj: SceneObject) -> tuple[float, float]:
    q = {**die_shape.DEFAULTS, **obj.params}
    return q["size"], q["bevel"]


def intersect_object(obj: SceneObject, o: np.ndarray, d: np.ndarray):
    if obj.shape == "sphere":
        return intersect_sphere(o, d, obj.params.get("radius", 1.0))
    if obj.shape == "cube":
        return intersect_box(o, d, obj.params.get("size", 2.0) / 2.0)
    size, bevel = _die_size(obj)
    if bevel == 0.0:
        return intersect_box(o, d, size / 2.0)
    return intersect_rounded_box(o, d, die_shape.flat_half_width(size, bevel), bevel)


def surface_normal(obj: SceneObject, p: np.ndarray) -> np.ndarray:
    """The exact outward normal at surface points ``p`` (object space)."""
    if obj.shape == "sphere":
        return normalize(p)
    if obj.shape == "die" and _die_size(obj)[1] > 0.0:
        size, bevel = _die_size(obj)
        h = die_shape.flat_half_width(size, bevel)
        return normalize(p - np.clip(p, -h, h))
    axis = np.argmax(np.abs(p), axis=1)
    n = np.zeros_like(p)
    n[np.arange(len(p)), axis] = np.sign(p[np.arange(len(p)), axis])
    return n


def material_index(obj: SceneObject, p: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Index into :func:`refshade.shapes.object_materials` at points ``p`` with normals ``n``.

    On the die the face is the one the normal points to most (as in the
    tessellation, where each face owns the bevel up to 45 degrees), and a point
    within ``pip_radius`` of one of that face's pip centres is a pip.
    """
    if obj.shape != "die":
        return np.zeros(len(p), dtype=np.int64)
    q = {**die_shape.DEFAULTS, **obj.params}
    axis = np.argmax(np.abs(n), axis=1)
    sign = np.sign(n[np.arange(len(n)), axis])
    face_number = np.zeros(len(p), dtype=np.int64)
    is_pip = np.zeros(len(p), dtype=bool)
    for count, (normal, u, v) in die_shape.FACE_FRAMES.items():
        normal = np.array(normal)
        on_face = (axis == np.argmax(np.abs(normal))) & (sign == normal.sum())
        face_number[on_face] = count
        uv = np.stack([p[on_face] @ np.array(u, float), p[on_face] @ np.array(v, float)], axis=1)
        centres = die_shape.pip_centres(count, q["size"], q["bevel"])
        distance = np.linalg.norm(uv[:, None, :] - centres[None], axis=2).min(axis=1)
        is_pip[np.flatnonzero(on_face)] = distance < q["pip_radius"]
    pip_id = len(object_materials(obj)) - 1
    if "face_materials" in obj.params:
        return np.where(is_pip, pip_id, face_number - 1)
    return np.where(is_pip, pip_id, 0)


def check_analytic(scene: Scene) -> None:
    for i, obj in enumerate(scene.objects):
        if obj.shape not in ANALYTIC_SHAPES:
            raise SceneError(scene.source, f"objects[{i}].shape",
                             f'method "exact" needs an analytic surface; a {obj.shape} has none '
                             f"(exact supports {', '.join(ANALYTIC_SHAPES)})")


def trace(scene: Scene, width: int, height: int):
    """Nearest allowed hit of every sample: eye-space points, normals, materials, facing.

    Returns ``(hit (N,) bool, p_eye (K, 3), n_eye (K, 3), front (K,) bool,
    material (K,) int into the scene-wide table, tables)`` for the K hit samples.
    """
    check_analytic(scene)
    d_eye, view = sample_rays(scene, width, height)
    rotation = view[:3, :3]
    eye = np.asarray(scene.camera.eye, dtype=np.float64)
    d_world = d_eye @ rotation              # rotation^T applied to each row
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
        o = np.broadcast_to(m_inv[:3, :3] @ eye + m_inv[:3, 3], d_world.shape)
        d = d_world @ m_inv[:3, :3].T
        entry, exit_ = intersect_object(obj, o, d)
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
    p_eye = best_t[k, None] * d_eye[k]
    n_eye = np.zeros((len(k), 3))
    material = np.zeros(len(k), dtype=np.int64)
    fronts, backs, offset = [], [], 0
    for index, obj in enumerate(scene.objects):
        materials = object_materials(obj)
        sel = best_object[k] == index
        if np.any(sel):
            m, m_inv = inverses[index]
            p_world = eye + best_t[k[sel], None] * d_world[k[sel]]
            p_obj = p_world @ m_inv[:3, :3].T + m_inv[:3, 3]
            n_obj = surface_normal(obj, p_obj)
            n_eye[sel] = normalize(n_obj @ normal_matrix(m).T) @ rotation.T
            material[sel] = offset + material_index(obj, p_obj, n_obj)
        fronts += materials
        backs += [obj.back_material] * len(materials)
        offset += len(materials)
    return hit, p_eye, n_eye, best_front[k], material, (MaterialTable.of(fronts),
                                                         MaterialTable.of(backs))
