"""Mesh files: OBJ + MTL and glTF 2.0 by refshade's own readers, the rest through trimesh.

OBJ and glTF carry what the lecture's model uses (per-face materials, normals as the
author gave them or as the format says to compute them, node transforms), so they are
read here, with the file's line or key in every message and a warning for each thing
not used. PLY, STL, OFF and the other formats trimesh reads give positions, triangles
and vertex colours.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .._warnings import Unused
from ._common import MeshFile, MeshFileError

__all__ = ["MeshFile", "MeshFileError", "read_mesh_file"]


def file_dependencies(path: Path, root: Path | None = None) -> list[Path]:
    """The other files a mesh file names and its reader reads (an OBJ's MTL libraries, a
    glTF's external buffers), resolved as the reader resolves them; names that do not
    resolve to a readable file are left out (the reader reports them)."""
    suffix = path.suffix.lower()
    try:
        if suffix == ".obj":
            from .obj import mtl_libraries

            return mtl_libraries(path, root)
        if suffix in (".gltf", ".glb"):
            from .gltf import buffer_files

            return buffer_files(path, root)
    except MeshFileError:
        pass
    return []


def read_mesh_file(path: Path, root: Path | None = None) -> MeshFile:
    """The mesh in ``path``, by its suffix; :class:`MeshFileError` names what is wrong.

    ``root``: the folder that the files the mesh file names (an OBJ's MTL libraries, a
    glTF's buffers) must stay inside (:func:`refshade._paths.resolve`); None allows any."""
    suffix = path.suffix.lower()
    if suffix == ".obj":
        from .obj import read_obj

        return read_obj(path, root)
    if suffix in (".gltf", ".glb"):
        from .gltf import read_gltf

        return read_gltf(path, root)
    if suffix == ".ply":
        ply_unused(path).warn()
    if suffix == ".stl":                 # every STL facet carries a normal refshade does not use
        unused = Unused(str(path))
        unused.note("facet normals (refshade averages the faces' normals)", "facets")
        unused.warn()
    return _read_with_trimesh(path)


PLY_USED = {"vertex": {"x", "y", "z", "red", "green", "blue", "alpha"},
            "face": {"vertex_indices", "vertex_index"}}
PLY_KINDS = {"nx": "vertex normals (nx, ny, nz; refshade averages the faces' normals)",
             "ny": "vertex normals (nx, ny, nz; refshade averages the faces' normals)",
             "nz": "vertex normals (nx, ny, nz; refshade averages the faces' normals)",
             "s": "texture coordinates", "t": "texture coordinates", "u": "texture coordinates",
             "v": "texture coordinates", "texture_u": "texture coordinates",
             "texture_v": "texture coordinates"}


def ply_unused(path: Path) -> Unused:
    """What a PLY header declares that refshade does not draw: any property but a vertex's
    position and colour and a face's vertex list, and any element but vertices and faces,
    each kind at its first header line."""
    unused = Unused(str(path))
    element = ""
    try:
        with open(path, "rb") as f:
            for number, raw in enumerate(f, start=1):
                words = raw.decode("ascii", errors="replace").split()
                if not words or words[0] == "end_header" or number > 10_000:
                    break
                if words[0] == "element" and len(words) > 1:
                    element = words[1]
                    if element not in PLY_USED:
                        unused.note(f"element '{element}'", str(number))
                elif words[0] == "property" and element in PLY_USED:
                    name = words[-1]
                    if name not in PLY_USED[element]:
                        kind = PLY_KINDS.get(name, f"{element} property '{name}'") \
                            if element == "vertex" else f"{element} property '{name}'"
                        if kind not in unused.places:    # nx, ny, nz are one thing
                            unused.note(kind, str(number))
    except OSError:
        pass                       # an unreadable file is reported by the reader
    return unused


def _read_with_trimesh(path: Path) -> MeshFile:
    """Positions, triangles and RGBA vertex colours of any other format trimesh reads."""
    try:
        import trimesh
    except ImportError:
        raise MeshFileError(f"{path}: reading {path.suffix} files needs trimesh: "
                            "pip install 'refshade[mesh]'") from None
    try:
        loaded: Any = trimesh.load(path, force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types for unreadable files
        raise MeshFileError(f"{path}: cannot read mesh: {exc}") from None
    faces = np.asarray(getattr(loaded, "faces", np.zeros((0, 3))), dtype=np.int64).reshape(-1, 3)
    if len(faces) == 0:
        raise MeshFileError(f"{path}: no triangles")
    count = len(getattr(loaded, "vertices", ()))
    if faces.min() < 0 or faces.max() >= count:
        bad = int(np.argmax((faces < 0).any(1) | (faces >= count).any(1)))
        raise MeshFileError(f"{path}: face {bad}: vertex index out of range 0..{count - 1}")
    colors = None
    visual = getattr(loaded, "visual", None)
    if visual is not None and getattr(visual, "kind", None) == "vertex":
        colors = np.asarray(visual.vertex_colors, dtype=np.float64)[:, :4] / 255.0
    return MeshFile(positions=np.asarray(loaded.vertices, dtype=np.float64), faces=faces,
                    colors=colors)
