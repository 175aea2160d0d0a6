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

Options, as pytest-mpl's: ``--refshade-generate DIR`` stores refshade's render of every
checked scene in DIR (one ``.npz`` per check, named after the test) and checks nothing;
``--refshade-reference DIR`` compares against those stored renders instead of rendering
(a CI that need not render, or that pins the references); ``--refshade-results DIR``
keeps a folder per check (reference, actual, signed difference, ``verdict.json``) and
writes ``DIR/index.html``, the session's summary with the failures first. Without it, a
failing check's folder goes to a temporary folder that the failure message names.
"""

from __future__ import annotations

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
from .check import DEFAULT_SHARE, DEFAULT_TOLERANCE, CheckError, Verdict, check_image, write_results
from .outputs import OutputError, OutputFolder, add_file, building, safe_name

__all__ = ["assert_matches_reference", "result_folder", "scene_digest", "store_reference",
           "stored_reference"]

OPTIONS = ("tolerance", "share", "encoding", "size", "ignore_background", "strict")


def result_folder(result_dir: str | Path, scene: Scene) -> Path:
    """``result_dir/<test node id>``, or ``result_dir/<scene name>`` outside a pytest test.

    The node id (``PYTEST_CURRENT_TEST`` less its phase) keeps two tests of one scene,
    and the parametrised cases of one test, apart.
    """
    current = os.environ.get("PYTEST_CURRENT_TEST", "").rsplit(" (", 1)[0]
    return Path(result_dir) / safe_name(current or scene.name or Path(scene.source).stem or "scene")


def _failure(verdict: Verdict, folder: Path | None) -> str:
    where = f"; see {folder} (reference.png, actual.png, difference.png, verdict.json)" if folder else ""
    explanation = (f"; caused by {verdict.causes[0].id}: {verdict.causes[0].description}"
                   if verdict.causes else "")
    return (f"image does not match the refshade reference: {verdict.report().splitlines()[0]}; "
            f"{'; '.join(verdict.reasons)}{explanation}{where}")


def assert_matches_reference(scene: Scene | str | Path, image: Any, *,
                             tolerance: float = DEFAULT_TOLERANCE, share: float = DEFAULT_SHARE,
                             encoding: str = "linear", size: Any = None,
                             result_dir: str | Path = "refshade-results") -> Verdict:
    """Raise AssertionError unless ``image`` matches refshade's render of ``scene``.

    Parameters
    ----------
    scene : a Scene or the path of a scene file
    image : the other rendering: an image path (PNG, EXR, .npy) or an (H, W, 3) array
    tolerance, share, encoding, size : as ``refshade check`` (docs/check.md)
    result_dir : where a failure's folder goes (one per test, named after its node id)

    Returns the verdict when the image passes.
    """
    if not isinstance(scene, Scene):
        scene = load_scene(scene)
    verdict = check_image(scene, image, tolerance, share, encoding=encoding, size=size)
    if verdict.passed:
        return verdict
    Path(result_dir).mkdir(parents=True, exist_ok=True)
    folder = write_results(verdict, result_folder(result_dir, scene), "pytest")
    raise AssertionError(_failure(verdict, folder))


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


def store_reference(scene: Scene, path: Path) -> Path:
    """refshade's render of ``scene`` (float64 image, coverage) and its digest, as ``.npz``."""
    from .. import __version__
    from .._files import atomic_save

    rendered = render_detailed(scene, margins=False)
    return atomic_save(path, lambda f: np.savez_compressed(
        f, image=rendered.image, coverage=rendered.coverage, digest=np.array(scene_digest(scene)),
        version=np.array(__version__)))


