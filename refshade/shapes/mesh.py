"""A triangle mesh, inline (``positions``, ``faces``, ``normals``, ``colors``, per-face
``materials`` with ``material_ids``) or from a file.

OBJ (with its MTL) and glTF/GLB are read by :mod:`refshade.meshfiles`, the other
formats (PLY, STL, OFF, ...) with trimesh. Their triangle count
is read from the file's own header or face list first, so that the memory limit
refuses a mesh too large before anything is allocated.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import re
import struct
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._checks import (
    MAX_MAGNITUDE,
    Context,
    SceneError,
    array_of,
    choice,
    instance_of,
    join,
    number,
    path_text,
    text,
    tuple_of,
)
from .._paths import InputRefused, regular_file_error, resolve
from .._warnings import RefshadeWarning, printable
from ..lighting import normalize
from ..material import Material, read_material
from ..mesh import NORMAL_MODES, Mesh, flat_normals, smooth_normals, vertex_normals
from ..meshfiles import MeshFileError, read_mesh_file
from ._base import Shape

if TYPE_CHECKING:
    from .._object import SceneObject


def _indices(value: Any, key: str, source: str) -> np.ndarray:
    """A list of integers (or a 1-D integer array): one material index per face."""
    rows = array_of(1, int)(np.asarray(value).reshape(-1, 1) if isinstance(value, np.ndarray)
                            else [[v] for v in value] if isinstance(value, (list, tuple))
                            else value, key, source)
    return rows[:, 0]

def _function(value: Any, key: str, source: str) -> Any:
    """A callable (through the API only)."""
    if not callable(value):
        raise SceneError(source, key, f"must be a function of a Material, got {type(value).__name__}")
    return value


def _trimesh(value: Any, key: str, source: str) -> Any:
    """A ``trimesh.Trimesh`` (through the API only): anything with ``vertices`` and ``faces``."""
    if not (hasattr(value, "vertices") and hasattr(value, "faces")):
        raise SceneError(source, key, f"must be a trimesh.Trimesh, got {type(value).__name__}")
    return value


def trimesh_arrays(mesh: Any) -> dict[str, np.ndarray]:
    """The inline keys a ``trimesh.Trimesh`` stands for: ``positions`` and ``faces`` as it
    holds them (no merging, no reordering) and ``colors`` for vertex colours. Normals are
    refshade's average unless ``normals`` is given beside it (``normals=mesh.vertex_normals``
    for trimesh's): trimesh computes and caches vertex normals on first use, so whether a
    Trimesh "has" normals cannot be told from outside."""
    params = {"positions": np.asarray(mesh.vertices, dtype=np.float64),
              "faces": np.asarray(mesh.faces, dtype=np.int64).reshape(-1, 3)}
    visual = getattr(mesh, "visual", None)
    if visual is not None and getattr(visual, "kind", None) == "vertex":
        params["colors"] = np.asarray(visual.vertex_colors, dtype=np.float64)[:, :4] / 255.0
    return params


INLINE_KEYS = ("positions", "faces", "normals", "colors", "materials", "material_ids")
ROOT = "_root"
"""The parameter the check sets (never a file's key): the folder every file the mesh file
names must stay inside, "" when outside paths are allowed."""
BYTES_PER_TRIANGLE_AT_LEAST = 12
"""For a format whose header says nothing, a bound: no format stores a triangle in fewer
bytes than three 4-byte indices."""


OBJ_BYTES_PER_WORD = 130
OBJ_BYTES_PER_TRIANGLE = 800
GLTF_BYTES_PER_TRIANGLE = 720
GLTF_BYTES_PER_POSITION = 240
TRIMESH_BYTES_PER_TRIANGLE = 1000
"""The readers' peak traced memory (tracemalloc), measured on generated meshes of 10k to
100k triangles and rounded up (``tests/security/test_limits_files.py`` measures it again
and fails if a reader outgrows its estimate): an OBJ's words (every ``v``, ``vn`` and
``f`` line, as Python strings and lists) and its triangles (index arrays, the vertex
merge); a glTF's triangles and positions, per node that draws the mesh."""


@dataclasses.dataclass(frozen=True)
class FileEstimate:
    """What a mesh file will cost, from its own numbers: the triangles it draws and the
    reader's peak memory in bytes."""

    triangles: int
    reading_bytes: int


