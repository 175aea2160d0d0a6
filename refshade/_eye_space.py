"""The scene in eye space: its objects tessellated in world space, the viewing transform
and the projection, the lights as glLight stores them, and every mesh as one set of arrays
with its material tables (:func:`prepare`): what every shading pass reads.
"""

from __future__ import annotations

import dataclasses
import functools
import os
from pathlib import Path
from typing import Any

import numpy as np

from ._limits import check_memory
from .lighting import EyeLight, normalize
from .material import Material
from .mesh import Mesh
from .scene import Scene, SceneObject
from .shading import COLOR_MODES, MaterialTable, ShadingInput
from .shapes import SHAPES
from .transforms import apply_linear, apply_point, look_at, model_matrix, normal_matrix

SceneLike = Scene | str | os.PathLike[str] | dict[str, Any]
"""A :class:`Scene`, the path of a scene file, or a dict of its tables."""


def as_scene(scene: SceneLike) -> Scene:
    """A Scene as it is, a scene file's path loaded, a dict read as a scene file's tables."""
    if isinstance(scene, Scene):
        return scene
    if isinstance(scene, (str, os.PathLike)):
        from .scenefile import load_scene

        return load_scene(scene)
    if isinstance(scene, dict):
        from .scenefile import scene_from_dict

        return scene_from_dict(scene)
    raise TypeError(f"expected a Scene, the path of a scene file or a dict of its tables; "
                    f"got {type(scene).__name__}")


def tessellate(scene: SceneLike) -> list[Mesh]:
    """One :class:`Mesh` per object, in world coordinates, in the scene's order.

    Meshes are memoised per object content (a small LRU cache), so that rendering
    the same scene again skips tessellation as a GPU renderer keeps its buffers; their
    arrays are read-only (copy them to modify).
    """
    scene = as_scene(scene)
    check_memory(scene, image=False)
    return [_object_in_world(_fingerprint(obj), obj, scene.source, f"objects[{i}]")
            for i, obj in enumerate(scene.objects)]


def _fingerprint(obj: SceneObject) -> tuple[Any, ...]:
    """Everything a tessellation depends on, hashable (arrays by shape and bytes)."""
    def frozen(value: Any) -> Any:
        if isinstance(value, Path):              # a mesh file: changes when the file does
            stat = value.stat()
            return (str(value), stat.st_mtime_ns, stat.st_size)
        if isinstance(value, np.ndarray):
            return (value.shape, value.dtype.str, value.tobytes())
        if isinstance(value, (list, tuple)):
            return tuple(frozen(v) for v in value)
        return value if not isinstance(value, dict) else tuple(
            (k, frozen(v)) for k, v in sorted(value.items()))

    return (obj, frozen(obj.params))


def transform_mesh(mesh: Mesh, obj: SceneObject) -> Mesh:
    """Apply the object's modelling transform; normals by the inverse transpose, renormalised.

    A mirroring transform (negative determinant) reverses the winding so that
    faces stay counter-clockwise seen from the front.
    """
    m = model_matrix(obj.translate, obj.rotate, obj.scale)
    faces = mesh.faces if np.linalg.det(m[:3, :3]) > 0 else mesh.faces[:, ::-1].copy()
    return dataclasses.replace(mesh, positions=apply_point(m[:3], mesh.positions),
                               normals=normalize(apply_linear(normal_matrix(m), mesh.normals)),
                               faces=faces)


@functools.lru_cache(maxsize=16)
def _object_in_world(fingerprint: tuple[Any, ...], obj: SceneObject, source: str,
                     path: str) -> Mesh:
    mesh = transform_mesh(SHAPES[obj.shape].tessellate(obj, source, path), obj)
    for array in (mesh.positions, mesh.normals, mesh.faces, mesh.material_ids, mesh.colors):
        if array is not None:
            array.setflags(write=False)
    return mesh


