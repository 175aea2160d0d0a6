"""Wavefront OBJ and its MTL material library, read as their authors meant them.

What is used (Wavefront *Advanced Visualizer* manual, appendix B1 "Object Files" and
B2 "MTL Material Format"; the mapping is written out in ``docs/scene-format.md``):

* ``v x y z`` positions (``v x y z r g b``: vertex colours, the common extension);
  ``vn`` normals, used as given (normalised, as GL_NORMALIZE would) on the corners
  that name one; ``f`` polygons, split into fans ``(v0, vi, vi+1)`` in file order;
  negative indices count back from the latest vertex.
* ``s N`` smoothing groups give the normals of corners without ``vn``: the
  angle-weighted average of the normals of the group's polygons that share the
  position; ``s 0`` / ``s off`` (and the default before any ``s``, as B1 says) give
  each polygon its own normal (facets). Faces of different materials in one group
  share the averaged normal: the material does not cut the surface.
* ``mtllib`` / ``usemtl`` give per-face materials (:func:`mtl_material`); faces before
  any ``usemtl``, or naming a material the library lacks, take the scene object's own.

Everything else (texture coordinates and maps, lines and points, free-form geometry,
transparency, optical density, PBR extensions) is reported once per kind as unused
(:class:`refshade._warnings.Unused`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._checks import MAX_MAGNITUDE
from .._paths import InputRefused, read_bytes, regular_file_error, resolve
from .._warnings import Unused, excerpt
from ..lighting import normalize
from ..material import Material
from ..mesh import vertex_normals
from ._common import MeshFile, MeshFileError

FREE_FORM = ("vp", "cstype", "deg", "bmat", "step", "curv", "curv2", "surf", "parm", "trim",
             "hole", "scrv", "sp", "end", "con")
RENDER_ATTRIBUTES = ("bevel", "c_interp", "d_interp", "lod", "shadow_obj", "trace_obj", "ctech",
                     "stech", "mg")
NAMES = ("g", "o")
"""Group and object names: they organise a file and change nothing drawn."""


def read_text(path: Path) -> str:
    """A regular file's text (:func:`refshade._paths.read_bytes`), at most the memory
    limit's worth of bytes."""
    from .._memory import memory_limit_bytes

    try:
        return read_bytes(path, memory_limit_bytes() / 8, "mesh file under the memory limit"
                          ).decode("utf-8", errors="replace")
    except InputRefused as exc:
        raise MeshFileError(f"{path}: cannot read: {exc}") from None


def _lines(path: Path) -> list[tuple[int, list[str]]]:
    """(line number, words) of every statement, comments dropped, ``\\`` continuations
    joined."""
    text = read_text(path)
    statements: list[tuple[int, list[str]]] = []
    pending: list[str] = []
    start = 0
    for number, line in enumerate(text.splitlines(), start=1):
        line = line.split("#", 1)[0]
        if not pending:
            start = number
        if line.rstrip().endswith("\\"):
            pending.append(line.rstrip()[:-1])
            continue
        words = " ".join(pending + [line]).split()
        pending = []
        if words:
            statements.append((start, words))
    return statements


def _numbers(words: list[str], where: str, counts: tuple[int, ...]) -> list[float]:
    if len(words) - 1 not in counts:
        raise MeshFileError(f"{where}: '{words[0]}' needs {' or '.join(map(str, counts))} "
                            f"numbers, got {len(words) - 1}")
    try:
        values = [float(w) for w in words[1:]]
    except ValueError:
        raise MeshFileError(f"{where}: '{words[0]}' needs numbers, got "
                            f"'{excerpt(' '.join(words[1:]))}'") from None
    if not all(abs(v) <= MAX_MAGNITUDE for v in values):      # also refuses nan and inf
        raise MeshFileError(f"{where}: '{words[0]}' needs finite numbers of magnitude at most "
                            f"{MAX_MAGNITUDE:g}")
    return values


# -- MTL --------------------------------------------------------------------------------

