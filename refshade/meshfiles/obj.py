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

import codecs
import dataclasses
import functools
import io
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._checks import MAX_MAGNITUDE
from .._paths import InputRefused, read_bytes, regular_file_error, resolve
from .._warnings import Unused, excerpt
from ..lighting import normalize
from ..material import Material
from ..mesh import flat_normals, vertex_normals
from ._common import MeshFile, MeshFileError

FREE_FORM = ("vp", "cstype", "deg", "bmat", "step", "curv", "curv2", "surf", "parm", "trim",
             "hole", "scrv", "sp", "end", "con")
RENDER_ATTRIBUTES = ("bevel", "c_interp", "d_interp", "lod", "shadow_obj", "trace_obj", "ctech",
                     "stech", "mg")
NAMES = ("g", "o")
"""Group and object names: they organise a file and change nothing drawn."""


def read_raw(path: Path) -> bytes:
    """A regular file's bytes (:func:`refshade._paths.read_bytes`), at most the memory
    limit's worth, without the UTF-8 byte order mark some Windows tools write first."""
    from .._memory import memory_limit_bytes

    try:
        raw = read_bytes(path, memory_limit_bytes() / 8, "mesh file under the memory limit")
        return raw.removeprefix(codecs.BOM_UTF8)
    except InputRefused as exc:
        raise MeshFileError(f"{path}: cannot read: {exc}") from None


def read_text(path: Path) -> str:
    """A regular file's text, undecodable bytes replaced (:func:`read_raw`)."""
    return read_raw(path).decode("utf-8", errors="replace")


def continued(line: str) -> bool:
    """Whether ``line`` (one line, its comment removed) continues on the next: a backslash
    followed by nothing but whitespace, whitespace as Python's ``str.split`` and
    ``str.rstrip`` read it (the class both readers split words by: a tab, U+001F and a
    no-break space are whitespace alike). The one definition both readers use."""
    return line.rstrip().endswith("\\")


def _statements(text: str) -> Iterator[tuple[int, list[str]]]:
    """(line number, words) of every statement, comments dropped, ``\\`` continuations
    joined; one at a time, so that a large file's words are never all held at once."""
    pending: list[str] = []
    start = 0
    for number, line in enumerate(text.splitlines(), start=1):
        line = line.split("#", 1)[0]
        if not pending:
            start = number
        if continued(line):
            pending.append(line.rstrip()[:-1])
            continue
        words = " ".join(pending + [line]).split()
        pending = []
        if words:
            yield start, words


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


@functools.cache
def _gl_defaults() -> Material:
    return Material()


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
    defaults = _gl_defaults()
    rgb = {name: entry.colors.get(key, getattr(defaults, name)[:3]) for key, name in COLOR_KEYS.items()}
    shininess = entry.shininess if entry.shininess is not None else defaults.shininess
    black = (0.0, 0.0, 0.0)

    def ignored(keys: tuple[str, ...]) -> None:
        """Warn of the keys the model leaves unused; a zero colour or Ns 0 changes nothing."""
        for key in keys:
            if key == "Ns":
                said = bool(entry.shininess)
            else:
                colour = entry.colors.get(key)
                said = colour is not None and any(colour)
            if said:
                unused.note(f"{key} under illum {illum} ({ILLUM_MODELS[illum]}) in material "
                            f"'{entry.name}'", where)

    if illum == 0:
        ignored(("Ka", "Ks", "Ke", "Ns"))
        rgb = {"ambient": black, "diffuse": black, "specular": black, "emission": rgb["diffuse"]}
    elif illum == 1:
        ignored(("Ks", "Ns"))
        rgb["specular"] = black
    elif any(rgb["specular"]) and shininess == 0.0:
        # (n.h)^0 = 1 wherever n.l > 0 (OpenGL 2.1, 2.14.1): the whole lit surface is the
        # specular colour, as GL draws it; exporters write it for "no highlight" (MeshLab)
        unused.note(f"Ks with Ns 0 in material '{entry.name}' (a highlight of exponent 0: "
                    "(n.h)^0 = 1 lights the whole surface with Ks; give Ns, or Ks 0 for none)",
                    where, used=True)
    rgba: dict[str, Any] = {k: (*v, 1.0) for k, v in rgb.items()}
    return Material(**rgba, shininess=shininess)