def stored_reference(scene: Scene, path: Path) -> Rendered:
    """The render stored by :func:`store_reference`; CheckError when missing or stale."""
    if not path.is_file():
        raise CheckError(f"no stored reference {path}; make it with --refshade-generate "
                         f"{path.parent}")
    with np.load(path, allow_pickle=False) as data:
        if str(data["digest"]) != scene_digest(scene):
            raise CheckError(f"{path}: stored for another version of the scene (it changed since); "
                             f"regenerate with --refshade-generate {path.parent}")
        image, coverage = data["image"], data["coverage"]
    return Rendered(image, coverage, np.full(coverage.shape, np.inf))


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
    """One check of the session, for the summary page."""

    test: str
    scene: str
    folder: str                   # relative to the results folder ("" when none was kept)
    verdict: Verdict | None
    error: str = ""

    @property
    def passed(self) -> bool:
        return self.verdict is not None and self.verdict.passed


@dataclass
class Session:
    """What the options asked for, and what the session's checks did."""

    generate: Path | None = None
    reference: Path | None = None
    results: Path | None = None
    records: list[Record] = field(default_factory=list)
    generated: list[Path] = field(default_factory=list)
    names: dict[str, int] = field(default_factory=dict)
    failures_folder: Path | None = None

    def __post_init__(self) -> None:
        for folder in (self.generate, self.results):
            if folder is not None:
                OutputFolder(folder).check()              # refuse a folder of the user's first
                folder.mkdir(parents=True, exist_ok=True)
        if self.generate and self.reference:
            raise OutputError("--refshade-generate and --refshade-reference: give one of them")

    def name(self, test: str) -> str:
        """A file name for the test's check; a second check in one test gets ``-2``."""
        base = safe_name(test.replace("::", "-"))
        self.names[base] = self.names.get(base, 0) + 1
        return base if self.names[base] == 1 else f"{base}-{self.names[base]}"

    def check(self, test: str, scene: Any, image: Any, **options: Any) -> Verdict | None:
        """Check (or in generate mode store) one image; AssertionError when it fails."""
        unknown = sorted(set(options) - set(OPTIONS))
        if unknown:
            raise TypeError(f"unknown refshade check option {unknown[0]!r} (known: {', '.join(OPTIONS)})")
        if not isinstance(scene, Scene):
            scene = load_scene(scene)
        name = self.name(test)
        scene, options = _sized(scene, image, options)
        if self.generate is not None:
            self.generated.append(add_file(self.generate, f"{name}.npz",
                                           lambda staged: store_reference(scene, staged),
                                           "pytest-generate"))
            return None
        reference = None
        if self.reference is not None:
            reference = stored_reference(scene, self.reference / f"{name}.npz")
        verdict = check_image(scene, image, reference=reference, **options)
        folder = None
        if self.results is not None:
            folder = write_results(verdict, self.results / name, "pytest")
        elif not verdict.passed:
            if self.failures_folder is None:
                self.failures_folder = Path(tempfile.mkdtemp(prefix="refshade-results-"))
            folder = write_results(verdict, self.failures_folder / name, "pytest")
        self.records.append(Record(test, scene.source, name if folder else "", verdict))
        if not verdict.passed:
            raise AssertionError(_failure(verdict, folder))
        return verdict

    def write_summary(self) -> Path | None:
        """``index.html`` in the results folder: every check, failures first, thumbnails
        linking to the full images (needs jinja2, the reports extra)."""
        if self.results is None or not self.records:
            return None
        import jinja2

        env = jinja2.Environment(loader=jinja2.PackageLoader("refshade.tools", "templates"),
                                 autoescape=jinja2.select_autoescape(["html"]))
        ordered = sorted(self.records, key=lambda r: (r.passed, r.test))
        rows = [{"test": r.test, "scene": r.scene, "folder": r.folder, "passed": r.passed,
                 "verdict": r.verdict,
                 "explanation": (f"{r.verdict.causes[0].id}: {r.verdict.causes[0].description}"
                                 if r.verdict and r.verdict.causes else ""),
                 "reasons": r.verdict.reasons if r.verdict else [r.error]} for r in ordered]
        failed = sum(not r.passed for r in self.records)
        with building(self.results, "pytest") as tmp:
            (tmp / "index.html").write_text(env.get_template("pytest-summary.html").render(
                rows=rows, failed=failed, total=len(self.records)))
        return self.results / "index.html"