COLOR_KEYS = {"Ka": "ambient", "Kd": "diffuse", "Ks": "specular", "Ke": "emission"}
MTL_UNUSED = {
    "Tf": "Tf (transmission filter)", "Ni": "Ni (optical density, for refraction)",
    "sharpness": "sharpness (reflection map sharpness)",
    "Pr": "Pr (PBR roughness)", "Pm": "Pm (PBR metallic)", "Ps": "Ps (PBR sheen)",
    "Pc": "Pc (PBR clearcoat)", "Pcr": "Pcr (PBR clearcoat roughness)",
    "aniso": "aniso (PBR anisotropy)", "anisor": "anisor (PBR anisotropy rotation)",
    "bump": "bump (a texture map)", "disp": "disp (a texture map)", "decal": "decal (a texture map)",
    "refl": "refl (a reflection map)", "norm": "norm (a normal map)",
}
ILLUM_MODELS = {0: "colour on, ambient off", 1: "colour on, ambient on",
                2: "highlight on"}


@dataclass
class MtlEntry:
    """One ``newmtl`` block as written: colours, ``Ns``, ``illum``, and where it is."""

    name: str
    line: int
    colors: dict[str, tuple[float, float, float]] = field(default_factory=dict)
    shininess: float | None = None
    illum: int | None = None


def mtl_material(entry: MtlEntry, unused: Unused) -> Material:
    """The OpenGL material (OpenGL 2.1, table 6.10) an MTL entry stands for.

    MTL B2's ``illum`` models are the lecture's equation with terms switched off:
    ``illum 0`` is a constant colour Kd (no lighting: emission = Kd, every other colour
    black); ``illum 1`` is ambient + Lambert (Ka, Kd; Ks unused); ``illum 2`` adds the
    Blinn highlight (Ks, Ns, B2's "highlight on") and is taken when ``illum`` is absent.
    ``Ke`` (emission) is a common extension. Missing colours take OpenGL's defaults
    (Ka 0.2, Kd 0.8, Ks 0, Ke 0, Ns 0). Models 3-10 add reflection, refraction and
    ray tracing, which classic lighting has not: they are lit as model 2, with a warning.
    """
    illum = 2 if entry.illum is None else entry.illum
    where = f"{entry.line}"
    if illum not in ILLUM_MODELS:
        unused.note(f"illum {illum}'s reflection and refraction (lit as illum 2) in "
                    f"material '{entry.name}'", where)
        illum = 2
    defaults = Material()
    rgb = {name: entry.colors.get(key, getattr(defaults, name)[:3]) for key, name in COLOR_KEYS.items()}
    shininess = entry.shininess if entry.shininess is not None else defaults.shininess
    black = (0.0, 0.0, 0.0)

    def ignored(keys: tuple[str, ...]) -> None:
        for key in keys:
            if key in entry.colors or (key == "Ns" and entry.shininess is not None):
                unused.note(f"{key} under illum {illum} ({ILLUM_MODELS[illum]}) in material "
                            f"'{entry.name}'", where)

    if illum == 0:
        ignored(("Ka", "Ks", "Ke", "Ns"))
        rgb = {"ambient": black, "diffuse": black, "specular": black, "emission": rgb["diffuse"]}
    elif illum == 1:
        ignored(("Ks", "Ns"))
        rgb["specular"] = black
    rgba: dict[str, Any] = {k: (*v, 1.0) for k, v in rgb.items()}
    return Material(**rgba, shininess=shininess)


def mtl_libraries(path: Path, root: Path | None) -> list[Path]:
    """The MTL files an OBJ's ``mtllib`` statements name that exist, each once, in order;
    :class:`MeshFileError` for a name outside ``root``."""
    found: list[Path] = []
    for number, words in _lines(path):
        if words[0] == "mtllib":
            for name in words[1:]:
                mtl = _library(path, number, name, root)
                if mtl is not None and mtl not in found:
                    found.append(mtl)
    return found