def mtl_libraries(path: Path, root: Path | None) -> list[Path]:
    """The MTL files an OBJ's ``mtllib`` statements name that exist, each once, in order;
    :class:`MeshFileError` for a name outside ``root``."""
    found: list[Path] = []
    for number, words in _statements_named(read_raw(path), "mtllib"):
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
    for number, words in _statements(read_text(path)):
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
    normal = indices[2] if len(parts) == 3 and parts[2] else None      # '1/2/': no normal
    resolved = []
    for value, count in zip((indices[0], normal), counts):
        if value is None:
            resolved.append(-1)
        elif value == 0:
            raise MeshFileError(f"{where}: index 0 in '{excerpt(word)}' (OBJ indices start at 1)")
        else:
            resolved.append(value - 1 if value > 0 else count + value)
            if value < 0 and resolved[-1] < 0:
                raise MeshFileError(f"{where}: relative index {value} in '{excerpt(word)}' reaches before "
                                    "the first vertex")
    return resolved[0], resolved[1]


TEXTURE_COORDINATES = "vt (texture coordinates)"


class _Statements:
    """What an OBJ file's statements other than ``v``, ``vn`` and ``f`` set: the current
    material and smoothing group, the libraries read, and what is unused."""

    def __init__(self, path: Path, root: Path | None):
        self.path, self.root = path, root
        self.unused = Unused(str(path))
        self.library: dict[str, Material] = {}
        self.libraries_read: set[Path] = set()
        self.used_names: dict[str, int] = {}
        self.material, self.group = -1, 0

    def take(self, number: int, words: list[str]) -> None:
        key, where = words[0], f"{self.path}:{number}"
        if key == "s":
            value = words[1] if len(words) > 1 else "off"
            if value == "off":
                self.group = 0
            elif value.isascii() and value.isdigit() and len(value) <= 9:
                self.group = int(value)
            else:
                raise MeshFileError(f"{where}: 's' needs a group number (up to 9 digits) or 'off', "
                                    f"got '{excerpt(value)}'")
        elif key == "usemtl":
            name = " ".join(words[1:])
            if name in self.library:
                self.material = self.used_names.setdefault(name, len(self.used_names))
            else:
                self.unused.note("usemtl of a material the library lacks (the object's material is "
                                 "drawn)", str(number), example=name)
                self.material = -1
        elif key == "mtllib":
            for name in words[1:]:
                mtl = _library(self.path, number, name, self.root)
                if mtl is None:
                    self.unused.note("mtllib of a file that does not exist (the object's material "
                                     "is drawn)", str(number), example=name)
                elif mtl not in self.libraries_read:
                    self.libraries_read.add(mtl)
                    self.library.update(read_mtl(mtl))
        elif key == "vt":
            self.unused.note(TEXTURE_COORDINATES, str(number))
        elif key in ("l", "p"):
            self.unused.note(f"'{key}' ({'lines' if key == 'l' else 'points'}, not drawn)", str(number))
        elif key in ("usemap", "maplib"):
            self.unused.note(f"{key} (texture maps)", str(number))
        elif key in FREE_FORM:
            self.unused.note("free-form curves and surfaces (not drawn)", str(number))
        elif key in RENDER_ATTRIBUTES:
            self.unused.note(f"'{key}' (a display attribute)", str(number))
        elif key not in NAMES:
            self.unused.note("unknown statements", str(number), example=key)


@dataclass
class _Parsed:
    """An OBJ file's arrays, before the triangles are assembled."""

    positions: np.ndarray          # (V, 3)
    colors: np.ndarray | None      # (V, 3) where every 'v' line has a colour
    some_colors: bool              # some 'v' lines have colours, others not
    vns: np.ndarray                # (N, 3)
    pos_index: np.ndarray          # per corner, zero-based
    vn_index: np.ndarray           # per corner, -1: none
    face_sizes: np.ndarray
    face_material: np.ndarray
    face_group: np.ndarray
    line_of: Callable[[int], int]  # the line of a face (for an error naming it)


