"""The static HTML comparison report: ``refshade report [SCENES...] -o reports/report``.

An index with, first, the user's own images (``--images DIR``: the image named after each
scene file, checked by ``refshade check``), then one row per scene and renderer comparison,
failures first, each number beside the bound it is held to, with the run times; and a page
per scene: refshade's image, the user's (a flip / slider view over refshade's, and the
verdict's diagnosis), each peer's, difference maps on one colour scale per page, the four
terms of the equation alone, and the model gap in words. Images are thumbnails that link
to the full-resolution PNG; scenes render at their own size unless ``max_width`` says
otherwise (and the page says so). Jinja2 with autoescaping, so every string from a scene
file is text, never markup; the one script is the flip view's, fixed text. Written to a
temporary folder and swapped in at the end: an interrupted run leaves the previous report
as it was. Opens from the file system; needs no server.
"""

from __future__ import annotations

import dataclasses
import datetime
import shutil
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

import refshade
from refshade._files import timed
from refshade._pipeline import render_detailed, sample
from refshade.image import FORMATS
from refshade.peers import get_peer
from refshade.peers.base import Kept, PeerRow
from refshade.peers.compare import compare_all

from .._files import is_plain_file
from .._pipeline import with_overrides
from ..encoding import Encoding
from ..verify.judge import BIAS_LEVELS
from ..verify.terms import MATERIAL_TERMS
from .check import CheckError, Verdict, check_image
from .execution import Execution, Files, landing
from .outputs import building, safe_name
from .progress import Progress
from .sheet import save_difference
from .words import signed

FIGURES = (("sweep.png", "Error against run time (refshade sweep)"),
           ("mach-bands.png", "Mach bands: a scan line across polygon edges"),
           ("lecture-terms.png", "The lecture: ambient, diffuse, specular, all"),
           ("lecture-shading.png", "The lecture: constant, Gouraud, Phong"),
           ("lecture-highlights.png", "The lecture: highlights n = 100 and n = 800"),
           ("lecture-die.png", "The exercise: the die"))
VERDICT_ORDER = {"FAIL": 0, "ERROR": 1, "pass": 2, "gap": 3, "n/a": 4}
"""Rows on the index: failures first."""


def slug(name: str, taken: set[str]) -> str:
    base = safe_name(name.replace(".", "-").replace("[", "-").replace("]", "-"), 60)
    candidate, n = base, 2
    while candidate in taken:
        candidate, n = f"{base}-{n}", n + 1
    taken.add(candidate)
    return candidate


