"""refshade in your own test suite: a helper, a pytest fixture and a marker, stored references.

    from refshade.testing import assert_matches_reference

    def test_my_shader():
        assert_matches_reference("scenes/die.toml", my_renderer.render("scenes/die.toml"))

With the pytest plugin (registered through the ``pytest11`` entry point, so it is active
wherever refshade is installed) the same check reads::

    @pytest.mark.refshade("scenes/die.toml", encoding="srgb")
    def test_my_shader():
        return my_renderer.render("scenes/die.toml")      # an array or an image path

    def test_two_views(refshade_check):
        refshade_check("scenes/die.toml", my_renderer.render("scenes/die.toml"))

A marker's or the fixture's scene path is relative to the test file (a path that exists
only relative to the working directory is still found there, as before).

Options, as pytest-mpl's: ``--refshade-generate DIR`` stores refshade's render of every
checked scene in DIR and checks nothing: one 16-bit PNG per scene (linear colour, the
coverage as alpha, the scene's digest in a text chunk), named after the scene and its
digest, shared by every test of the same scene; ``--refshade-reference DIR`` compares
against those stored renders instead of rendering (a CI that need not render, or that
pins the references; a reference stored for another version of the scene is refused as
stale); ``--refshade-hash-library FILE`` compares the SHA-256 of each check's 8-bit image
with FILE's (as pytest-mpl's ``--mpl-hash-library``): a match passes without rendering, a
mismatch fails (with refshade's verdict beside it); ``--refshade-generate-hash-library
FILE`` checks as usual and writes the hash of every image that passes into FILE; ``--refshade-results
DIR`` keeps a folder per check (reference, actual, difference sheet and map,
``verdict.json``) and writes ``DIR/index.html``, the session's summary with the failures
first. Without it, a failing check's folder goes to a temporary folder that the failure
message names.
"""

from __future__ import annotations

import collections
import hashlib
import json
import os
import tempfile
from dataclasses import dataclass, field, fields, is_dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._pipeline import Rendered, render_detailed, with_overrides
from ..scene import Scene
from ..scenefile import load_scene
from .check import CheckError, Verdict, check_image, write_results
from .options import OPTION_NAMES, overridden, read_options
from .outputs import OutputError, OutputFolder, add_file, building, safe_name
from .words import DIAGNOSIS_SKIPPED, NO_CAUSE, region_text

__all__ = ["assert_matches_reference", "result_folder", "scene_digest", "store_reference",
           "stored_reference", "reference_name", "image_hash", "write_summary"]

OPTIONS = OPTION_NAMES
"""The keywords of the marker and the fixture: every option of ``refshade check``."""
REFERENCE_DIGEST = "refshade-scene-digest"
"""The text chunk of a stored reference that holds its scene's digest (:func:`scene_digest`)."""


def result_folder(result_dir: str | Path, scene: Scene) -> Path:
    """``result_dir/<test node id>``, or ``result_dir/<scene name>`` outside a pytest test.

    The node id (``PYTEST_CURRENT_TEST`` less its phase) keeps two tests of one scene,
    and the parametrised cases of one test, apart.
    """
    current = os.environ.get("PYTEST_CURRENT_TEST", "").rsplit(" (", 1)[0]
    return Path(result_dir) / safe_name(current or scene.name or Path(scene.source).stem or "scene")


def _failure(verdict: Verdict, folder: Path | None, scene: str = "") -> str:
    """A few lines: the verdict, the largest difference, the explanation, the three paths."""
    lines = [f"refshade: the image does not match the reference{f' of {scene}' if scene else ''}",
             f"  {100 * verdict.share_within:.3f} % within {verdict.tolerance:g} levels away from "
             f"edges (needed {100 * verdict.share:g} %); largest difference {verdict.max_text} "
             f"levels" + (f", largest failing region {region_text(verdict.regions[0])}"
                          if verdict.regions else "")]
    lines += [f"  {reason}" for reason in verdict.reasons[1:] if reason.startswith("the object")]
    if verdict.causes:
        cause = verdict.causes[0]
        lines.append(f"  caused by {cause.id} ({100 * cause.explained:.0f} %): {cause.description}")
    elif not verdict.diagnosed:
        lines.append(f"  {DIAGNOSIS_SKIPPED}")
    elif verdict.object_failed:
        nearest = f" (nearest: {verdict.diagnosis[0].id})" if verdict.diagnosis else ""
        lines.append(f"  {NO_CAUSE}{nearest}")
    else:
        lines.append(f"  {verdict.reasons[0]}")
    if folder is not None:
        lines += [f"  reference:  {folder / 'reference.png'}", f"  image:      {folder / 'actual.png'}",
                  f"  difference: {folder / 'difference.png'}"]
    return "\n".join(lines)