def read_obj(path: Path, root: Path | None = None) -> MeshFile:
    """The mesh of an OBJ file (see the module's description), warnings for what is unused.

    ``mtllib`` names resolve inside ``root`` (see :func:`refshade.meshfiles.read_mesh_file`);
    each library is read once however often it is named. The ``v``, ``vn`` and ``f`` lines
    are parsed by NumPy, all at once (:func:`_parse_fast`); a file that holds anything that
    path does not take (a line continuation, a comment after numbers, a malformed number or
    corner) is read line by line (:func:`_parse_by_line`), which says where and why."""
    raw = read_raw(path)
    statements = _Statements(path, root)
    parsed = _parse_fast(raw, statements)
    if parsed is None:
        parsed = _parse_by_line(path, raw.decode("utf-8", errors="replace"), statements)
    return _finish(path, parsed, statements)


ODD_LINE_BREAKS = (b"\x0b", b"\x0c", b"\x1c", b"\x1d", b"\x1e", b"\xc2\x85", b"\xe2\x80\xa8",
                   b"\xe2\x80\xa9")
"""What ``str.splitlines`` also ends a line at: a file holding one is read line by line,
so that a message names the line as the line-by-line reader counts it."""

BLANK, OTHER, V, VN, VT, F = range(6)
"""A line's kind, by its first bytes (a ``#`` comment or an empty line is blank)."""

FACE_BYTES = np.zeros(256, dtype=bool)
FACE_BYTES[list(b"0123456789+-/ \t\n")] = True


@dataclass
class _Lines:
    """Where each line of a file's bytes starts and ends, and its kind: every line told
    apart at once, by NumPy."""

    raw: bytes
    starts: np.ndarray
    ends: np.ndarray
    kind: np.ndarray

    @classmethod
    def of(cls, raw: bytes) -> _Lines:
        data = np.frombuffer(raw, dtype=np.uint8)
        breaks = np.flatnonzero(data == ord("\n"))
        starts = np.concatenate([[0], breaks + 1])
        ends = np.concatenate([breaks, [len(data)]])
        head = np.concatenate([data, np.zeros(3, dtype=np.uint8)])
        c0, c1, c2 = (head[starts + k] for k in range(3))
        kind = np.full(len(starts), OTHER, dtype=np.int8)
        kind[(ends == starts) | (c0 == ord("#"))] = BLANK
        kind[(c0 == ord("v")) & (c1 == ord(" "))] = V
        kind[(c0 == ord("v")) & (c1 == ord("n")) & (c2 == ord(" "))] = VN
        kind[(c0 == ord("v")) & (c1 == ord("t")) & (c2 == ord(" "))] = VT
        kind[(c0 == ord("f")) & (c1 == ord(" "))] = F
        return cls(raw, starts, ends, kind)

    def of_kind(self, kind: int) -> np.ndarray:
        return np.flatnonzero(self.kind == kind)

    def joined(self, lines: np.ndarray) -> bytes:
        """The lines (ascending indices), each after a newline; a run of neighbouring lines
        is copied as one slice."""
        cut = np.flatnonzero(np.diff(lines) != 1) + 1
        first, last = lines[np.r_[0, cut]], lines[np.r_[cut - 1, len(lines) - 1]]
        return b"\n" + b"\n".join([self.raw[self.starts[a]:self.ends[b]] for a, b in zip(first, last)])

    def words(self, line: int) -> list[str]:
        text = self.raw[self.starts[line]:self.ends[line]].decode("utf-8", errors="replace")
        return text.split("#", 1)[0].split()


def _plain(raw: bytes) -> bytes | None:
    """A file's bytes with every line ended by ``\\n`` (CRLF, as Windows exporters write,
    made LF: the lines and their numbers stay the line-by-line reader's), or None for what
    only that reader reads as it should: a line continuation (``\\`` at a line's end) or
    another line break."""
    if b"\r" in raw:
        if raw.count(b"\r") != raw.count(b"\r\n"):
            return None
        raw = raw.replace(b"\r\n", b"\n")
    if any(mark in raw for mark in ODD_LINE_BREAKS) or (
            b"\\" in raw and any(continued(line.split("#", 1)[0]) for line in
                                 raw.decode("utf-8", errors="replace").split("\n") if "\\" in line)):
        return None
    return raw