def _library(path: Path, number: int, name: str, root: Path | None) -> Path | None:
    """Where ``mtllib name`` points (None: no such regular file)."""
    try:
        mtl = resolve(path.parent, name, root)
    except InputRefused as exc:
        raise MeshFileError(f"{path}:{number}: mtllib '{excerpt(name)}': {exc}") from None
    return None if regular_file_error(mtl) else mtl


def read_mtl(path: Path) -> dict[str, Material]:
    """The materials of an MTL file by name."""
    unused = Unused(str(path))
    entries: list[MtlEntry] = []
    for number, words in _lines(path):
        key, where = words[0], f"{path}:{number}"
        if key == "newmtl":
            entries.append(MtlEntry(" ".join(words[1:]), number))
            continue
        if not entries:
            unused.note("statements before any newmtl", str(number), example=key)
            continue
        entry = entries[-1]
        if key in COLOR_KEYS:
            if len(words) > 1 and words[1] in ("spectral", "xyz"):
                raise MeshFileError(f"{where}: '{key} {words[1]}' colours are not supported; "
                                    "give r g b (linear)")
            values = _numbers(words, where, (1, 3))
            entry.colors[key] = (values[0],) * 3 if len(values) == 1 else tuple(values)  # type: ignore[assignment]
        elif key == "Ns":
            (value,) = _numbers(words, where, (1,))
            if value < 0:
                raise MeshFileError(f"{where}: Ns must be >= 0, got {value:g}")
            entry.shininess = value
        elif key == "illum":
            (value,) = _numbers(words, where, (1,))
            if value != int(value) or not 0 <= value <= 10:
                raise MeshFileError(f"{where}: illum must be an integer 0..10, got {words[1]}")
            entry.illum = int(value)
        elif key in ("d", "Tr"):
            values = _numbers([key] + [w for w in words[1:] if w != "-halo"], where, (1,))
            opaque = values[0] == (1.0 if key == "d" else 0.0)
            if not opaque or "-halo" in words:
                unused.note(f"{key} (transparency; refshade draws opaque surfaces)", str(number))
        elif key.startswith("map_"):
            unused.note(f"{key} (a texture map)", str(number))
        elif key in MTL_UNUSED:
            unused.note(MTL_UNUSED[key], str(number))
        else:
            unused.note("unknown statements", str(number), example=key)
    materials = {entry.name: mtl_material(entry, unused) for entry in entries}
    unused.warn()
    return materials


# -- OBJ --------------------------------------------------------------------------------

def _corner(word: str, counts: tuple[int, int], where: str) -> tuple[int, int]:
    """Zero-based position and normal index (-1: none) of a face corner ``v[/vt][/vn]``."""
    parts = word.split("/")
    if len(parts) > 3 or not parts[0]:
        raise MeshFileError(f"{where}: face corner '{excerpt(word)}' is not v, v/vt, v//vn or v/vt/vn")
    try:
        indices = [int(p) if p else 0 for p in parts]
    except ValueError:
        raise MeshFileError(f"{where}: face corner '{excerpt(word)}' needs integer indices") from None
    if any(abs(i) >= 2**62 for i in indices):
        raise MeshFileError(f"{where}: face corner '{excerpt(word)}': index out of range")
    resolved = []
    for index, (value, count) in enumerate(zip((indices[0], indices[2] if len(indices) == 3 else 0),
                                               counts)):
        if index == 1 and value == 0:
            resolved.append(-1)
        elif value == 0:
            raise MeshFileError(f"{where}: index 0 in '{excerpt(word)}' (OBJ indices start at 1)")
        else:
            resolved.append(value - 1 if value > 0 else count + value)
            if value < 0 and resolved[-1] < 0:
                raise MeshFileError(f"{where}: relative index {value} in '{excerpt(word)}' reaches before "
                                    "the first vertex")
    return resolved[0], resolved[1]