def assert_matches_reference(scene: Scene | str | Path, image: Any, *,
                             result_dir: str | Path = "refshade-results",
                             **options: Any) -> Verdict:
    """Raise AssertionError unless ``image`` matches refshade's render of ``scene``.

    Parameters
    ----------
    scene : a Scene or the path of a scene file
    image : the other rendering: an image path (PNG, EXR, .npy) or an (H, W, 3) array
    result_dir : where a failure's folder goes (one per test, named after its node id)
    options : every option of ``refshade check`` (:data:`refshade.tools.options.OPTION_NAMES`:
        tolerance, share, encoding, size, ignore_background, strict, alpha, and the render
        overrides method, specular, flat, supersample); an unknown one is a SceneError
        naming it and the nearest valid one

    Returns the verdict when the image passes.
    """
    options, render = read_options(options, "assert_matches_reference")
    if not isinstance(scene, Scene):
        scene = load_scene(scene)
    scene = overridden(scene, render, {k: ("assert_matches_reference", k) for k in render})
    verdict = check_image(scene, image, **options)
    if verdict.passed:
        return verdict
    Path(result_dir).mkdir(parents=True, exist_ok=True)
    folder = write_results(verdict, result_folder(result_dir, scene), "pytest")
    raise AssertionError(_failure(verdict, folder, scene.source))


# -- stored references -------------------------------------------------------------------

def scene_digest(scene: Scene) -> str:
    """SHA-256 of everything a render depends on (not the file's name or location; a mesh
    file by its bytes): a stored reference knows whether its scene has changed."""
    def walk(value: Any) -> Any:
        if is_dataclass(value) and not isinstance(value, type):
            return {f.name: walk(getattr(value, f.name)) for f in fields(value)
                    if f.name not in ("source", "name")}
        if isinstance(value, dict):       # "_root": where the scene lies, not what it draws
            return {str(k): walk(v) for k, v in sorted(value.items()) if not str(k).startswith("_")}
        if isinstance(value, (list, tuple)):
            return [walk(v) for v in value]
        if isinstance(value, np.ndarray):
            return [value.dtype.str, list(value.shape), hashlib.sha256(value.tobytes()).hexdigest()]
        if isinstance(value, Path):       # a mesh file and every file it names (MTL, buffers)
            from ..meshfiles import file_dependencies

            return [hashlib.sha256(p.read_bytes()).hexdigest()
                    for p in (value, *file_dependencies(value))]
        return value

    return hashlib.sha256(json.dumps(walk(scene), sort_keys=True, default=repr).encode()).hexdigest()


def reference_name(scene: Scene) -> str:
    """The stored reference's file name: the scene's name and the first 16 hex digits of its
    digest. Tests of the same scene share it; a changed scene gets another."""
    stem = safe_name(scene.name or Path(scene.source).stem or "scene", 80)
    return f"{stem}-{scene_digest(scene)[:16]}.png"


def store_reference(scene: Scene, path: Path) -> Path:
    """refshade's render of ``scene`` as a 16-bit RGBA PNG (reviewable in a pull request):
    linear colour, the coverage as alpha, the scene's digest in a text chunk."""
    from ..image import _save_png16

    rendered = render_detailed(scene, margins=False)
    rgba = np.dstack([np.clip(rendered.image, 0.0, 1.0), np.clip(rendered.coverage, 0.0, 1.0)])
    return _save_png16(np.rint(rgba * 65535.0).astype(np.uint16), path,
                       {REFERENCE_DIGEST: scene_digest(scene)})


def _stale(path: Path) -> str:
    return (f"{path}: stored for another version of the scene (it changed since); regenerate "
            f"with --refshade-generate {path.parent}")