def _statements_named(raw: bytes, key: str) -> Iterator[tuple[int, list[str]]]:
    """(line number, words) of the statements of one key other than ``v``, ``vn``, ``vt``
    and ``f``, as the readers number them, without splitting every line."""
    plain = _plain(raw)
    if plain is None:
        yield from ((n, w) for n, w in _statements(raw.decode("utf-8", errors="replace"))
                    if w[0] == key)
        return
    lines = _Lines.of(plain)
    for line in lines.of_kind(OTHER):
        words = lines.words(int(line))
        if words and words[0] == key:
            yield int(line) + 1, words


def _parse_fast(raw: bytes, statements: _Statements) -> _Parsed | None:
    """The arrays of a well-formed file, or None for anything the line-by-line reader must
    explain (nothing is given to ``statements`` until that is known).

    The lines are told apart by their first bytes (:class:`_Lines`); all the ``v`` lines,
    all the ``vn`` lines and all the ``f`` lines are each parsed by one NumPy call. Only the
    statements of other kinds (materials, smoothing groups, names) are taken one by one, and
    of the ``vt`` lines the first: a face takes the material and smoothing group of the
    last statement before it."""
    plain = _plain(raw)
    if plain is None:
        return None
    lines = _Lines.of(plain)
    v_lines, vn_lines, f_lines = (lines.of_kind(k) for k in (V, VN, F))
    if not len(f_lines):
        return None                                # the careful reader says what is missing
    vertices = _floats(lines, v_lines, b"v", (3, 4, 6)) if len(v_lines) else np.zeros((0, 3))
    vns = _floats(lines, vn_lines, b"vn", (3,)) if len(vn_lines) else np.zeros((0, 3))
    faces = _faces(lines, f_lines, v_lines, vn_lines)
    if vertices is None or vns is None or faces is None:
        return None
    texture = lines.of_kind(VT)
    visited = np.union1d(lines.of_kind(OTHER), texture[:1])
    # two passes over the other lines, one line's words at a time (a file of millions of
    # unknown statements holds no list of them): the first only looks, the second takes
    for line in visited:
        first = lines.words(int(line))[:1]
        if first and first[0] in ("v", "vn", "f"):
            return None                            # indented, or a tab after the key
    changes: list[int] = []
    materials, groups = [-1], [0]
    for line in visited:
        line_words = lines.words(int(line))
        if line_words:
            statements.take(int(line) + 1, line_words)
            if (statements.material, statements.group) != (materials[-1], groups[-1]):
                changes.append(int(line))          # only where a face's state changes
                materials.append(statements.material)
                groups.append(statements.group)
    statements.unused.note_places(TEXTURE_COORDINATES, texture[1:] + 1)
    state = np.searchsorted(np.asarray(changes, dtype=np.int64), f_lines)
    positions, colors = vertices[:, :3], vertices[:, 3:] if vertices.shape[1] == 6 else None
    return _Parsed(positions, colors, False, vns, *faces, np.asarray(materials)[state],
                   np.asarray(groups)[state], lambda face: int(f_lines[face]) + 1)


def _floats(lines: _Lines, chosen: np.ndarray, key: bytes, widths: tuple[int, ...]
            ) -> np.ndarray | None:
    """The numbers of the chosen lines of ``key``, each as many as the others and one of
    ``widths`` (NumPy's own parser, which refuses a ragged or malformed line); None for
    anything else, or for values that are not finite or too large."""
    text = lines.joined(chosen).replace(b"\n" + key + b" ", b"\n" + b" " * (len(key) + 1))
    if not text.isascii():
        return None
    try:
        values: np.ndarray = np.loadtxt(io.StringIO(text.decode("ascii")), comments=None, ndmin=2)
    except ValueError:
        return None
    if values.shape[0] != len(chosen) or values.shape[1] not in widths \
            or not (np.abs(values) <= MAX_MAGNITUDE).all():          # also nan and inf
        return None
    return values


