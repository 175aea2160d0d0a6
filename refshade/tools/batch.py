"""``refshade check --manifest CASES.toml``: many images checked in one run.

The manifest is TOML: optional defaults at the top, then one ``[[case]]`` table per
image::

    tolerance = 2                 # defaults for every case (each optional)
    encoding = "srgb"

    [[case]]
    scene = "scenes/die.toml"     # paths relative to the manifest's folder
    image = "out/die.png"
    name = "die"                  # optional: the image's file stem
    tolerance = 3                 # optional: share, encoding, size, ignore_background, strict too
    method = "gouraud"            # optional render overrides: method, specular, flat, supersample

A case's own key wins over the manifest's default, which wins over the command line's
flag. The whole manifest (every key, every scene, every image's existence) is checked
before the first image is compared: bad input ends in one line naming the manifest and
the key (``cases.toml: case[3].image: no such file``) and exit status 2. Results go to
standard output (a line per case and a total), to JUnit XML (as pytest writes it, for
CI dashboards) and to JSON.
"""

from __future__ import annotations

import datetime
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .._checks import SceneError, text, type_name
from .._warnings import printable
from ..scene import Scene
from ..scenefile import load_scene, read_toml
from .check import CheckError, Verdict, check_image
from .execution import Execution, Files
from .options import OPTION_NAMES, RENDER_OVERRIDES, did_you_mean, overridden, read_options
from .outputs import XML_MARK, json_text, publish_files
from .words import NO_CAUSE, share_text

CASE_KEYS = {"scene", "image", "name", *OPTION_NAMES}


@dataclass
class Case:
    name: str
    scene: Scene
    image: Path
    options: dict[str, Any]
    key: str                                      # "case[3]", for messages
    verdict: Verdict | None = None
    error: str = ""                               # a case whose image turned out unreadable
    seconds: float = 0.0

    @property
    def status(self) -> str:
        return "ERROR" if self.error else "PASS" if self.verdict and self.verdict.passed else "FAIL"


@dataclass
class Batch:
    manifest: Path
    cases: list[Case] = field(default_factory=list)
    seconds: float = 0.0

    def count(self, status: str) -> int:
        return sum(case.status == status for case in self.cases)

    def total(self) -> str:
        return (f"{len(self.cases)} cases: {self.count('PASS')} passed, {self.count('FAIL')} failed"
                + (f", {self.count('ERROR')} unreadable" if self.count("ERROR") else "")
                + f" ({self.seconds:.1f} s)")


def read_manifest(path: Path, defaults: dict[str, Any], *,
                  allow_outside_paths: bool = False) -> Batch:
    """Every case of the manifest, checked (see the module docstring); SceneError names the key."""
    source = str(path)
    data = read_toml(path)
    top = {k: v for k, v in data.items() if k != "case"}
    given, render = read_options(top, source, noun="key", also=("case",))
    shared = dict(defaults) | given | render
    where = {k: (source, k) for k in render}
    tables = data.get("case")
    if not isinstance(tables, list) or not tables:
        raise SceneError(source, "case", "needs at least one [[case]] table with scene and image"
                         if tables is None else f"must be an array of tables ([[case]]), got "
                                                f"{type_name(tables)}")
    folder, batch, names = path.parent, Batch(path), set[str]()
    for i, table in enumerate(tables):
        key = f"case[{i}]"
        if not isinstance(table, dict):
            raise SceneError(source, key, f"must be a table, got {type_name(table)}")
        unknown = sorted(set(table) - CASE_KEYS)
        if unknown:
            raise SceneError(source, f"{key}.{unknown[0]}", "unknown key"
                             + did_you_mean(unknown[0], sorted(CASE_KEYS))
                             + f" (allowed: {', '.join(sorted(CASE_KEYS))})")
        for needed in ("scene", "image"):
            if needed not in table:
                raise SceneError(source, f"{key}.{needed}", "missing (the scene file and the image "
                                                            "to check)")
        scene_path = folder / text(table["scene"], f"{key}.scene", source)
        image = folder / text(table["image"], f"{key}.image", source)
        if not image.is_file():
            raise SceneError(source, f"{key}.image", f"no such file {image}")
        own, own_render = read_options({k: v for k, v in table.items()
                                        if k not in ("scene", "image", "name")}, source, f"{key}.")
        options = shared | own | own_render
        render = {k: options.pop(k) for k in RENDER_OVERRIDES if k in options}
        named = where | {k: (source, f"{key}.{k}") for k in own_render}
        name = text(table.get("name", image.stem), f"{key}.name", source)
        if name in names:
            raise SceneError(source, f"{key}.name", f"{name!r} names two cases; give each a name")
        names.add(name)
        try:
            scene = load_scene(scene_path, allow_outside_paths=allow_outside_paths)
        except SceneError as exc:
            raise SceneError(source, f"{key}.scene", str(exc)) from None
        batch.cases.append(Case(name, overridden(scene, render, named), image, options, key))
    return batch