def stored_reference(scene: Scene, path: Path) -> Rendered:
    """The render stored by :func:`store_reference` (a ``.npz`` of refshade 0.1 is read
    too); CheckError when missing or stale (made from another version of the scene)."""
    if not path.is_file():
        prefix = path.stem[:-17]                  # less "-" and the 16 digits of the digest
        others = sorted(path.parent.glob(f"{prefix}-*.png")) if path.suffix == ".png" \
            and path.parent.is_dir() else []
        if others:
            raise CheckError(_stale(others[0]))
        raise CheckError(f"no stored reference {path}; make it with --refshade-generate "
                         f"{path.parent}")
    width, height = scene.image.width, scene.image.height
    if path.suffix == ".npz":
        import zipfile

        # what the archive inflates to, from its directory, before anything is inflated
        try:
            with zipfile.ZipFile(path) as archive:
                inflated = sum(info.file_size for info in archive.infolist())
        except (zipfile.BadZipFile, OSError) as exc:
            raise CheckError(f"{path}: not a stored reference ({type(exc).__name__})") from None
        if inflated > 32 * width * height + 65536:       # image (24 B) + coverage (8 B) a pixel
            raise CheckError(f"{path}: inflates to {inflated:,} bytes, more than a "
                             f"{width}x{height} reference holds")
        with np.load(path, allow_pickle=False) as data:
            if str(data["digest"]) != scene_digest(scene):
                raise CheckError(_stale(path))
            image, coverage = data["image"], data["coverage"]
        return Rendered(image, coverage, np.full(coverage.shape, np.inf))
    from ..image import declared_size, read_png16_texts

    try:
        declared = declared_size(path, ".png")
    except ValueError as exc:
        raise CheckError(f"{path}: not a stored reference ({exc})") from None
    if declared is not None and declared != (width, height):
        raise CheckError(f"{path}: a stored reference of {declared[0]}x{declared[1]} pixels, the "
                         f"scene is {width}x{height}; regenerate it with --refshade-generate "
                         f"{path.parent}")
    try:
        pixels, texts = read_png16_texts(path)
    except Exception as exc:  # noqa: BLE001 - pypng raises several types for a broken file
        why = str(exc) if isinstance(exc, ValueError) and str(exc) else type(exc).__name__
        raise CheckError(f"{path}: not a stored reference ({' '.join(why.split())})") from None
    if texts.get(REFERENCE_DIGEST) != scene_digest(scene) or pixels.shape[2] != 4:
        raise CheckError(_stale(path))
    values = pixels.astype(np.float64) / 65535.0
    coverage = values[..., 3]
    return Rendered(values[..., :3], coverage, np.full(coverage.shape, np.inf))


def image_hash(image: Any) -> str:
    """SHA-256 of the image's 8-bit levels and shape, as ``--refshade-hash-library`` keeps it."""
    from ..image import to_8bit
    from .check import read_other_image

    levels = to_8bit(read_other_image(image).values)
    return hashlib.sha256(f"{levels.shape}".encode() + levels.tobytes()).hexdigest()


def _sized(scene: Scene, image: Any, options: dict[str, Any]) -> tuple[Scene, dict[str, Any]]:
    """The scene at the size ``options["size"]`` asks for (WxH, or ``"image"``: the image's)."""
    size = options.get("size")
    if size is None:
        return scene, options
    from .check import read_other_image

    width, height = read_other_image(image).size if size == "image" else size
    return (with_overrides(scene, width=width, height=height),
            {k: v for k, v in options.items() if k != "size"})


# -- the pytest plugin's session ---------------------------------------------------------

@dataclass
class Record:
    """One check, for the summary page."""

    test: str
    scene: str
    folder: str                   # relative to the results folder ("" when none was kept)
    verdict: Verdict | None
    error: str = ""
    index: int = 1                # the check's number within its test
    hashed: bool = False          # passed on its hash (--refshade-hash-library), not rendered

    @property
    def passed(self) -> bool:
        return self.hashed or (self.verdict is not None and self.verdict.passed and not self.error)

    @property
    def label(self) -> str:
        return f"{self.test} [{self.index}]"


def _number(value: float, digits: int = 2) -> str:
    """``value`` rounded, never ``-0.00``."""
    return f"{round(value, digits) + 0.0:.{digits}f}"