def _corner_forms(starts: np.ndarray, slashes: np.ndarray, end: int) -> tuple[np.ndarray, np.ndarray]:
    """Per corner (``starts``: where each begins) its count of slashes and of adjacent pairs
    of them (``slashes``: where each is; ``end``: the text's length)."""
    size, left = divmod(len(slashes), max(len(starts), 1))
    if not left and size in (0, 1, 2):
        # as many slashes as corners have in one form: when each group lies inside its own
        # corner, every corner has that form; a reshape, no search (the usual file)
        grouped = slashes.reshape(len(starts), size)
        if not size or ((grouped[:, 0] > starts) & (grouped[:, -1] < np.r_[starts[1:], end])).all():
            adjacent = grouped[:, 1] - grouped[:, 0] == 1 if size == 2 else np.zeros(len(starts), bool)
            return np.full(len(starts), size), adjacent.astype(np.int64)
    corner = np.searchsorted(starts, slashes, side="right") - 1
    return (np.bincount(corner, minlength=len(starts)),
            np.bincount(corner[1:][np.diff(slashes) == 1], minlength=len(starts)))


MAX_DIGITS = 18
"""The fast face reader's longest index (under 2^63, so int64 holds it exactly); a longer one
is left to the line-by-line reader, which names its line."""


def _integers(data: np.ndarray, digit: np.ndarray) -> np.ndarray | None:
    """Every run of decimal digits in the bytes ``data`` (``digit``: where they are) as an
    integer, negative where a ``-`` opens it, in their order; None where a run is longer
    than :data:`MAX_DIGITS`.

    The digits are accumulated place by place over all runs at once, each pass over the
    runs longer than the place: the work is per digit, in arrays as long as the count of
    numbers (measured 1.0x to 1.4x NumPy's text parser on 50 MB of faces)."""
    edges = np.diff(digit.view(np.int8), prepend=np.int8(0), append=np.int8(0))
    first = np.flatnonzero(edges == 1)
    length = np.flatnonzero(edges == -1)
    del edges
    length -= first
    longest = int(length.max(initial=0))
    if longest > MAX_DIGITS:
        return None
    values = data[first].astype(np.int64) - ord("0")
    for lo in range(0, len(first), 1 << 20):     # a million numbers at a time: small temporaries
        block = slice(lo, lo + (1 << 20))
        starts, lengths, piece = first[block], length[block], values[block]
        for place in range(1, longest):
            longer = np.flatnonzero(lengths > place)
            piece[longer] = piece[longer] * 10 + (data[starts[longer] + place] - ord("0"))
    values[data[np.maximum(first - 1, 0)] == ord("-")] *= -1
    return values


