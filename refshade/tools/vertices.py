"""A renderer's lit vertex colours judged apart from its rasterisation (``check --vertices``).

Gouraud shading lights the vertices, then interpolates (OpenGL 2.1, sections 2.14.1 and
3.5.1). A renderer's lighting can be checked before its rasteriser: the colour of every
vertex, front (and, under two-sided lighting, back), against refshade's, on the rules the
image verdict uses (the share of vertices within the tolerance, the bias bound), and when
it fails, the catalogue's lighting mistakes evaluated per vertex, the same recipes that make
the image diagnosis's variants (:func:`refshade.verify.catalogue.vertex_recipes`).

The vertices are the export's (``refshade export``: ``mesh.bin`` order); the file holds V x 2
x 3 values (front, back) or V x 3 (front only), as ``.npy``, raw little-endian float32
``.bin`` or CSV (one vertex per row).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._eye_space import tessellate
from .._paths import regular_file_error
from ..scene import Scene
from ..shading import distinct
from ..verify.catalogue import DESCRIPTIONS, vertex_recipes
from ..verify.diagnose import CAUSE_SHARE, NEAREST, PASSING_SHARE
from ..verify.judge import DEFAULT_SHARE, DEFAULT_TOLERANCE, judge_colours
from ..verify.verdict import Explanation
from .check import MAX_FLOAT_VALUE, CheckError
from .export import lit_vertices
from .words import NO_CAUSE, NOTHING_NEAR, explanation_json, failure_text, share_text, signed

MAX_VERTEX_FILE = 1 << 31


def used_vertices(scene: Scene) -> np.ndarray:
    """Indices of the vertices some triangle uses (only those are lit in a render)."""
    meshes = tessellate(scene)
    offsets = np.cumsum([0] + [len(m.positions) for m in meshes])
    faces = np.concatenate([m.faces + o for m, o in zip(meshes, offsets)]) if meshes else \
        np.zeros((0, 3), dtype=np.int64)
    used, _ = distinct(faces.ravel(), int(offsets[-1]))
    return used


CSV_BYTES_PER_VALUE = 64
"""A CSV's number and its separator take at most this many bytes (``repr`` of a float64 is
at most 24), and the file may add :data:`CSV_SLACK` of comments."""
CSV_SLACK = 1 << 20


def _npy_header(raw: bytes, path: Path) -> tuple[tuple[int, ...], np.dtype]:
    """The shape and dtype a ``.npy`` declares, read from its header alone."""
    import io

    stream = io.BytesIO(raw)
    try:
        version = np.lib.format.read_magic(stream)
        readers = {(1, 0): np.lib.format.read_array_header_1_0,
                   (2, 0): np.lib.format.read_array_header_2_0}
        if version not in readers:
            raise ValueError(f"format version {version[0]}.{version[1]}")
        shape, _, dtype = readers[version](stream)
    except (ValueError, OSError, SyntaxError) as exc:
        raise CheckError(f"--vertices: {path}: not a .npy file ({exc})") from None
    return tuple(shape), dtype


def read_vertices(path: Path, count: int) -> np.ndarray:
    """The file's colours as (count, 2, 3) (front only: the back set to NaN); CheckError, in
    one line naming the file, for anything else.

    The file's size is compared with what ``count`` vertices take before it is read (a
    ``.bin`` exactly 12 or 24 bytes a vertex, a CSV :data:`CSV_BYTES_PER_VALUE` a value),
    and a ``.npy``'s declared shape before its values are: nothing larger than the scene's
    colours is ever held."""
    from .._paths import InputRefused, read_bytes

    path = Path(path)
    suffix = path.suffix.lower()
    error = regular_file_error(path)
    if error:
        raise CheckError(f"--vertices: {path}: {error}")
    if suffix not in (".npy", ".bin", ".csv"):
        raise CheckError(f"--vertices: {path}: expected .npy, .bin (float32) or .csv, "
                         f"not {suffix or 'no extension'}")
    size, wanted = path.stat().st_size, (count * 6, count * 3)
    expected = (f"expected {count} x 2 x 3 (front, back) or {count} x 3 (front) values for the "
                f"scene's {count} vertices")
    if suffix == ".bin" and size not in (4 * wanted[0], 4 * wanted[1]):
        raise CheckError(f"--vertices: {path}: {size:,} bytes ({size / 4:g} float32 values); "
                         f"{expected}")
    bound = {".bin": 4 * wanted[0], ".csv": CSV_BYTES_PER_VALUE * wanted[0] + CSV_SLACK,
             ".npy": 8 * wanted[0] + 65536}[suffix]
    try:
        raw = read_bytes(path, min(bound, MAX_VERTEX_FILE), "vertex file for this scene")
    except InputRefused as exc:
        raise CheckError(f"--vertices: {path}: {exc}; {expected}") from None
    try:
        if suffix == ".npy":
            import io

            shape, dtype = _npy_header(raw, path)
            declared = int(np.prod(shape, dtype=object))
            if declared not in wanted:
                raise CheckError(f"--vertices: {path}: declares {declared} values {shape}; {expected}")
            if dtype.hasobject:
                raise CheckError(f"--vertices: {path}: holds {dtype}, not numbers")
            values = np.load(io.BytesIO(raw), allow_pickle=False)
        elif suffix == ".bin":
            values = np.frombuffer(raw, dtype="<f4")
        else:
            import io

            values = np.loadtxt(io.StringIO(raw.decode("utf-8", "replace")), delimiter=",",
                                ndmin=2, comments="#")
    except (ValueError, OSError, EOFError) as exc:
        if isinstance(exc, CheckError):
            raise
        raise CheckError(f"--vertices: {path}: cannot read ({exc})") from None
    values = np.asarray(values)
    if not np.issubdtype(values.dtype, np.number) or np.issubdtype(values.dtype, np.complexfloating):
        raise CheckError(f"--vertices: {path}: holds {values.dtype}, not numbers")
    flat = values.astype(np.float64).ravel()
    if flat.size == count * 6:
        colours = flat.reshape(count, 2, 3)
    elif flat.size == count * 3:
        colours = np.concatenate([flat.reshape(count, 1, 3), np.full((count, 1, 3), np.nan)], axis=1)
    else:
        raise CheckError(f"--vertices: {path}: {flat.size} values; the scene has {count} vertices: "
                         f"expected {count} x 2 x 3 (front, back) or {count} x 3 (front)")
    if not np.isfinite(colours[:, 0]).all() or np.isinf(colours).any():
        raise CheckError(f"--vertices: {path}: holds values that are not finite numbers")
    if colours.size and float(np.nanmax(np.abs(colours))) > MAX_FLOAT_VALUE:
        raise CheckError(f"--vertices: {path}: holds values beyond {MAX_FLOAT_VALUE:g} (lit "
                         "colours are clamped to [0, 1])")
    return colours


@dataclass
class VertexVerdict:
    """The verdict on a renderer's lit vertices (levels of 255, as the image's)."""

    passed: bool
    vertices: int                   # judged colours (front, and back under two-sided lighting)
    share_within: float
    max_levels: float
    worst: int                      # the vertex of the largest difference
    bias: tuple[float, float, float]
    tolerance: float
    share: float
    sides: tuple[str, ...]
    reasons: list[str] = field(default_factory=list)
    diagnosis: list[Explanation] = field(default_factory=list)
    diagnosed: bool = False

    @property
    def causes(self) -> list[Explanation]:
        return [e for e in self.diagnosis if e.cause]

    def report(self) -> str:
        lines = [f"vertices: {self.vertices} lit colours ({', '.join(self.sides)}), within "
                 f"{self.tolerance:g} levels {100 * self.share_within:.3f} % (needed "
                 f"{100 * self.share:.1f} %), max {self.max_levels:.3g} levels at vertex "
                 f"{self.worst}, bias {' '.join(signed(b) for b in self.bias)} levels (R G B)"]
        lines += [f"fails: {r}" for r in self.reasons]
        if not self.passed and self.diagnosed:
            if self.causes:
                lines += [f"cause ({e.kind}): {e.id} explains {share_text(e)} % "
                          f"({e.description})" for e in self.causes]
            else:
                lines.append(NO_CAUSE + ("" if self.diagnosis else f"; {NOTHING_NEAR}"))
                lines += [f"nearest ({e.kind}): {e.id} explains {share_text(e)} % "
                          f"({e.description})" for e in self.diagnosis]
        lines.append("PASS" if self.passed else "FAIL")
        return "\n".join(lines)

    def as_json(self) -> dict[str, Any]:
        return {"written_by": "refshade", "kind": "vertices", "passed": self.passed,
                "vertices": self.vertices, "sides": list(self.sides),
                "share_within": round(self.share_within, 6), "max_levels": round(self.max_levels, 4),
                "worst_vertex": self.worst, "bias": [round(b, 4) for b in self.bias],
                "tolerance": self.tolerance, "share": self.share, "reasons": self.reasons,
                "diagnosis": [explanation_json(e) for e in self.diagnosis],
                "explained_by": [e.id for e in self.causes]}


def check_vertices(scene: Scene, path: Path, tolerance: float = DEFAULT_TOLERANCE,
                   share: float = DEFAULT_SHARE, *, diagnose: bool = True) -> VertexVerdict:
    """Judge the lit vertex colours in ``path`` against refshade's (:func:`lit_vertices`).

    Judged: every vertex a triangle uses, front colour, and back colour under two-sided
    lighting (one-sided lighting draws back faces with the front colour, 2.14.1). A mistake
    is a cause when refshade's colours with it pass against the file's and it removes
    :data:`~refshade.verify.diagnose.PASSING_SHARE` of the squared difference, or when it
    removes :data:`~refshade.verify.diagnose.CAUSE_SHARE`, as for images."""
    ours_all = lit_vertices(scene)
    theirs_all = read_vertices(path, len(ours_all))
    used = used_vertices(scene)
    sides = (0, 1) if scene.light_model.two_side else (0,)
    if scene.light_model.two_side and np.isnan(theirs_all[used, 1]).any():
        raise CheckError(f"--vertices: {path}: the scene lights both sides; give V x 2 x 3 "
                         "values (front, back)")

    def picked(colours: np.ndarray) -> np.ndarray:
        return np.concatenate([colours[used, s] for s in sides]) if len(used) else np.zeros((0, 3))

    ours, theirs = picked(ours_all), picked(theirs_all)
    within, worst_levels, worst, bias, failures = judge_colours(ours, theirs, tolerance, share)
    reasons = [failure_text(f) for f in failures]
    # the worst row of the front-then-back list, as a vertex index
    worst_vertex = int(used[worst % len(used)]) if len(used) else 0
    verdict = VertexVerdict(not reasons, len(ours), within, worst_levels, worst_vertex,
                            (float(bias[0]), float(bias[1]), float(bias[2])), tolerance, share,
                            tuple(("front", "back")[s] for s in sides), reasons)
    if diagnose and reasons:
        total = float(np.sum((theirs - ours) ** 2))
        found = []
        for mistake, recipe in vertex_recipes(scene).items():
            variant = picked(lit_vertices(scene, recipe.change, recipe.flaws))
            explained = 1.0 - float(np.sum((theirs - variant) ** 2)) / total if total else 0.0
            passes = not judge_colours(variant, theirs, tolerance, share)[4]
            cause = explained >= CAUSE_SHARE or (passes and explained >= PASSING_SHARE)
            found.append(Explanation(mistake, explained, DESCRIPTIONS[mistake], cause))
        found.sort(key=lambda e: (not e.cause, -e.explained))
        causes = [e for e in found if e.cause]
        verdict.diagnosis = causes or [e for e in found if e.explained > 0][:NEAREST]
        verdict.diagnosed = True
    return verdict