def check_task(scene: Scene, image: Path, options: dict[str, Any], diagnose: bool,
               files: Files) -> tuple[Verdict | None, str, float]:
    """One case, where the execution puts it: (the verdict or None, the error, seconds)."""
    from .._files import timed
    from ..engines.lifecycle import start_compiled_engine
    from .execution import landing

    start_compiled_engine()      # one engine in every process, so rows match to the bit

    with landing() as folder:
        here = files.local(image, folder)
        try:
            verdict, seconds = timed(lambda: check_image(
                files.localised(scene, folder), here, diagnose=diagnose, **options))
        except CheckError as exc:             # said of the image's path on the client
            return None, str(exc).replace(str(here), str(image)), 0.0
    return verdict, "", seconds


def run_batch(batch: Batch, *, diagnose: bool = True, on_case: Any = None,
              execution: Execution | None = None) -> Batch:
    """Check every case (each a task of ``execution``, default in this process); results
    and ``on_case(case)`` in the manifest's order."""
    from ..engines.lifecycle import start_compiled_engine

    start_compiled_engine()      # many renders: worth starting numba once
    start = datetime.datetime.now()
    tasks = []
    for case in batch.cases:               # each task carries its own scene's and image's bytes
        files = Files()
        files.add_scene(case.scene)
        files.add(case.image)
        tasks.append((case.scene, case.image, case.options, diagnose, files))

    def finished(i: int, result: tuple[Verdict | None, str, float]) -> None:
        case = batch.cases[i]
        case.verdict, case.error, case.seconds = result
        if on_case is not None:
            on_case(case)

    (execution or Execution()).map(check_task, tasks, on_result=finished)
    batch.seconds = (datetime.datetime.now() - start).total_seconds()
    return batch


def case_line(case: Case, width: int = 24) -> str:
    """``PASS  name  numbers`` or ``FAIL  name  the first reason; the best explanation``."""
    name = printable(case.name, 80)
    if case.error:
        return f"ERROR {name:<{width}} {printable(case.error)}"
    v = case.verdict
    assert v is not None
    numbers = (f"{100 * v.share_within:7.3f} % within {v.tolerance:g}, max "
               f"{v.max_text} levels")
    if v.passed:
        return f"PASS  {name:<{width}} {numbers}"
    why = v.reasons[0] if v.reasons else ""
    if v.causes:
        why += f"; caused by {v.causes[0].id} ({share_text(v.causes[0])} %)"
    elif v.diagnosed and v.object_failed:
        why += f"; {NO_CAUSE}"
    return f"FAIL  {name:<{width}} {numbers}: {why}"


def as_json(batch: Batch) -> dict[str, Any]:
    return {"written_by": "refshade", "manifest": str(batch.manifest), "seconds": round(batch.seconds, 3),
            "total": {"cases": len(batch.cases), "passed": batch.count("PASS"),
                      "failed": batch.count("FAIL"), "errors": batch.count("ERROR")},
            "cases": [{"name": c.name, "scene": c.scene.source, "image": str(c.image),
                       "status": c.status, "seconds": round(c.seconds, 3), "error": c.error or None,
                       "verdict": c.verdict.as_json() if c.verdict else None}
                      for c in batch.cases]}