def _faces(lines: _Lines, f_lines: np.ndarray, v_lines: np.ndarray, vn_lines: np.ndarray
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Per corner the position and normal index (zero-based; -1: none), per face its size;
    None unless every corner is ``v``, ``v/vt``, ``v//vn`` or ``v/vt/vn`` (each corner its
    own form, as the line-by-line reader takes them) of non-zero integers.

    Each corner's form is told by its count of slashes and whether two are adjacent; a sign
    must open a number. A corner then gives as many numbers as its form has columns when it
    is well formed and fewer when a part is empty, so the count of all numbers tells."""
    text = lines.joined(f_lines).replace(b"\nf ", b"\n  ")
    data = np.frombuffer(text, dtype=np.uint8)
    if not FACE_BYTES[data].all():
        return None                                # a comment, a letter, a number with a point
    separator = (data == ord(" ")) | (data == ord("\t")) | (data == ord("\n"))
    is_slash = data == ord("/")
    digit = np.concatenate([~separator & ~is_slash & (data != ord("+")) & (data != ord("-")), [False]])
    signs = np.flatnonzero((data == ord("+")) | (data == ord("-")))      # never at 0: a newline
    if not ((separator | is_slash)[signs - 1] & digit[signs + 1]).all():
        return None
    starts = np.flatnonzero(~separator[1:] & separator[:-1]) + 1           # of every corner
    slashes = np.flatnonzero(is_slash)
    form, doubled = _corner_forms(starts, slashes, len(data))
    if (form > 2).any():
        return None
    columns = form + 1 - doubled                   # v 1, v/vt 2, v/vt/vn 3, v//vn 2
    numbers = _integers(data, digit[:-1])
    sizes = np.diff(np.r_[np.searchsorted(starts, np.flatnonzero(data == ord("\n"))), len(starts)])
    if numbers is None or numbers.size != columns.sum() or (sizes < 3).any():
        return None
    last = np.cumsum(columns) - 1
    has_normal = form == 2
    pos = numbers[last - columns + 1]
    vn = np.where(has_normal, numbers[last], 1)
    if (pos == 0).any() or (vn == 0).any():
        return None
    resolved = []
    for given, before in ((pos, v_lines), (vn, vn_lines)):
        if (given < 0).any():                      # relative: from the latest line before
            given = np.where(given > 0, given, np.repeat(np.searchsorted(before, f_lines), sizes)
                             + given + 1)
            if (given < 1).any():
                return None                        # reaching before the first: said by line
        resolved.append(given - 1)
    return resolved[0], np.where(has_normal, resolved[1], -1), sizes


def _parse_by_line(path: Path, text: str, statements: _Statements) -> _Parsed:
    """The arrays, statement by statement: every malformed line is an error naming it."""
    positions: list[list[float]] = []
    colors: list[list[float] | None] = []
    vns: list[list[float]] = []
    corner_pos: list[int] = []
    corner_vn: list[int] = []
    face_sizes: list[int] = []
    face_lines: list[int] = []
    face_material: list[int] = []
    face_group: list[int] = []
    for number, words in _statements(text):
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
            face_material.append(statements.material)
            face_group.append(statements.group)
        else:
            statements.take(number, words)
    given = [c for c in colors if c is not None]
    every = bool(given) and len(given) == len(colors)
    return _Parsed(np.asarray(positions, dtype=np.float64).reshape(-1, 3),
                   np.asarray(given, dtype=np.float64) if every else None,
                   bool(given) and not every,
                   np.asarray(vns, dtype=np.float64).reshape(-1, 3),
                   np.asarray(corner_pos, dtype=np.int64), np.asarray(corner_vn, dtype=np.int64),
                   np.asarray(face_sizes, dtype=np.int64),
                   np.asarray(face_material, dtype=np.int64), np.asarray(face_group, dtype=np.int64),
                   face_lines.__getitem__)


def _finish(path: Path, parsed: _Parsed, statements: _Statements) -> MeshFile:
    """Index checks, the warnings, and the triangles assembled."""
    if not len(parsed.face_sizes):
        raise MeshFileError(f"{path}: no faces")
    ends = np.cumsum(parsed.face_sizes)
    for index, count, what in ((parsed.pos_index, len(parsed.positions), "vertex"),
                               (parsed.vn_index, len(parsed.vns), "normal")):
        bad = np.flatnonzero(index >= count)     # positive indices past the file's end
        if len(bad):
            line = parsed.line_of(int(np.searchsorted(ends, bad[0], side="right")))
            shown = f"vertex index {index[bad[0]] + 1} out of range" if what == "vertex" else \
                "normal index out of range"
            raise MeshFileError(f"{path}:{line}: {shown} 1..{count}")
    if parsed.some_colors:
        statements.unused.note("vertex colours (given on only some 'v' lines)", "1")
    rgba = None if parsed.colors is None else np.concatenate(
        [parsed.colors, np.ones((len(parsed.colors), 1))], axis=1)
    statements.unused.warn()
    faceted = not len(parsed.vns) and not (parsed.face_group > 0).any()
    return dataclasses.replace(_assemble(parsed.positions, parsed.vns, parsed.pos_index, parsed.vn_index,
                     parsed.face_sizes, parsed.face_material, parsed.face_group, rgba,
                     [statements.library[name] for name in statements.used_names]),
                               faceted=faceted)


def _fans(face_sizes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Corner indices (T, 3) of every polygon's fan ``(v0, vi, vi+1)`` and each triangle's
    polygon."""
    starts = np.concatenate([[0], np.cumsum(face_sizes)[:-1]])
    polygon = np.repeat(np.arange(len(face_sizes)), face_sizes - 2)
    step = np.arange(len(polygon)) - np.repeat(np.cumsum(face_sizes - 2) - (face_sizes - 2),
                                               face_sizes - 2)
    first = starts[polygon]
    return np.stack([first, first + step + 1, first + step + 2], axis=1), polygon


