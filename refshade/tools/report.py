"""The static HTML comparison report: ``refshade report [SCENES...] -o reports/report``.

An index with one row per scene and renderer comparison (verdict against the
cross-check bounds, the numbers, the run times) and a page per scene: refshade's
image, each peer's, difference heatmaps with a colour bar, the four terms of the
equation rendered alone, and the model gap in words. Jinja2 with autoescaping, so
every string from a scene file is text, never markup. Written to a temporary
folder beside the target and swapped in at the end: an interrupted run leaves the
previous report as it was. Opens from the file system; needs no server.
"""

from __future__ import annotations

import dataclasses
import datetime
import shutil
from pathlib import Path

import numpy as np

import refshade
from refshade._files import timed
from refshade._pipeline import render_detailed
from refshade._progress import shares
from refshade.peers import get_peer
from refshade.peers.base import Kept
from refshade.peers.compare import compare_all

from .mistakes import materials_keeping
from .outputs import building, safe_name
from .progress import Progress

FIGURES = (("sweep.png", "Error against run time (refshade sweep)"),
           ("mach-bands.png", "Mach bands: a scan line across polygon edges"),
           ("lecture-terms.png", "The lecture: ambient, diffuse, specular, all"),
           ("lecture-shading.png", "The lecture: constant, Gouraud, Phong"),
           ("lecture-highlights.png", "The lecture: highlights n = 100 and n = 800"),
           ("lecture-die.png", "The exercise: the die"))
MAX_WIDTH = 320

def slug(name: str, taken: set[str]) -> str:
    base = safe_name(name.replace(".", "-").replace("[", "-").replace("]", "-"), 60)
    candidate, n = base, 2
    while candidate in taken:
        candidate, n = f"{base}-{n}", n + 1
    taken.add(candidate)
    return candidate


def fit(scene: refshade.Scene) -> refshade.Scene:
    """The scene at most 320 pixels wide (a multiple of 4, for pyrender): a small report."""
    w, h = scene.image.width, scene.image.height
    if w <= MAX_WIDTH and w % 4 == 0:
        return scene
    new_w = min(w, MAX_WIDTH) // 4 * 4
    new_h = max(1, round(h * new_w / w))
    return dataclasses.replace(scene, image=dataclasses.replace(scene.image, width=new_w,
                                                                height=new_h))


def _save_png(image: np.ndarray, path: Path) -> str:
    refshade.save_image(image, path)
    return path.name


def _heatmap(levels: np.ndarray, path: Path, title: str) -> str:
    """A difference map in levels of 255 with a colour bar."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    h, w = levels.shape
    fig, ax = plt.subplots(figsize=(4.2, 4.2 * h / w + 0.5))
    top = max(float(np.max(levels)), 1.0)
    shown = ax.imshow(levels, cmap="magma", vmin=0, vmax=top, interpolation="nearest")
    ax.set_title(title, fontsize=8)
    ax.axis("off")
    fig.colorbar(shown, ax=ax, fraction=0.046, pad=0.04, label="levels of 255")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path.name


def scene_page(scene: refshade.Scene, source: str, name: str, key: str, folder: Path) -> dict:
    """Render everything for one scene into ``folder``; the rows and the page's context."""
    ours, refshade_seconds = timed(lambda: render_detailed(scene, margins=False))
    images = [{"src": _save_png(ours.image, folder / f"{key}.png"),
               "caption": f"refshade ({scene.shading.method}, {scene.shading.specular})"}]
    kept: dict[str, Kept] = {}
    rows = [(r.peer, r) for r in compare_all(scene, kept=kept)]
    differences = []
    for peer, keep in kept.items():
        for n, (caption, image) in enumerate(keep.images.items()):
            image = image / 255.0 if image.dtype == np.uint8 else image
            images.append({"src": _save_png(image, folder / f"{key}-{peer}-{n}.png"),
                           "caption": caption})
        for n, (title, levels) in enumerate(keep.differences.items()):
            differences.append({"src": _heatmap(levels, folder / f"{key}-{peer}-difference-{n}.png",
                                                title), "caption": title})
    terms = []
    for term in ("emission", "ambient", "diffuse", "specular"):
        image = refshade.render(materials_keeping(scene, term))
        terms.append({"src": _save_png(image, folder / f"{key}-{term}.png"), "caption": term})
    table = [{"scene": name, "page": f"{key}.html", "peer": peer, "comparison": r.comparison,
              "verdict": r.verdict, "css": "na" if r.verdict == "n/a" else r.verdict,
              "numbers": r.shown_numbers(), "note": r.note,
              "seconds": "" if r.seconds is None else f"{r.seconds:.3f}",
              "refshade_seconds": f"{refshade_seconds:.3f}"} for peer, r in rows]
    gap = [f"{peer}: {get_peer(peer).model}" for peer in dict.fromkeys(p for p, r in rows)
           if any(r.verdict != "n/a" for q, r in rows if q == peer)]
    gap += [f"{peer}: not applicable: {r.note}" for peer, r in rows if r.verdict == "n/a"]
    context = {"name": name, "source": source, "width": scene.image.width,
               "height": scene.image.height, "method": scene.shading.method,
               "specular": scene.shading.specular, "seconds": f"{refshade_seconds:.3f}",
               "images": images, "differences": differences, "terms": terms, "gap": gap,
               "rows": table}
    return {"rows": table, "context": context}


def build_report(scene_paths: list[Path], out: Path, figures_from: Path | None = None,
                 progress: bool = True, *, force: bool = False,
                 allow_outside_paths: bool = False) -> Path:
    """Write the report for ``scene_paths`` into the folder ``out``.

    The report is built in a private temporary folder and moved into ``out`` only when
    complete (:func:`refshade.tools.outputs.building`): an interrupted run leaves ``out``
    as it was, and a folder holding files refshade did not write is refused (or, with
    ``force``, written beside them without replacing any).
    """
    import jinja2

    from .sweep import machine_description

    env = jinja2.Environment(loader=jinja2.PackageLoader("refshade.tools", "templates"),
                             autoescape=jinja2.select_autoescape(["html"]))
    out = Path(out)
    with building(out, "report", force=force) as tmp, Progress("report",
                                                     enabled=None if progress else False):
        slices = shares(len(scene_paths))
        rows, taken = [], set[str]()
        for path in scene_paths:
            with next(slices):
                scene = fit(refshade.load_scene(path, allow_outside_paths=allow_outside_paths))
                name = scene.name or Path(path).stem
                page = scene_page(scene, str(path), name, slug(name, taken), tmp)
                (tmp / page["rows"][0]["page"]).write_text(
                    env.get_template("scene.html").render(**page["context"]))
                rows += page["rows"]
        figures = []
        for filename, caption in FIGURES:
            source = Path(figures_from or out.parent) / filename
            if source.exists():
                shutil.copy(source, tmp / filename)
                figures.append({"src": filename, "caption": caption})
        info = machine_description()
        verdicts = [r["verdict"] for r in rows]
        counts = ", ".join(f"{verdicts.count(v)} {v}" for v in ("pass", "FAIL", "gap", "n/a"))
        (tmp / "index.html").write_text(env.get_template("index.html").render(
            rows=rows, figures=figures, counts=counts,
            machine=f"{info['cpu']}, {info['cores']} cores, Python {info['python']}, "
                    f"NumPy {info['numpy']}",
            date=datetime.date.today().isoformat()))
    return out / "index.html"