def read_obj(path: Path, root: Path | None = None) -> MeshFile:
    """The mesh of an OBJ file (see the module's description), warnings for what is unused.

    ``mtllib`` names resolve inside ``root`` (see :func:`refshade.meshfiles.read_mesh_file`);
    each library is read once however often it is named."""
    unused = Unused(str(path))
    positions: list[list[float]] = []
    colors: list[list[float] | None] = []
    vns: list[list[float]] = []
    corner_pos: list[int] = []
    corner_vn: list[int] = []
    face_sizes: list[int] = []
    face_lines: list[int] = []
    face_material: list[int] = []
    face_group: list[int] = []
    library: dict[str, Material] = {}
    libraries_read: set[Path] = set()
    used_names: dict[str, int] = {}
    material, group = -1, 0
    for number, words in _lines(path):
        key, where = words[0], f"{path}:{number}"
        if key == "v":
            values = _numbers(words, where, (3, 4, 6))
            positions.append(values[:3])
            colors.append(values[3:] if len(values) == 6 else None)
        elif key == "vn":
            vns.append(_numbers(words, where, (3,)))
        elif key == "f":
            if len(words) < 4:
                raise MeshFileError(f"{where}: a face needs at least 3 corners, got {len(words) - 1}")
            for word in words[1:]:
                p, n = _corner(word, (len(positions), len(vns)), where)
                corner_pos.append(p)
                corner_vn.append(n)
            face_sizes.append(len(words) - 1)
            face_lines.append(number)
            face_material.append(material)
            face_group.append(group)
        elif key == "s":
            value = words[1] if len(words) > 1 else "off"
            if value == "off":
                group = 0
            elif value.isascii() and value.isdigit() and len(value) <= 9:
                group = int(value)
            else:
                raise MeshFileError(f"{where}: 's' needs a group number (up to 9 digits) or 'off', "
                                    f"got '{excerpt(value)}'")
        elif key == "usemtl":
            name = " ".join(words[1:])
            if name in library:
                material = used_names.setdefault(name, len(used_names))
            else:
                unused.note("usemtl of a material the library lacks (the object's material is "
                            "drawn)", str(number), example=name)
                material = -1
        elif key == "mtllib":
            for name in words[1:]:
                mtl = _library(path, number, name, root)
                if mtl is None:
                    unused.note("mtllib of a file that does not exist (the object's material is "
                                "drawn)", str(number), example=name)
                elif mtl not in libraries_read:
                    libraries_read.add(mtl)
                    library.update(read_mtl(mtl))
        elif key == "vt":
            unused.note("vt (texture coordinates)", str(number))
        elif key in ("l", "p"):
            unused.note(f"'{key}' ({'lines' if key == 'l' else 'points'}, not drawn)", str(number))
        elif key in ("usemap", "maplib"):
            unused.note(f"{key} (texture maps)", str(number))
        elif key in FREE_FORM:
            unused.note("free-form curves and surfaces (not drawn)", str(number))
        elif key in RENDER_ATTRIBUTES:
            unused.note(f"'{key}' (a display attribute)", str(number))
        elif key not in NAMES:
            unused.note("unknown statements", str(number), example=key)

    if not face_sizes:
        raise MeshFileError(f"{path}: no faces")
    pos_index = np.asarray(corner_pos, dtype=np.int64)
    vn_index = np.asarray(corner_vn, dtype=np.int64)
    ends = np.cumsum(face_sizes)
    bad = np.flatnonzero(pos_index >= len(positions))    # positive indices past the file's end
    if len(bad):
        line = face_lines[int(np.searchsorted(ends, bad[0], side="right"))]
        raise MeshFileError(f"{path}:{line}: vertex index {pos_index[bad[0]] + 1} out of range "
                            f"1..{len(positions)}")
    bad = np.flatnonzero(vn_index >= len(vns))
    if len(bad):
        line = face_lines[int(np.searchsorted(ends, bad[0], side="right"))]
        raise MeshFileError(f"{path}:{line}: normal index out of range 1..{len(vns)}")

    given_colors = [c for c in colors if c is not None]
    if given_colors and len(given_colors) < len(colors):
        unused.note("vertex colours (given on only some 'v' lines)", "1")
    rgba = (np.concatenate([np.asarray(colors, dtype=np.float64), np.ones((len(colors), 1))], axis=1)
            if given_colors and len(given_colors) == len(colors) else None)
    unused.warn()
    return _assemble(np.asarray(positions, dtype=np.float64).reshape(-1, 3),
                     np.asarray(vns, dtype=np.float64).reshape(-1, 3), pos_index, vn_index,
                     np.asarray(face_sizes), np.asarray(face_material), np.asarray(face_group),
                     rgba, [library[name] for name in used_names])