def write_summary(results: Path, records: list[Record], tool: str) -> Path:
    """``results/index.html``: every check (a test's or a manifest's case), failures first,
    each labelled and with thumbnails of refshade's image, the image checked and the
    difference map (needs jinja2, the reports extra)."""
    import jinja2

    env = jinja2.Environment(loader=jinja2.PackageLoader("refshade.tools", "templates"),
                             autoescape=jinja2.select_autoescape(["html"]))
    ordered = sorted(records, key=lambda r: (r.passed, r.test, r.index))
    checks_of = collections.Counter(r.test for r in records)
    rows = []
    for r in ordered:
        v = r.verdict
        numbers = "" if v is None else (
            f"{_number(100 * v.share_within, 3)} % within {v.tolerance:g} levels (bound "
            f"\u2265 {100 * v.share:g} %); max {v.max_text} levels; bias "
            f"{' '.join(_number(b) for b in v.bias)} (bound \u00b10.75)")
        explanation = ""
        if v is not None and not v.passed:
            explanation = (f"caused by {v.causes[0].id}: {v.causes[0].description}" if v.causes
                           else f"unexplained ({NO_CAUSE})" if v.diagnosed
                           and v.object_failed else "")
        reasons = [r.error] if r.error else []
        reasons += v.reasons if v is not None else (["passed on its hash"] if r.hashed else [])
        rows.append({"label": r.label if checks_of[r.test] > 1 else r.test, "scene": r.scene,
                     "folder": r.folder, "passed": r.passed,
                     "numbers": numbers, "explanation": explanation, "reasons": reasons})
    failed = sum(not r.passed for r in records)
    with building(results, tool) as tmp:
        (tmp / "index.html").write_text(env.get_template("pytest-summary.html").render(
            rows=rows, failed=failed, total=len(records)))
    return results / "index.html"


def in_pytest_terms(text: str) -> str:
    """A message of the command line's said as the marker and pytest's options say it."""
    return (text.replace("with --size image", 'with size="image" (the marker\'s or the '
                                             "fixture's option)")
            .replace("or add --force to write beside them", "or give another folder"))


@dataclass
class Session:
    """What the options asked for, and what the session's checks did."""

    generate: Path | None = None
    reference: Path | None = None
    results: Path | None = None
    hash_library: Path | None = None
    generate_hash_library: Path | None = None
    records: list[Record] = field(default_factory=list)
    generated: list[Path] = field(default_factory=list)
    names: dict[str, int] = field(default_factory=dict)
    hashes: dict[str, str] = field(default_factory=dict)
    failures_folder: Path | None = None
    _library: dict[str, str] | None = None

    def __post_init__(self) -> None:
        for folder in (self.generate, self.results):
            if folder is not None:
                OutputFolder(folder).check()              # refuse a folder of the user's first
                folder.mkdir(parents=True, exist_ok=True)
        given = [name for name, value in (("--refshade-generate", self.generate),
                                          ("--refshade-reference", self.reference),
                                          ("--refshade-hash-library", self.hash_library),
                                          ("--refshade-generate-hash-library",
                                           self.generate_hash_library)) if value is not None]
        if len(given) > 1 and not (set(given) == {"--refshade-reference",
                                                   "--refshade-generate-hash-library"}):
            raise OutputError(f"{' and '.join(given)}: give one of them")
        if self.generate_hash_library is not None:
            from .outputs import check_report_file

            check_report_file(self.generate_hash_library, "--refshade-generate-hash-library")
        if self.hash_library is not None:
            self._library = _read_library(self.hash_library)

    def name(self, test: str) -> tuple[str, int]:
        """A folder name for the test's check and the check's number in the test: a second
        check in one test gets ``-2``."""
        base = safe_name(test.replace("::", "-"))
        self.names[base] = self.names.get(base, 0) + 1
        index = self.names[base]
        return (base if index == 1 else f"{base}-{index}"), index

    def check(self, test: str, scene: Any, image: Any, **options: Any) -> Verdict | None:
        """Check (or store) one image; AssertionError, in a few lines, when it fails."""
        __tracebackhide__ = True
        options, render = read_options(options, test)
        if not isinstance(scene, Scene):
            scene = load_scene(scene)
        scene = overridden(scene, render, {k: (test, k) for k in render})
        name, index = self.name(test)
        key = test if index == 1 else f"{test}#{index}"
        scene, options = _sized(scene, image, options)
        if self.generate is not None:
            stored = reference_name(scene)
            if not any(p.name == stored for p in self.generated):
                self.generated.append(add_file(self.generate, stored,
                                               lambda staged: store_reference(scene, staged),
                                               "pytest-generate"))
            return None
        hashing = self._library is not None or self.generate_hash_library is not None
        digest = image_hash(image) if hashing else ""
        if self._library is not None and self._library.get(key) == digest:
            self.records.append(Record(test, scene.source, "", None, "", index, hashed=True))
            return None
        reference = None
        if self.reference is not None:
            reference = stored_reference(scene, self._reference_path(scene, name))
        verdict = check_image(scene, image, reference=reference, **options)
        if self.generate_hash_library is not None and verdict.passed:
            self.hashes[key] = digest                   # only images refshade accepts
        folder = None
        if self.results is not None:
            folder = write_results(verdict, self.results / name, "pytest")
        elif not verdict.passed or self._library is not None:
            if self.failures_folder is None:
                self.failures_folder = Path(tempfile.mkdtemp(prefix="refshade-results-"))
            folder = write_results(verdict, self.failures_folder / name, "pytest")
        mismatch = ""
        if self._library is not None:
            expected = self._library.get(key)
            mismatch = (f"refshade: the image's hash {digest[:16]} differs from "
                        f"{self.hash_library}'s {expected[:16]} for {key}" if expected else
                        f"refshade: {self.hash_library} has no hash for {key}; add it with "
                        f"--refshade-generate-hash-library {self.hash_library}")
            mismatch += f" (against refshade's render: {'PASS' if verdict.passed else 'FAIL'})"
        record = Record(test, scene.source, name if folder and self.results else "", verdict,
                        mismatch, index)
        self.records.append(record)
        if mismatch:
            raise AssertionError(mismatch + ("" if verdict.passed else "\n" + _failure(
                verdict, folder, scene.source)))
        if not verdict.passed:
            raise AssertionError(_failure(verdict, folder, scene.source))
        return verdict

    def _reference_path(self, scene: Scene, name: str) -> Path:
        """The stored reference: the scene's PNG, or a test's ``.npz`` of refshade 0.1."""
        assert self.reference is not None
        png = self.reference / reference_name(scene)
        legacy = self.reference / f"{name}.npz"
        return legacy if not png.is_file() and legacy.is_file() else png

    def write_hash_library(self) -> Path | None:
        """The hashes of the session's images as JSON (``--refshade-generate-hash-library``)."""
        if self.generate_hash_library is None:
            return None
        from .outputs import json_text, write_text_file

        return write_text_file(self.generate_hash_library, json_text(
            {"written_by": "refshade", "hashes": dict(sorted(self.hashes.items()))}),
            "--refshade-generate-hash-library")

    def write_summary(self) -> Path | None:
        """``index.html`` in the results folder (:func:`write_summary`)."""
        if self.results is None or not self.records:
            return None
        return write_summary(self.results, self.records, "pytest")


