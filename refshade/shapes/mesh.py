"""A triangle mesh, inline (``positions``, ``faces``, ``normals``, ``colors``) or from a file.

Files are read with trimesh (OBJ, PLY, STL, OFF, glTF/GLB, ...). Their triangle count
is read from the file's own header or face list first, so that the memory limit
refuses a mesh too large before anything is allocated.
"""

from __future__ import annotations

import json
import re
import struct
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._checks import Context, SceneError, array_of, join, path_text
from ..lighting import normalize
from ..mesh import Mesh, vertex_normals
from ._base import Shape

if TYPE_CHECKING:
    from ..scene import SceneObject

INLINE_KEYS = ("positions", "faces", "normals", "colors")
BYTES_PER_TRIANGLE_AT_LEAST = 12
"""For a format whose header says nothing, a bound: no format stores a triangle in fewer
bytes than three 4-byte indices."""


def _ply_faces(header: bytes) -> int:
    match = re.search(rb"^element\s+face\s+(\d+)", header, re.MULTILINE)
    return int(match.group(1)) if match else 0


def _obj_triangles(path: Path) -> int:
    """Each ``f`` line of k vertices is k - 2 triangles (a fan), read line by line."""
    count = 0
    with open(path, "rb") as f:
        for line in f:
            if line.startswith(b"f ") or line.startswith(b"f\t"):
                count += max(len(line.split()) - 3, 0)
    return count


def _stl_triangles(path: Path, size: int) -> int:
    with open(path, "rb") as f:
        head = f.read(84)
        if len(head) == 84 and 84 + 50 * struct.unpack("<I", head[80:])[0] == size:
            return int(struct.unpack("<I", head[80:])[0])      # binary STL
        f.seek(0)
        return sum(line.lstrip().startswith(b"facet") for line in f)


def _gltf_triangles(path: Path) -> int:
    raw = path.read_bytes() if path.suffix.lower() == ".gltf" else _glb_json(path)
    document = json.loads(raw)
    accessors = document.get("accessors", [])
    count = 0
    for mesh in document.get("meshes", []):
        for primitive in mesh.get("primitives", []):
            index = primitive.get("indices", primitive.get("attributes", {}).get("POSITION"))
            if isinstance(index, int) and 0 <= index < len(accessors):
                count += int(accessors[index].get("count", 0)) // 3
    return count


def _glb_json(path: Path) -> bytes:
    with open(path, "rb") as f:
        header = f.read(20)
        if len(header) < 20 or header[:4] != b"glTF":
            return b"{}"
        length = struct.unpack("<I", header[12:16])[0]
        return f.read(length)


def file_triangle_count(path: Path) -> int:
    """Triangles a mesh file holds, read from its header or face list (no mesh is built)."""
    suffix = path.suffix.lower()
    size = path.stat().st_size
    try:
        if suffix == ".ply":
            with open(path, "rb") as f:
                return _ply_faces(f.read(65536).split(b"end_header")[0])
        if suffix == ".obj":
            return _obj_triangles(path)
        if suffix == ".stl":
            return _stl_triangles(path, size)
        if suffix == ".off":
            with open(path, "rb") as f:
                words = b" ".join(line.split(b"#")[0] for line in f.readlines(65536)).split()
            return int(words[2]) if words[:1] == [b"OFF"] and len(words) > 3 else 0
        if suffix in (".gltf", ".glb"):
            return _gltf_triangles(path)
    except (OSError, ValueError, KeyError, IndexError, struct.error):
        pass                     # an unreadable header is refused by the reader, with its reason
    return size // BYTES_PER_TRIANGLE_AT_LEAST


def load_mesh_file(path: Path, source: str, key: str) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Positions, triangles and RGBA vertex colours (or None) of a mesh file, via trimesh."""
    try:
        import trimesh
    except ImportError:
        raise SceneError(source, key, "reading mesh files needs trimesh: pip install 'refshade[mesh]'") \
            from None
    try:
        loaded: Any = trimesh.load(path, force="mesh", process=False)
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


class TriangleMesh(Shape):
    """``path`` (a mesh file, relative to the scene file), or ``positions`` and ``faces``
    (counter-clockwise front) with optional ``normals`` and ``colors`` per position."""

    name = "mesh"
    parameters = {"path": path_text, "positions": array_of(3, float),
                  "faces": array_of(3, int), "normals": array_of(3, float),
                  "colors": array_of(4, float, alt_width=3)}

    def check(self, params: dict[str, Any], path: str, context: Context) -> None:
        def fail(name: str, reason: str) -> SceneError:
            return SceneError(context.source, join(path, name), reason)

        inline = [k for k in INLINE_KEYS if k in params]
        if "path" in params:
            if inline:
                raise fail(inline[0], "give either path or an inline mesh, not both")
            base = context.folder or Path.cwd()
            resolved = (base / params["path"]).resolve()
            if not context.allow_outside_paths and base.resolve() not in resolved.parents:
                raise fail("path", f"'{params['path']}' is outside the scene file's folder "
                                   f"({base}); allow it with --allow-outside-paths")
            if not resolved.is_file():
                raise fail("path", f"no such file: {resolved}")
            params["path"] = resolved
            return
        for needed in ("positions", "faces"):
            if needed not in params:
                raise fail(needed, "an inline mesh needs positions and faces")
        count = len(params["positions"])
        faces = params["faces"]
        if len(faces) and (faces.min() < 0 or faces.max() >= count):
            bad = int(np.argmax((faces < 0).any(1) | (faces >= count).any(1)))
            raise SceneError(context.source, f"{join(path, 'faces')}[{bad}]",
                             f"vertex index out of range 0..{count - 1}")
        for per_vertex in ("normals", "colors"):
            if per_vertex in params and len(params[per_vertex]) != count:
                raise fail(per_vertex, f"needs one entry per position ({count}), "
                                       f"got {len(params[per_vertex])}")

    def triangle_count(self, params: dict[str, Any]) -> int:
        if "path" in params:
            return file_triangle_count(Path(params["path"]))
        return len(params["faces"])

    def tessellate(self, obj: SceneObject, source: str, path: str) -> Mesh:
        p = obj.params
        if "path" in p:
            positions, faces, colors = load_mesh_file(Path(p["path"]), source, f"{path}.path")
        else:
            positions, faces, colors = p["positions"], p["faces"], p.get("colors")
        normals = normalize(p["normals"]) if "normals" in p else vertex_normals(positions, faces)
        return Mesh.single(positions, normals, faces, obj, colors)