OBJ_BYTES_BASE = 3 << 19
"""A read's fixed buffers, whatever the file's size (NumPy's text parser takes its lines in
blocks of about a megabyte): 1.5 MiB, measured 1.0 MiB on a file of one triangle."""
OBJ_BYTES_PER_LINE = 100
"""The fast OBJ reader's arrays per line of any kind (where each line starts and ends, its
kind, the other lines' indices, sorted), measured and rounded up."""

_OBJ_SPACE = np.zeros(256, dtype=bool)
_OBJ_SPACE[[9, 10, 11, 12, 13, 28, 29, 30, 31, 32]] = True
"""The ASCII bytes Python's ``str.split`` splits at (the readers' words)."""


ESTIMATE_BLOCK = 1 << 20
"""The OBJ estimate counts a block of about this many bytes at a time (whole lines), so
that its own arrays stay a small multiple of a block, whatever the file."""


def _obj_counts(data: np.ndarray) -> tuple[int, int, int]:
    """(words, lines, triangles) of whole lines of an OBJ's bytes (see :func:`_obj_estimate`)."""
    space = _OBJ_SPACE[data]
    starts = ~space
    starts[1:] &= space[:-1]
    word_at = np.flatnonzero(starts)
    del starts
    breaks = np.flatnonzero((data == 10) | (data == 13))
    triangles = 0
    if len(word_at):
        line_of = np.searchsorted(breaks, word_at)          # the line break after each word
        first = np.r_[0, np.flatnonzero(np.diff(line_of)) + 1]
        counts = np.diff(np.r_[first, len(word_at)])
        head = word_at[first]
        after = np.minimum(head + 1, len(data) - 1)
        is_face = (data[head] == ord("f")) & ((head + 1 == len(data)) | space[after])
        triangles = int(np.maximum(counts[is_face] - 3, 0).sum())
    return len(word_at), len(breaks), triangles


def _obj_estimate(raw: bytes) -> FileEstimate:
    """Every line of every kind and its words, counted by NumPy over the bytes, a block of
    whole lines at a time (:data:`ESTIMATE_BLOCK`; no line split, no word made): the readers
    hold about :data:`OBJ_BYTES_PER_WORD` a word and :data:`OBJ_BYTES_PER_LINE` a line; an
    ``f`` of k corners is k - 2 triangles (a fan). Conservative where a file hides its
    words: with a line continuation every word may be a corner, and every byte outside ASCII
    may be a separator (a no-break space)."""
    data = np.frombuffer(raw, dtype=np.uint8)
    if not len(data):
        return FileEstimate(0, OBJ_BYTES_BASE)
    words = lines = triangles = 0
    begin = 0
    while begin < len(data):
        end = min(begin + ESTIMATE_BLOCK, len(data))
        if end < len(data):                  # up to the block's last line break
            last = raw.rfind(b"\n", begin, end)
            end = last + 1 if last >= begin else end
        w, n, t = _obj_counts(data[begin:end])
        words, lines, triangles = words + w, lines + n, triangles + t
        begin = end
    hidden = int(np.count_nonzero(data >= 0x80))
    if b"\\" in raw:
        triangles = max(triangles, words)
    words, triangles = words + hidden, triangles + hidden
    return FileEstimate(triangles, OBJ_BYTES_BASE + OBJ_BYTES_PER_WORD * words
                        + OBJ_BYTES_PER_TRIANGLE * triangles + OBJ_BYTES_PER_LINE * (lines + 1))


def _gltf_estimate(path: Path) -> FileEstimate:
    """Each node's mesh counted once per node that draws it: the triangles of every
    primitive (from its indices' or positions' count) and its positions."""
    raw = path.read_bytes() if path.suffix.lower() == ".gltf" else _glb_json(path)
    document = json.loads(raw)
    accessors = document.get("accessors", [])

    def count(index: Any) -> int:
        if isinstance(index, int) and 0 <= index < len(accessors) and isinstance(accessors[index], dict):
            value = accessors[index].get("count", 0)
            return value if isinstance(value, int) and value > 0 else 0
        return 0

    per_mesh = []
    for mesh in document.get("meshes", []):
        triangles = positions = 0
        for primitive in mesh.get("primitives", []) if isinstance(mesh, dict) else []:
            if not isinstance(primitive, dict):
                continue
            attributes = primitive.get("attributes", {})
            corners = count(primitive.get("indices", attributes.get("POSITION")))
            mode = primitive.get("mode", 4)
            triangles += corners // 3 if mode == 4 else max(corners - 2, 0) if mode in (5, 6) else 0
            positions += count(attributes.get("POSITION")) if isinstance(attributes, dict) else 0
        per_mesh.append((triangles, positions))
    triangles = positions = 0
    for node in document.get("nodes", []):
        mesh = node.get("mesh") if isinstance(node, dict) else None
        if isinstance(mesh, int) and 0 <= mesh < len(per_mesh):
            triangles += per_mesh[mesh][0]
            positions += per_mesh[mesh][1]
    return FileEstimate(triangles, GLTF_BYTES_PER_TRIANGLE * triangles
                        + GLTF_BYTES_PER_POSITION * positions)