MAX_HASH_LIBRARY_BYTES = 64 << 20
"""A hash library holds a line per check: 64 MiB is about 600,000 checks."""
MAX_HASH_LIBRARY_DEPTH = 32
"""Brackets deeper than this are no hash library (refshade's layout is 2 deep)."""


def _nesting(raw: bytes) -> int:
    """The deepest nesting of ``[`` and ``{`` outside JSON strings, counted without parsing
    (the strings dropped by one regular expression, the brackets summed by NumPy)."""
    import re

    import numpy as np

    bare = np.frombuffer(re.sub(rb'"(?:[^"\\]|\\.)*"', b"", raw), dtype=np.uint8)
    step = (np.isin(bare, (0x5B, 0x7B)).astype(np.int64)
            - np.isin(bare, (0x5D, 0x7D)).astype(np.int64))
    return int(np.cumsum(step).max()) if len(step) else 0


def _read_library(path: Path) -> dict[str, str]:
    """A hash library: ``{"hashes": {test: sha256}}`` (refshade's) or a flat ``{test: sha256}``
    (pytest-mpl's layout); OutputError naming the file otherwise."""
    from .._paths import InputRefused, read_bytes

    try:
        # a regular file of a bounded size (a FIFO would hang the session, /dev/zero fill
        # the memory), then JSON of a bounded depth (a deep nesting overflows the parser)
        raw = read_bytes(Path(path), MAX_HASH_LIBRARY_BYTES, "hash library")
        if _nesting(raw) > MAX_HASH_LIBRARY_DEPTH:
            raise ValueError(f"nested deeper than {MAX_HASH_LIBRARY_DEPTH} levels")
        data = json.loads(raw.decode("utf-8"))
    except (InputRefused, ValueError, RecursionError) as exc:
        raise OutputError(f"--refshade-hash-library: {path}: cannot read ({exc})") from None
    hashes = data.get("hashes", data) if isinstance(data, dict) else None
    if not isinstance(hashes, dict) or not all(isinstance(k, str) and isinstance(v, str)
                                               for k, v in hashes.items() if k != "written_by"):
        raise OutputError(f"--refshade-hash-library: {path}: expected {{\"hashes\": {{test: sha256}}}}")
    return {k: v for k, v in hashes.items() if k != "written_by"}