def fit(scene: refshade.Scene, max_width: int | None) -> refshade.Scene:
    """The scene at most ``max_width`` pixels wide (None: as it is), keeping its aspect; a
    width that is a multiple of 4, as pyrender needs, where it shrinks."""
    w, h = scene.image.width, scene.image.height
    if max_width is None or w <= max_width:
        return scene
    new_w = max(4, max_width // 4 * 4)
    new_h = max(1, round(h * new_w / w))
    return dataclasses.replace(scene, image=dataclasses.replace(scene.image, width=new_w,
                                                                height=new_h))


def users_image(folder: Path, scene_path: Path) -> Path | None:
    """The user's image of a scene: ``folder/<scene file stem>`` with an image suffix."""
    for suffix in FORMATS:
        candidate = folder / f"{scene_path.stem}{suffix}"
        if candidate.is_file():
            return candidate
    return None


def _save_png(image: np.ndarray, path: Path) -> str:
    refshade.save_image(image, path)
    return path.name


def _heatmap(levels: np.ndarray, path: Path, title: str, top: float) -> str:
    """A difference map in levels of 255 on the page's colour scale (0..top), with its bar.

    The scale is a square root, so that a one-level difference stays visible beside a model
    gap of tens of levels on the same page."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.colors
    import matplotlib.pyplot as plt

    h, w = levels.shape
    fig, ax = plt.subplots(figsize=(4.2, 4.2 * h / w + 0.5))
    shown = ax.imshow(levels, cmap="magma", norm=matplotlib.colors.PowerNorm(0.5, vmin=0, vmax=top),
                      interpolation="nearest")
    ax.set_title(title, fontsize=8)
    ax.axis("off")
    fig.colorbar(shown, ax=ax, fraction=0.046, pad=0.04, label="levels of 255")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path.name


def user_row(name: str, page: str, image: Path, verdict: Verdict | None, error: str,
             seconds: float) -> dict[str, Any]:
    """The index's row for the user's image: the verdict, each number beside its bound."""
    if verdict is None:
        return {"scene": name, "page": page, "image": image.name, "verdict": "ERROR", "css": "FAIL",
                "numbers": error, "explanation": "", "seconds": ""}
    numbers = (f"within {verdict.tolerance:g} levels {100 * verdict.share_within:.3f} % "
               f"(>= {100 * verdict.share:g} %), max {verdict.max_text} "
               f"levels, bias {' '.join(signed(b) for b in verdict.bias)} (|bias| <= "
               f"{BIAS_LEVELS:g}), failing regions (not lines along edges) "
               f"{sum(r.eroded > 0 for r in verdict.regions)} (none allowed)")
    lines = verdict.diagnosis_lines()
    if lines and verdict.diagnosed and not verdict.causes:
        lines[0] = "unexplained: " + lines[0]
    explanation = "; ".join(lines)
    if verdict.term_words():
        explanation += ("; " if explanation else "") + "by terms: " + ", ".join(verdict.term_words())
    return {"scene": name, "page": page, "image": image.name,
            "verdict": "pass" if verdict.passed else "FAIL",
            "css": "pass" if verdict.passed else "FAIL", "numbers": numbers,
            "reasons": verdict.reasons, "explanation": explanation, "seconds": f"{seconds:.3f}"}


def _peer_row(name: str, key: str, r: PeerRow, refshade_seconds: float) -> dict[str, Any]:
    return {"scene": name, "page": f"{key}.html", "peer": r.peer, "comparison": r.comparison,
            "verdict": r.verdict, "css": "na" if r.verdict == "n/a" else r.verdict,
            "numbers": r.shown_numbers(), "note": r.note,
            "seconds": "" if r.seconds is None else f"{r.seconds:.3f}",
            "refshade_seconds": f"{refshade_seconds:.3f}"}


def scene_page(scene: refshade.Scene, source: str, name: str, key: str, folder: Path, *,
               image: Path | None = None, encoding: Encoding = "linear", peers: bool = True,
               full_size: tuple[int, int] | None = None) -> dict:
    """Render everything for one scene into ``folder``; the rows and the page's context."""
    ours, refshade_seconds = timed(lambda: render_detailed(scene, margins=False))
    images = [{"src": _save_png(ours.image, folder / f"{key}.png"),
               "caption": f"refshade ({scene.shading.method}, {scene.shading.specular})"}]
    kept: dict[str, Kept] = {}
    peer_rows = compare_all(scene, kept=kept) if peers else []
    maps: list[tuple[str, str, np.ndarray]] = []          # (file, title, levels)
    for peer, keep in kept.items():
        for n, (caption, picture) in enumerate(keep.images.items()):
            picture = picture / 255.0 if picture.dtype == np.uint8 else picture
            images.append({"src": _save_png(picture, folder / f"{key}-{peer}-{n}.png"),
                           "caption": caption})
        maps += [(f"{key}-{peer}-difference-{n}.png", title, levels)
                 for n, (title, levels) in enumerate(keep.differences.items())]
    user = None
    if image is not None:
        verdict, error = None, ""
        try:
            verdict, seconds = timed(lambda: check_image(scene, image, encoding=encoding))
        except CheckError as exc:
            error, seconds = str(exc), 0.0
        user = user_row(name, f"{key}.html", image, verdict, error, seconds)
        if verdict is not None:
            user["flip"] = {"ours": _save_png(verdict.reference, folder / f"{key}-refshade-encoded.png"),
                            "theirs": _save_png(verdict.actual, folder / f"{key}-yours.png"),
                            "encoding": encoding}
            user["sheet"] = save_difference(verdict, folder / f"{key}-yours-sheet.png").name
            maps.insert(0, (f"{key}-yours-difference.png", "|yours - refshade| (largest channel)",
                            np.abs(verdict.difference).max(axis=-1)))
    top = max([1.0] + [float(np.max(levels)) for _, _, levels in maps])
    differences = [{"src": _heatmap(levels, folder / file, title, top), "caption": title}
                   for file, title, levels in maps]
    terms = []
    sampled = sample(scene)
    for term, change in MATERIAL_TERMS.items():
        picture = sampled.shade(change).image
        terms.append({"src": _save_png(picture, folder / f"{key}-{term}.png"), "caption": term})
    table = [_peer_row(name, key, r, refshade_seconds) for r in peer_rows]
    gap = [f"{peer}: {get_peer(peer).model}" for peer in dict.fromkeys(r.peer for r in peer_rows)
           if any(r.verdict != "n/a" for r in peer_rows if r.peer == peer)]
    gap += [f"{r.peer}: not applicable: {r.note}" for r in peer_rows if r.verdict == "n/a"]
    shrunk = (f"; shrunk from {full_size[0]} x {full_size[1]} by --max-width"
              if full_size and full_size != (scene.image.width, scene.image.height) else "")
    context = {"name": name, "source": source, "width": scene.image.width,
               "height": scene.image.height, "shrunk": shrunk, "method": scene.shading.method,
               "specular": scene.shading.specular, "seconds": f"{refshade_seconds:.3f}",
               "images": images, "differences": differences, "scale": f"{top:.3g}",
               "terms": terms, "gap": gap, "rows": table, "user": user}
    return {"rows": table, "user": user, "context": context}


def page_task(scene: refshade.Scene, source: str, name: str, key: str, image: Path | None,
              encoding: Encoding, peers: bool, full_size: tuple[int, int],
              files: Files) -> tuple[dict, dict[str, bytes]]:
    """One scene's page, where the execution puts it: its context and rows, and the bytes of
    every file it made (the client writes them)."""
    from ..engines.lifecycle import start_compiled_engine

    start_compiled_engine()      # one engine in every process, so rows match to the bit
    with landing() as folder, tempfile.TemporaryDirectory(prefix="refshade-page-") as out:
        page = scene_page(files.localised(scene, folder), source, name, key, Path(out),
                          image=None if image is None else files.local(image, folder),
                          encoding=encoding, peers=peers, full_size=full_size)
        return page, {p.name: p.read_bytes() for p in sorted(Path(out).iterdir())}


def build_report(scene_paths: list[Path], out: Path, figures_from: Path | None = None,
                 progress: bool = True, *, force: bool = False,
                 allow_outside_paths: bool = False, images: Path | None = None,
                 encoding: Encoding = "linear", peers: bool = True,
                 max_width: int | None = None, execution: Execution | None = None,
                 overrides: dict[str, Any] | None = None) -> Path:
    """Write the report for ``scene_paths`` into the folder ``out``.

    ``images`` is a folder of the user's renderings, one per scene file (same stem, an
    image suffix), checked in ``encoding``; ``peers`` false leaves the peer renderers out;
    ``max_width`` shrinks wider scenes; ``overrides`` are :func:`refshade.render`'s
    (``method``, ``specular``, ``flat``, ``supersample``) for every scene; ``execution``
    runs each scene's page as a task
    (:mod:`refshade.tools.execution`; default: in this process). The report is built in a
    private temporary folder and moved into ``out`` only when complete
    (:func:`refshade.tools.outputs.building`): an interrupted run leaves ``out`` as it was,
    and a folder holding files refshade did not write is refused (or, with ``force``,
    written beside them without replacing any).
    """
    from ..engines.lifecycle import start_compiled_engine

    start_compiled_engine()      # many renders: worth starting numba once
    import jinja2

    from .sweep import machine_description

    env = jinja2.Environment(loader=jinja2.PackageLoader("refshade.tools", "templates"),
                             autoescape=jinja2.select_autoescape(["html"]))
    out = Path(out)
    with building(out, "report", force=force) as tmp, Progress("report",
                                                     enabled=None if progress else False):
        tasks, taken, missing = [], set[str](), []
        for path in scene_paths:
            original = with_overrides(refshade.load_scene(path, allow_outside_paths=allow_outside_paths),
                                      **(overrides or {}))
            name = original.name or Path(path).stem
            theirs = users_image(images, Path(path)) if images is not None else None
            if images is not None and theirs is None:
                missing.append(Path(path).stem)
            files = Files()
            files.add_scene(original)
            if theirs is not None:
                files.add(theirs)
            # a scene with the user's image keeps its size: so does the image
            tasks.append((original if theirs is not None else fit(original, max_width), str(path),
                          name, slug(name, taken), theirs, encoding, peers,
                          (original.image.width, original.image.height), files))
        rows, users = [], []
        for (_, _, _, key, *_), (page, written) in zip(
                tasks, (execution or Execution()).map(page_task, tasks)):
            for filename, data in written.items():
                (tmp / filename).write_bytes(data)
            (tmp / f"{key}.html").write_text(env.get_template("scene.html").render(**page["context"]))
            rows += page["rows"]
            if page["user"] is not None:
                users.append(page["user"])
        figures = []
        for filename, caption in FIGURES:
            source = Path(figures_from or out.parent) / filename
            if is_plain_file(source):
                # never through a symlink: a report is often published, and a planted link
                # would copy a private file into it
                shutil.copyfile(source, tmp / filename, follow_symlinks=False)
                figures.append({"src": filename, "caption": caption})
        info = machine_description()
        order = {id(r): i for i, r in enumerate(rows)}
        rows.sort(key=lambda r: (VERDICT_ORDER.get(r["verdict"], 5), order[id(r)]))
        users.sort(key=lambda r: VERDICT_ORDER.get(r["verdict"], 5))
        verdicts = [r["verdict"] for r in rows]
        counts = ", ".join(f"{verdicts.count(v)} {v}" for v in ("pass", "FAIL", "gap", "n/a"))
        user_verdicts = [r["verdict"] for r in users]
        (tmp / "index.html").write_text(env.get_template("index.html").render(
            rows=rows, users=users, missing=missing, figures=figures, counts=counts,
            user_counts=", ".join(f"{user_verdicts.count(v)} {v}" for v in ("pass", "FAIL", "ERROR")),
            images=str(images) if images is not None else "", max_width=max_width,
            machine=f"{info['cpu']}, {info['cores']} cores, Python {info['python']}, "
                    f"NumPy {info['numpy']}",
            date=datetime.date.today().isoformat()))
    return out / "index.html"
