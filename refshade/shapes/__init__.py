"""Shapes: the keys each accepts, and their tessellation into world-space meshes."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .._mesh import Mesh, vertex_normals, weld
from .._scene import Material, SceneError, SceneObject
from .._scenefile import MAX_SUBDIVISIONS, array_of, integer, number, text
from ..lighting import normalize
from ..transforms import apply_point, model_matrix, normal_matrix
from . import cube, die, sphere

positive = number(0.0, lo_open=True)

SHAPE_PARAMETERS: dict[str, dict[str, Any]] = {
    "sphere": {"radius": positive, "segments": integer(3, 4096), "rings": integer(2, 4096)},
    "cube": {"size": positive, "subdivisions": integer(1, MAX_SUBDIVISIONS)},
    "die": {"size": positive, "bevel": number(0.0), "pip_radius": positive,
            "subdivisions": integer(1, MAX_SUBDIVISIONS), "pip_material": "material",
            "face_materials": "materials6"},
    "mesh": {"path": text, "positions": array_of((3,), float),
             "faces": array_of((3,), int), "normals": array_of((3,), float),
             "colors": array_of((4,), float, alt_tail=(3,))},
}

DEFAULT_PIP_MATERIAL = Material(ambient=(0.02, 0.02, 0.02, 1.0), diffuse=(0.02, 0.02, 0.02, 1.0))


def check_shape_params(obj: SceneObject, path: str, source: str,
                       allow_outside_paths: bool = False) -> None:
    """Cross-key checks that a single key's check cannot make."""
    p = obj.params
    key = lambda name: f"{path}.{name}"  # noqa: E731
    if obj.shape == "die":
        size = p.get("size", die.DEFAULTS["size"])
        bevel = p.get("bevel", die.DEFAULTS["bevel"])
        if bevel >= size / 2.0:
            raise SceneError(source, key("bevel"), f"must be below size/2 = {size / 2:g}, got {bevel:g}")
        limit = die.max_pip_radius(size, bevel)
        radius = p.get("pip_radius", die.DEFAULTS["pip_radius"])
        if radius >= limit:
            raise SceneError(source, key("pip_radius"),
                             f"must be below (size/2 - bevel)/3 = {limit:g} so pips fit, got {radius:g}")
    if obj.shape == "mesh":
        inline = [k for k in ("positions", "faces", "normals", "colors") if k in p]
        if "path" in p and inline:
            raise SceneError(source, key(inline[0]), "give either path or an inline mesh, not both")
        if "path" not in p:
            for needed in ("positions", "faces"):
                if needed not in p:
                    raise SceneError(source, key(needed), "an inline mesh needs positions and faces")
            count = len(p["positions"])
            if p["faces"].min() < 0 or p["faces"].max() >= count:
                bad = int(np.argmax((p["faces"] < 0).any(1) | (p["faces"] >= count).any(1)))
                raise SceneError(source, key(f"faces[{bad}]"),
                                 f"vertex index out of range 0..{count - 1}")
            for per_vertex in ("normals", "colors"):
                if per_vertex in p and len(p[per_vertex]) != count:
                    raise SceneError(source, key(per_vertex),
                                     f"needs one entry per position ({count}), got {len(p[per_vertex])}")
        else:
            base = Path(source).parent if source != "<dict>" else Path.cwd()
            resolved = (base / p["path"]).resolve()
            if base.resolve() not in resolved.parents and not allow_outside_paths:
                raise SceneError(source, key("path"),
                                 f"'{p['path']}' is outside the scene file's folder ({base}); "
                                 "allow it with --allow-outside-paths")
            if not resolved.is_file():
                raise SceneError(source, key("path"), f"no such file: {resolved}")
            p["resolved_path"] = resolved