def _fans(face_sizes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Corner indices (T, 3) of every polygon's fan ``(v0, vi, vi+1)`` and each triangle's
    polygon."""
    starts = np.concatenate([[0], np.cumsum(face_sizes)[:-1]])
    polygon = np.repeat(np.arange(len(face_sizes)), face_sizes - 2)
    step = np.arange(len(polygon)) - np.repeat(np.cumsum(face_sizes - 2) - (face_sizes - 2),
                                               face_sizes - 2)
    first = starts[polygon]
    return np.stack([first, first + step + 1, first + step + 2], axis=1), polygon


def _assemble(positions: np.ndarray, vns: np.ndarray, pos_index: np.ndarray, vn_index: np.ndarray,
              face_sizes: np.ndarray, face_material: np.ndarray, face_group: np.ndarray,
              colors: np.ndarray | None, materials: list[Material]) -> MeshFile:
    """One vertex per distinct (position, normal source, material) of the triangles' corners."""
    corners, polygon = _fans(face_sizes)
    tri_pos = pos_index[corners]
    tri_vn = vn_index[corners]
    tri_group = face_group[polygon]
    tri_material = face_material[polygon]
    count = len(corners)

    p = positions[tri_pos]
    facet = normalize(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]))
    # smoothing groups: the average over the group's triangles at each shared position
    smooth = tri_group > 0
    group_key = np.stack([tri_pos[smooth].ravel(), np.repeat(tri_group[smooth], 3)], axis=1)
    smooth_normal = np.zeros((0, 3))
    group_vertex = np.zeros((0,), dtype=np.int64)
    if len(group_key):
        unique, group_vertex = np.unique(group_key, axis=0, return_inverse=True)
        smooth_normal = vertex_normals(positions[unique[:, 0]], group_vertex.reshape(-1, 3))
    corner_group_vertex = np.full((count, 3), -1, dtype=np.int64)
    corner_group_vertex[smooth] = group_vertex.reshape(-1, 3)

    # the normal source of each corner: 0 given vn, 1 smoothing group vertex, 2 the facet
    kind = np.where(tri_vn >= 0, 0, np.where(smooth[:, None], 1, 2))
    value = np.where(kind == 0, tri_vn,
                     np.where(kind == 1, corner_group_vertex, np.arange(count)[:, None]))
    material_ids = np.where(tri_material >= 0, tri_material + 1, 0) if materials else \
        np.zeros(count, dtype=np.int64)
    key = np.stack([tri_pos.ravel(), kind.ravel(), value.ravel(),
                    np.repeat(material_ids, 3)], axis=1)
    unique, inverse = np.unique(key, axis=0, return_inverse=True)
    vertex_pos, vertex_kind, vertex_value = unique[:, 0], unique[:, 1], unique[:, 2]
    normals = np.zeros((len(unique), 3))
    for k, source in ((0, normalize(vns) if len(vns) else vns), (1, smooth_normal), (2, facet)):
        mask = vertex_kind == k
        normals[mask] = source[vertex_value[mask]]
    return MeshFile(positions=positions[vertex_pos], faces=inverse.reshape(-1, 3).astype(np.int64),
                    normals=normals, colors=None if colors is None else colors[vertex_pos],
                    material_ids=material_ids if materials else None,
                    materials=[None, *materials] if materials else None)