def eye_lights(scene: Scene, view: np.ndarray) -> list[EyeLight]:
    """Lights transformed by the view matrix, as glLight right after gluLookAt (OpenGL 2.1, 2.14.1)."""
    lights = []
    for light in scene.lights:
        s = view[:3, :3] @ np.asarray(light.spot_direction, dtype=np.float64)
        lights.append(EyeLight(
            position=view @ np.asarray(light.position, dtype=np.float64),
            ambient=light.colour("ambient"), diffuse=light.colour("diffuse"),
            specular=light.colour("specular"), spot_direction=s / np.linalg.norm(s),
            spot_exponent=light.spot_exponent, spot_cutoff=light.spot_cutoff,
            attenuation=light.attenuation))
    return lights


def matrices(scene: SceneLike) -> dict[str, Any]:
    """The matrices and vectors refshade draws ``scene`` with, for setting up another engine.

    Every matrix is 4 x 4 (3 x 3 for normals), row-major nested lists, for column vectors
    as in OpenGL: ``clip = projection @ view @ model @ [x, y, z, 1]`` (load the transpose
    with ``glLoadMatrixd``, or pass ``transpose=GL_TRUE`` to ``glUniformMatrix4fv``).

    Returns
    -------
    dict with ``view`` (gluLookAt, GLU 1.3 section 4.1), ``projection`` (gluPerspective,
    aspect = width / height), ``viewport`` (glViewport(0, 0, width, height), depth range
    [0, 1]; OpenGL's window y runs up, refshade's image row 0 is the top), ``objects``
    (per object: ``model`` = T R_1 ... R_k S (glTranslate, glRotate, glScale, OpenGL 2.1
    section 2.11.2), ``model_view`` = view @ model and ``normal_matrix`` = the inverse
    transpose of model_view's upper 3 x 3, as GLSL's ``gl_NormalMatrix`` (section 2.11.3)
    to eye space, ``world_normal_matrix`` the same of ``model``) and ``lights`` (eye-space
    ``position``, as glLight stores it after gluLookAt, section 2.14.1, and the unit
    eye-space ``spot_direction``).
    """
    scene = as_scene(scene)
    cam, img = scene.camera, scene.image
    view = look_at(cam.eye, cam.target, cam.up)

    def rows(m: np.ndarray) -> list[list[float]]:
        return [[float(v) for v in row] for row in m]

    objects = []
    for i, obj in enumerate(scene.objects):
        model = model_matrix(obj.translate, obj.rotate, obj.scale)
        objects.append({"index": i, "shape": obj.shape, "model": rows(model),
                        "model_view": rows(view @ model),
                        "normal_matrix": rows(normal_matrix(view @ model)),
                        "world_normal_matrix": rows(normal_matrix(model))})
    lights = [{"index": i, "position": [float(v) for v in light.position],
               "spot_direction": [float(v) for v in light.spot_direction]}
              for i, light in enumerate(eye_lights(scene, view))]
    return {
        "convention": "column vectors: clip = projection @ view @ model @ [x, y, z, 1]; "
                      "matrices as row-major nested lists",
        "camera": {"eye": list(cam.eye), "target": list(cam.target), "up": list(cam.up),
                   "fovy": cam.fovy, "aspect": img.width / img.height, "near": cam.near,
                   "far": cam.far},
        "view": rows(view),
        "projection": rows(cam.projection_matrix(img.width / img.height)),
        "viewport": {"x": 0, "y": 0, "width": img.width, "height": img.height,
                     "depth_range": [0.0, 1.0], "image_row_0": "top"},
        "objects": objects, "lights": lights}


def _color_slots(mesh: Mesh, face: str) -> np.ndarray | None:
    """Per-vertex flags of the material slots that track the vertex colour on one side."""
    cm = mesh.color_material
    if cm is None or mesh.colors is None or cm.face not in (face, "front_and_back"):
        return None
    slots = np.zeros(4, dtype=bool)
    for name in COLOR_MODES[cm.mode]:
        slots[("ambient", "diffuse", "specular", "emission").index(name)] = True
    return np.broadcast_to(slots, (len(mesh.positions), 4))