def as_junit(batch: Batch) -> ET.ElementTree:
    """JUnit XML as pytest's ``--junitxml`` writes it: one testsuite, a testcase per case,
    ``<failure>`` for a failing image, ``<error>`` for an unreadable one."""
    suite_name = f"refshade check {batch.manifest.name}"
    counts = {"tests": str(len(batch.cases)), "failures": str(batch.count("FAIL")),
              "errors": str(batch.count("ERROR")), "skipped": "0", "time": f"{batch.seconds:.3f}"}
    root = ET.Element("testsuites", {"name": suite_name, **counts})
    suite = ET.SubElement(root, "testsuite", {
        "name": suite_name, **counts, "timestamp": datetime.datetime.now().isoformat(timespec="seconds")})
    for case in batch.cases:
        element = ET.SubElement(suite, "testcase", {
            "classname": printable(f"refshade.check.{batch.manifest.stem}"),
            "name": printable(case.name), "file": printable(str(case.image)),
            "time": f"{case.seconds:.3f}"})
        if case.error:
            ET.SubElement(element, "error", {"message": printable(case.error), "type": "CheckError"})
        elif case.verdict is not None:
            # the report once: in the failure, or for a passing case as its output
            if not case.verdict.passed:
                failure = ET.SubElement(element, "failure", {
                    "message": case_line(case, 0), "type": "refshade.check"})
                failure.text = _lines(case.verdict.report())
            else:
                ET.SubElement(element, "system-out").text = _lines(case.verdict.report())
    ET.indent(root)
    return ET.ElementTree(root)


SUMMARY_FILES = ("index.html",)
"""What a results folder holds beside the cases' folders: no case takes these names."""


def write_results_folder(batch: Batch, results: Path) -> Path | None:
    """A folder per case in ``results`` (:func:`refshade.tools.check.write_results`; for a
    case that could not be checked, its ``verdict.json`` with the error) and ``index.html``,
    the same summary as the pytest plugin's (None without jinja2)."""
    from .check import write_results
    from .outputs import OutputFolder, building, unique_names
    from .testing import Record, write_summary

    folder = OutputFolder(results)
    records = []
    with folder.locked():
        folder.check()
        names = unique_names((c.name for c in batch.cases), reserved=SUMMARY_FILES)
        for case, name in zip(batch.cases, names):
            if case.verdict is not None:
                write_results(case.verdict, results / name, "check")
            else:
                with building(results / name, "check") as tmp:
                    (tmp / "verdict.json").write_text(json_text(
                        {"written_by": "refshade", "passed": False, "error": case.error}))
            records.append(Record(case.name, case.scene.source, name, case.verdict, case.error))
    try:
        return write_summary(results, records, "check")
    except ImportError:
        return None


def _lines(text: str) -> str:
    """Text for XML: each line :func:`printable` (XML 1.0 allows no control characters)."""
    return "\n".join(printable(line) for line in text.split("\n"))


def junit_bytes(batch: Batch) -> bytes:
    """:func:`as_junit` as a file: the XML declaration, refshade's processing instruction
    (how refshade knows the file is its own, :data:`refshade.tools.outputs.XML_MARK`), the
    report."""
    root = as_junit(batch).getroot()
    assert root is not None
    body = ET.tostring(root, encoding="unicode")
    return f"<?xml version='1.0' encoding='utf-8'?>\n{XML_MARK}\n{body}\n".encode()


def write_reports(batch: Batch, junit: Path | None, json_path: Path | None) -> list[Path]:
    """The JUnit XML and the JSON, all or nothing, each replacing only a report of refshade's."""
    writers: dict[Path, Any] = {}
    flags = {}
    if junit is not None:
        data = junit_bytes(batch)
        writers[junit], flags[junit] = (lambda staged: staged.write_bytes(data)), "--junit"
    if json_path is not None:
        text = json_text(as_json(batch))
        writers[json_path] = lambda staged: staged.write_text(text, encoding="utf-8")
        flags[json_path] = "--json"
    return publish_files(writers, flags=flags)