def _unique_rows(key: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``np.unique(key, axis=0, return_inverse=True)`` for rows of non-negative integers,
    through one integer per row where the columns' ranges fit in 63 bits (a 1-D sort, many
    times faster than sorting rows)."""
    spans = key.max(axis=0).astype(object) + 1 if len(key) else np.ones(key.shape[1], dtype=object)
    if (key < 0).any() or int(np.prod(spans)) >= 2**63:
        unique, inverse = np.unique(key, axis=0, return_inverse=True)
        return unique, inverse.ravel()
    combined = np.zeros(len(key), dtype=np.int64)
    for column, span in zip(key.T, spans):
        combined = combined * int(span) + column
    values, first, inverse = np.unique(combined, return_index=True, return_inverse=True)
    return key[first], inverse.ravel()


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
    material_ids = np.where(tri_material >= 0, tri_material + 1, 0) if materials else \
        np.zeros(count, dtype=np.int64)
    drawn: dict[str, Any] = {"material_ids": material_ids if materials else None,
                             "materials": [None, *materials] if materials else None}
    if (tri_vn == tri_pos).all() and (material_ids == material_ids[0]).all() \
            and np.bincount(tri_pos.ravel(), minlength=len(positions)).all():
        # every position used, always with the normal of its own index (as most exporters
        # write v//vn): the vertices are the file's, as the general merge below makes them
        return MeshFile(positions=positions, faces=tri_pos, normals=normalize(vns[:len(positions)]),
                        colors=colors, **drawn)

    smooth = tri_group > 0
    if (tri_vn < 0).all() and not smooth.any():    # all facets: a vertex per corner
        corner_positions, corner_faces, corner_normals, source = flat_normals(positions, tri_pos)
        return MeshFile(positions=corner_positions, faces=corner_faces, normals=corner_normals,
                        colors=None if colors is None else colors[source], **drawn)
    p = positions[tri_pos]
    facet = normalize(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]))
    # smoothing groups: the average over the group's triangles at each shared position
    group_key = np.stack([tri_pos[smooth].ravel(), np.repeat(tri_group[smooth], 3)], axis=1)
    smooth_normal = np.zeros((0, 3))
    group_vertex = np.zeros((0,), dtype=np.int64)
    if len(group_key):
        unique, group_vertex = _unique_rows(group_key)
        smooth_normal = vertex_normals(positions[unique[:, 0]], group_vertex.reshape(-1, 3))
    corner_group_vertex = np.full((count, 3), -1, dtype=np.int64)
    corner_group_vertex[smooth] = group_vertex.reshape(-1, 3)

    # the normal source of each corner: 0 given vn, 1 smoothing group vertex, 2 the facet
    kind = np.where(tri_vn >= 0, 0, np.where(smooth[:, None], 1, 2))
    value = np.where(kind == 0, tri_vn,
                     np.where(kind == 1, corner_group_vertex, np.arange(count)[:, None]))
    key = np.stack([tri_pos.ravel(), kind.ravel(), value.ravel(),
                    np.repeat(material_ids, 3)], axis=1)
    unique, inverse = _unique_rows(key)
    vertex_pos, vertex_kind, vertex_value = unique[:, 0], unique[:, 1], unique[:, 2]
    normals = np.zeros((len(unique), 3))
    for k, source in ((0, normalize(vns) if len(vns) else vns), (1, smooth_normal), (2, facet)):
        mask = vertex_kind == k
        normals[mask] = source[vertex_value[mask]]
    return MeshFile(positions=positions[vertex_pos], faces=inverse.reshape(-1, 3).astype(np.int64),
                    normals=normals, colors=None if colors is None else colors[vertex_pos], **drawn)