def _load_mesh_file(path: Path, source: str, key: str) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    try:
        import trimesh
    except ImportError:
        raise SceneError(source, key, "reading mesh files needs trimesh: pip install 'refshade[mesh]'") \
            from None
    try:
        loaded = trimesh.load(path, force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types for unreadable files
        raise SceneError(source, key, f"cannot read mesh {path.name}: {exc}") from None
    positions = np.asarray(loaded.vertices, dtype=np.float64)
    faces = np.asarray(loaded.faces, dtype=np.int64)
    if len(faces) == 0:
        raise SceneError(source, key, f"mesh {path.name} has no triangles")
    colors = None
    visual = getattr(loaded, "visual", None)
    if visual is not None and getattr(visual, "kind", None) == "vertex":
        colors = np.asarray(visual.vertex_colors, dtype=np.float64)[:, :4] / 255.0
    return positions, faces, colors


def object_materials(obj: SceneObject) -> list[Material]:
    """The front materials an object's ``material_ids`` index: the die's are its body (or
    six face materials, faces 1..6) then its pips; every other shape has one."""
    if obj.shape != "die":
        return [obj.material]
    pip_material = obj.params.get("pip_material", DEFAULT_PIP_MATERIAL)
    if "face_materials" in obj.params:
        return [*obj.params["face_materials"], pip_material]
    return [obj.material, pip_material]


def object_mesh(obj: SceneObject, source: str = "<dict>", path: str = "objects[0]") -> Mesh:
    """Tessellate one object in its own coordinates (before the modelling transform)."""
    p = obj.params
    colors = None
    if obj.shape == "sphere":
        q = {**sphere.DEFAULTS, **p}
        positions, faces = sphere.sphere_triangles(q["radius"], q["segments"], q["rings"])
        normals = vertex_normals(positions, faces)
        ids, materials = np.zeros(len(faces), dtype=np.int64), [obj.material]
    elif obj.shape == "cube":
        q = {**cube.DEFAULTS, **p}
        positions, normals, faces = cube.cube_triangles(q["size"], q["subdivisions"])
        ids, materials = np.zeros(len(faces), dtype=np.int64), [obj.material]
    elif obj.shape == "die":
        q = {**die.DEFAULTS, **p}
        raw, faces, numbers, pips = die.die_triangles(q["size"], q["bevel"], q["pip_radius"],
                                                      q["subdivisions"])
        materials = object_materials(obj)
        ids = np.where(pips, 6, numbers - 1) if "face_materials" in p else pips.astype(np.int64)
        if q["bevel"] > 0.0:
            # one smooth surface: shared seams, normals averaged across faces and bevels
            positions, normals, faces = weld(raw, faces, ids, tolerance=q["size"] * 1e-9)
        else:
            # sharp edges: each face keeps its own vertices, so its own normals
            face_of_vertex = np.zeros(len(raw), dtype=np.int64)
            face_of_vertex[faces] = numbers[:, None]
            positions, normals, faces = _weld_per_face(raw, faces, ids, face_of_vertex, q["size"])
    else:  # mesh
        if "resolved_path" in p:
            positions, faces, colors = _load_mesh_file(p["resolved_path"], source, f"{path}.path")
        else:
            positions, faces, colors = p["positions"], p["faces"], p.get("colors")
        normals = normalize(p["normals"]) if "normals" in p else vertex_normals(positions, faces)
        ids, materials = np.zeros(len(faces), dtype=np.int64), [obj.material]
    return Mesh(positions=positions, normals=normals, faces=faces, material_ids=ids,
                materials=materials, back_materials=[obj.back_material] * len(materials),
                colors=colors, color_material=obj.color_material, name=obj.name)


def _weld_per_face(raw, faces, ids, face_of_vertex, size):
    """Weld within each die face only (sharp die): no vertex is shared across an edge.

    ``die_triangles`` lists the faces 1..6 in order, so the concatenation keeps
    the drawing order.
    """
    positions, normals, out_faces = [], [], []
    offset = 0
    for face_number in range(1, 7):
        mask = face_of_vertex[faces[:, 0]] == face_number
        p, n, f = weld(raw, faces[mask], ids[mask], tolerance=size * 1e-9)
        positions.append(p)
        normals.append(n)
        out_faces.append(f + offset)
        offset += len(p)
    return np.concatenate(positions), np.concatenate(normals), np.concatenate(out_faces)


def transform_mesh(mesh: Mesh, obj: SceneObject) -> Mesh:
    """Apply the object's modelling transform; normals by the inverse transpose, renormalised.

    A mirroring transform (negative determinant) reverses the winding so that
    faces stay counter-clockwise seen from the front.
    """
    m = model_matrix(obj.translate, obj.rotate, obj.scale)
    faces = mesh.faces if np.linalg.det(m[:3, :3]) > 0 else mesh.faces[:, ::-1].copy()
    return Mesh(positions=apply_point(m, mesh.positions),
                normals=normalize(mesh.normals @ normal_matrix(m).T), faces=faces,
                material_ids=mesh.material_ids, materials=mesh.materials,
                back_materials=mesh.back_materials, colors=mesh.colors,
                color_material=mesh.color_material, name=mesh.name)