def _ply_faces(header: bytes) -> int:
    match = re.search(rb"^element\s+face\s+(\d+)", header, re.MULTILINE)
    return int(match.group(1)) if match else 0


def _stl_triangles(path: Path, size: int) -> int:
    with open(path, "rb") as f:
        head = f.read(84)
        if len(head) == 84 and 84 + 50 * struct.unpack("<I", head[80:])[0] == size:
            return int(struct.unpack("<I", head[80:])[0])      # binary STL
        f.seek(0)
        return sum(line.lstrip().startswith(b"facet") for line in f)


def _glb_json(path: Path) -> bytes:
    with open(path, "rb") as f:
        header = f.read(20)
        if len(header) < 20 or header[:4] != b"glTF":
            return b"{}"
        length = struct.unpack("<I", header[12:16])[0]
        return f.read(length)


def file_estimate(path: Path) -> FileEstimate:
    """What a mesh file will cost, read from its header or statements (no mesh is built);
    a header that cannot be read is bounded by the file's size. Computed once per file
    (its device, inode, size and time), however many times a render asks."""
    try:
        info = path.stat()
    except OSError:
        return FileEstimate(0, 0)                 # the reader says what is wrong with it
    from .._memory import memory_limit_bytes

    return _file_estimate(str(path), info.st_dev, info.st_ino, info.st_size, info.st_mtime_ns,
                          memory_limit_bytes() / 8)