def prepare(scene: Scene, meshes: list[Mesh], view: np.ndarray, specular_model: str) -> ShadingInput:
    """All meshes as one, in eye space, with material tables and eye-space lights."""
    positions, normals, faces, ids, vertex_material, colors = ([] for _ in range(6))
    slot_front: list[np.ndarray] = []
    slot_back: list[np.ndarray] = []
    fronts: list[Material] = []
    backs: list[Material] = []
    vertex_offset = material_offset = 0
    # glColorMaterial has no effect under colour-index lighting (OpenGL 2.1, 2.14.5)
    index_mode = scene.shading.color_mode == "index"
    any_colors = not index_mode and any(m.colors is not None and m.color_material is not None
                                        for m in meshes)
    for mesh in meshes:
        positions.append(apply_point(view[:3], mesh.positions))
        normals.append(apply_linear(view[:3, :3], mesh.normals))
        faces.append(mesh.faces + vertex_offset)
        ids.append(mesh.material_ids + material_offset)
        per_vertex = np.zeros(len(mesh.positions), dtype=np.int64)
        per_vertex[mesh.faces] = mesh.material_ids[:, None]
        vertex_material.append(per_vertex + material_offset)
        fronts += mesh.materials
        backs += mesh.back_materials
        if any_colors:
            v = len(mesh.positions)
            colors.append(mesh.colors[:, :3] if mesh.colors is not None else np.zeros((v, 3)))
            for side, out in (("front", slot_front), ("back", slot_back)):
                s = _color_slots(mesh, side)
                out.append(np.zeros((v, 4), dtype=bool) if s is None else s)
        vertex_offset += len(mesh.positions)
        material_offset += len(mesh.materials)
    def cat(parts: list[np.ndarray], shape: tuple[int, ...]) -> np.ndarray:
        return np.concatenate(parts) if parts else np.zeros(shape)

    return ShadingInput(
        positions=cat(positions, (0, 3)), normals=cat(normals, (0, 3)),
        faces=cat(faces, (0, 3)).astype(np.int64), material_ids=cat(ids, (0,)).astype(np.int64),
        vertex_material=cat(vertex_material, (0,)).astype(np.int64),
        front=MaterialTable.of(fronts), back=MaterialTable.of(backs),
        lights=eye_lights(scene, view), global_ambient=np.asarray(scene.light_model.ambient[:3]),
        local_viewer=local_viewer(scene), two_side=scene.light_model.two_side,
        specular_model=specular_model, color_index=index_mode,
        colors=np.concatenate(colors) if any_colors else None,
        color_front=np.concatenate(slot_front) if any_colors else None,
        color_back=np.concatenate(slot_back) if any_colors else None).in_precision(
            np.float32 if scene.shading.precision == "float32" else np.float64)


def window_depth(z_eye: np.ndarray, projection: np.ndarray) -> np.ndarray:
    """The depth buffer's value of eye-space depths ``z_eye`` (negative in front of the eye):
    clip z over clip w, mapped by glDepthRange(0, 1) (OpenGL 2.1, 2.11.1:
    ``z_w = (z_ndc + 1) / 2``); the projection's z and w rows do not depend on x and y
    (gluPerspective's ``((f + n) z_e + 2 f n) / ((n - f) (-z_e))``, glOrtho's affine z)."""
    z_clip = projection[2, 2] * z_eye + projection[2, 3]
    w_clip = projection[3, 2] * z_eye + projection[3, 3]
    return 0.5 * (z_clip / w_clip + 1.0)


def local_viewer(scene: Scene) -> bool:
    """GL_LIGHT_MODEL_LOCAL_VIEWER as lit: with it, the view vector is the direction from the
    point to the eye-coordinate origin ``(0, 0, 0, 1)``, whatever the projection (OpenGL 2.1,
    section 2.14.1, the definition of ``VP_e``: under glOrtho too, as Mesa's fixed function
    lights); without it, ``(0, 0, 1)``."""
    return scene.light_model.local_viewer


def projection_of(scene: Scene) -> np.ndarray:
    """The scene's projection matrix for its image's aspect."""
    return scene.camera.projection_matrix(scene.image.width / scene.image.height)