@functools.lru_cache(maxsize=256)
def _file_estimate(name: str, device: int, inode: int, size: int, changed: int,
                   readable: float) -> FileEstimate:
    """``readable``: what the OBJ and glTF readers read at most (an eighth of the limit)."""
    from .._paths import InputRefused, read_bytes

    path = Path(name)
    suffix = path.suffix.lower()
    try:
        if suffix in (".obj", ".gltf") and size > readable:
            # the reader refuses it unread; so does the estimate, without reading it
            return FileEstimate(size // BYTES_PER_TRIANGLE_AT_LEAST, 8 * size)
        if suffix == ".obj":
            return _obj_estimate(read_bytes(path, readable, "mesh file"))
        if suffix in (".gltf", ".glb"):
            return _gltf_estimate(path)
        triangles = -1
        if suffix == ".ply":
            with open(path, "rb") as f:
                triangles = _ply_faces(f.read(65536).split(b"end_header")[0])
        elif suffix == ".stl":
            triangles = _stl_triangles(path, size)
        elif suffix == ".off":
            with open(path, "rb") as f:
                words = b" ".join(line.split(b"#")[0] for line in f.readlines(65536)).split()
            triangles = int(words[2]) if words[:1] == [b"OFF"] and len(words) > 3 else -1
        if triangles >= 0:
            return FileEstimate(triangles, TRIMESH_BYTES_PER_TRIANGLE * triangles)
    except (OSError, ValueError, KeyError, IndexError, TypeError, AttributeError, RecursionError,
            struct.error, InputRefused, MemoryError):
        pass                     # an unreadable header is refused by the reader, with its reason
    bound = size // BYTES_PER_TRIANGLE_AT_LEAST
    return FileEstimate(bound, TRIMESH_BYTES_PER_TRIANGLE * bound)


def file_triangle_count(path: Path) -> int:
    """Triangles a mesh file holds, read from its header or statements (no mesh is built)."""
    return file_estimate(path).triangles


_vectors = array_of(3, float)
_mode = choice(NORMAL_MODES)


def _normals(value: Any, key: str, source: str) -> Any:
    """Per-vertex normals (rows of 3 numbers), or a word of :data:`refshade.mesh.NORMAL_MODES`."""
    return _mode(value, key, source) if isinstance(value, str) else _vectors(value, key, source)


class TriangleMesh(Shape):
    """``path`` (a mesh file, relative to the scene file), or ``positions`` and ``faces``
    (counter-clockwise front) with optional ``normals`` and ``colors`` per position and
    per-face materials: ``materials`` (a list of material tables) indexed by
    ``material_ids`` (one per face); the object's ``back_material`` is every face's back.
    Through the API, ``material_transform`` (a function of a Material) is applied to every
    material a mesh file gives (refshade's one-term views use it)."""

    name = "mesh"
    parameters = {"path": path_text, "positions": array_of(3, float),
                  "faces": array_of(3, int), "normals": _normals,
                  "crease_angle": number(0.0, 180.0),
                  "colors": array_of(4, float, alt_width=3),
                  "materials": tuple_of(instance_of(Material, read_material)),
                  "material_ids": _indices, "trimesh": _trimesh,
                  "material_transform": _function, ROOT: text}

    def materials(self, obj: SceneObject) -> list[Material]:
        return list(obj.params["materials"]) if "materials" in obj.params else [obj.material]

    def check(self, params: dict[str, Any], path: str, context: Context) -> None:
        def fail(name: str, reason: str) -> SceneError:
            return SceneError(context.source, join(path, name), reason)

        if "crease_angle" in params and params.get("normals") != "smooth":
            raise fail("crease_angle", 'applies with normals = "smooth"')
        inline = [k for k in INLINE_KEYS if k in params
                  and not (k == "normals" and isinstance(params[k], str))]
        if "trimesh" in params:
            clash = [k for k in ("path", "positions", "faces") if k in params]
            if clash:
                raise fail(clash[0], "give either a trimesh or path / positions and faces, not both")
            arrays = trimesh_arrays(params.pop("trimesh"))
            for name, value in arrays.items():
                if name not in params:
                    params[name] = self.parameters[name](value, join(path, "trimesh"), context.source)
            inline = [k for k in INLINE_KEYS if k in params]
        if "path" in params:
            if inline:
                raise fail(inline[0], "give either path or an inline mesh, not both")
            base = context.folder or Path.cwd()
            if ROOT not in params or context.loader:
                root = None if context.allow_outside_paths else base.resolve()
                params[ROOT] = "" if root is None else str(root)
            root = Path(params[ROOT]) if params[ROOT] else None
            try:
                resolved = resolve(base, str(params["path"]), root)
            except InputRefused as exc:
                raise fail("path", f"'{printable(str(params['path']), 200)}': {exc}") from None
            error = regular_file_error(resolved)
            if error:
                raise fail("path", f"{resolved}: {error}")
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
            if per_vertex in params and not isinstance(params[per_vertex], str) \
                    and len(params[per_vertex]) != count:
                raise fail(per_vertex, f"needs one entry per position ({count}), "
                                       f"got {len(params[per_vertex])}")
        given = [k for k in ("materials", "material_ids") if k in params]
        if len(given) == 1:
            other = "material_ids" if given[0] == "materials" else "materials"
            raise fail(other, f"per-face materials need both materials and material_ids "
                              f"({given[0]} given alone)")
        if given:
            ids, n = params["material_ids"], len(params["materials"])
            if not n:
                raise fail("materials", "must hold at least one material table")
            if len(ids) != len(faces):
                raise fail("material_ids", f"needs one entry per face ({len(faces)}), got {len(ids)}")
            if len(ids) and (ids.min() < 0 or ids.max() >= n):
                bad = int(np.argmax((ids < 0) | (ids >= n)))
                raise SceneError(context.source, f"{join(path, 'material_ids')}[{bad}]",
                                 f"material index out of range 0..{n - 1}, got {int(ids[bad])}")

    def triangle_count(self, params: dict[str, Any]) -> int:
        if "path" in params:
            return file_triangle_count(Path(params["path"]))
        return len(params["faces"])

    def reading_bytes(self, params: dict[str, Any]) -> int:
        return file_estimate(Path(params["path"])).reading_bytes if "path" in params else 0

    def tessellate(self, obj: SceneObject, source: str, path: str) -> Mesh:
        p = obj.params
        if "path" in p:
            return self._from_file(obj, Path(p["path"]), source, f"{path}.path")
        positions, faces, colors = p["positions"], p["faces"], p.get("colors")
        given = p.get("normals")
        normals = normalize(given) if given is not None and not isinstance(given, str) \
            else vertex_normals(positions, faces)
        positions, normals, faces, colors = _normals_as_asked(p, positions, normals, faces, colors)
        if "materials" in p:
            ids = np.asarray(p["material_ids"])
            positions, normals, faces, colors = split_by_material(positions, normals, faces, ids,
                                                                  colors)
            return Mesh.of_object(positions, normals, faces, ids, list(p["materials"]), obj, colors)
        return Mesh.single(positions, normals, faces, obj, colors)

    def _from_file(self, obj: SceneObject, file: Path, source: str, key: str) -> Mesh:
        """A mesh file's triangles, normals, per-face materials (the object's own material
        where the file gives none) and vertex colours."""
        root = obj.params.get(ROOT)
        try:
            read = read_mesh_file(file, Path(root) if root else None)
        except MeshFileError as exc:
            raise SceneError(source, key, str(exc)) from None
        for name, values in (("positions", read.positions), ("normals", read.normals)):
            if values is not None and not (np.all(np.isfinite(values))
                                           and np.abs(values).max(initial=0) <= MAX_MAGNITUDE):
                raise SceneError(source, key, f"{file}: {name} beyond {MAX_MAGNITUDE:g} after the "
                                              "file's transforms")
        normals = read.normals if read.normals is not None else vertex_normals(read.positions,
                                                                               read.faces)
        mode = obj.params.get("normals", "file")
        if read.faceted and mode == "file":
            warnings.warn(f"{file}: no vn and no smoothing groups (s): drawn faceted, as the OBJ "
                          f"format says (normals = \"smooth\" on {key.removesuffix('.path')} "
                          "averages them)", RefshadeWarning, stacklevel=2)
        positions, normals, faces, colors = _normals_as_asked(obj.params, read.positions, normals,
                                                              read.faces, read.colors)
        if mode != "file" and read.material_ids is not None:
            positions, normals, faces, colors = split_by_material(positions, normals, faces,
                                                                  read.material_ids, colors)
        read = dataclasses.replace(read, positions=positions, faces=faces, colors=colors)
        color_material = obj.color_material or read.color_material
        if read.colors is not None and color_material is None:
            warnings.warn(f"{file}: vertex colours: not used ({key.removesuffix('.path')} has no "
                          "color_material table)", RefshadeWarning, stacklevel=2)
        if read.materials is None or read.material_ids is None:
            mesh = Mesh.single(read.positions, normals, read.faces, obj, read.colors)
        else:
            transform = obj.params.get("material_transform", lambda m: m)
            materials = [obj.material if m is None else
                         transform(dataclasses.replace(obj.material, **m) if isinstance(m, dict) else m)
                         for m in read.materials]
            mesh = Mesh.of_object(read.positions, normals, read.faces, read.material_ids,
                                  materials, obj, read.colors)
        return dataclasses.replace(mesh, color_material=color_material)


def _normals_as_asked(params: dict[str, Any], positions: np.ndarray, normals: np.ndarray,
                      faces: np.ndarray, colors: np.ndarray | None) -> tuple[Any, ...]:
    """The mesh with the normals ``params["normals"]`` asks for (a word): as they are
    (``file``), averaged (``smooth``, with ``crease_angle``), or each face's (``flat``)."""
    mode = params.get("normals", "file")
    if not isinstance(mode, str) or mode == "file":
        return positions, normals, faces, colors
    if mode == "smooth":
        positions, faces, normals, source = smooth_normals(positions, faces,
                                                           params.get("crease_angle", 180.0))
    else:
        positions, faces, normals, source = flat_normals(positions, faces)
    return positions, normals, faces, None if colors is None else colors[source]


def split_by_material(positions: np.ndarray, normals: np.ndarray, faces: np.ndarray,
                      material_ids: np.ndarray, colors: np.ndarray | None) -> tuple[
        np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    """One vertex per (vertex, material) pair, with the normal it had before the split.

    OpenGL lights a vertex with the material current when the vertex is drawn: a vertex
    that two faces of different materials share is lit once per material (glMaterial
    between the runs of glDrawElements), and its normal, averaged over every face, is the
    same in both. Splitting it keeps exactly that for Gouraud and GL_FLAT, which light
    vertices.
    """
    pairs = np.stack([faces.ravel(), np.repeat(material_ids, 3)], axis=1)
    unique, inverse = np.unique(pairs, axis=0, return_inverse=True)
    vertex = unique[:, 0]
    return (positions[vertex], normals[vertex], inverse.reshape(faces.shape).astype(np.int64),
            None if colors is None else colors[vertex])
