"""Error against run time: every method over tessellations and supersampling rates.

The lecture ranks its methods: 0, the equation at every point ("very expensive"),
1 constant, 2 Gouraud, 3 Phong. :func:`run_sweep` measures how far each gets from
method 0 (the exact surface, supersampled: the ground truth) and how long it
takes. Errors are in linear units over the whole image: RMSE, the largest
absolute channel difference, and the share of pixels off by more than 1/255 in
some channel. Times are the median of ``repeats`` warm renders.
"""

from __future__ import annotations

import csv
import dataclasses
import datetime
import os
import platform
import statistics
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._files import atomic_save, atomic_write, timed
from .._pipeline import render
from .._progress import part, shares
from ..scene import Scene
from ..scenefile import scene_from_dict
from ..scenes import builtin_scene
from .execution import Execution, Files
from .progress import Progress

METHODS = ("flat", "gouraud", "phong", "exact")


@dataclass(frozen=True)
class Case:
    """A scene of the sweep and how its tessellation is refined (level -> shape keys)."""

    name: str
    scene: Scene
    refine: Callable[[int], dict]


@dataclass
class Row:
    case: str
    method: str
    specular: str
    level: int
    triangles: int
    supersample: int
    seconds: float
    rmse: float
    max_abs: float
    share_over_1_255: float


def _with_params(scene: Scene, **params) -> Scene:
    obj = scene.objects[0]
    return dataclasses.replace(scene, objects=(dataclasses.replace(
        obj, params={**obj.params, **params}),) + scene.objects[1:])


def sphere_scene(shininess: float, specular: str, width: int = 128, height: int = 96) -> Scene:
    """A lit sphere with a highlight of the given shininess (the lecture's n)."""
    return scene_from_dict({
        "name": f"sphere-n{shininess:g}-{specular}",
        "image": {"width": width, "height": height},
        "camera": {"eye": [0.0, 0.0, 4.0], "fovy": 35.0},
        "shading": {"specular": specular},
        "lights": [{"position": [2.0, 2.5, 3.0, 1.0]}],
        "objects": [{"shape": "sphere", "material": {
            "color": [0.8, 0.35, 0.2], "ka": 0.3, "kd": 0.8, "ks": 0.6, "n": shininess}}]})


def default_cases(width: int = 128, height: int = 96) -> list[Case]:
    """The die, a sphere, and the lecture's highlights n = 20, 100, 800 in both models."""
    die = builtin_scene("die")
    die = dataclasses.replace(die, image=dataclasses.replace(die.image, width=width, height=height))
    matte = builtin_scene("die-matte")
    matte = dataclasses.replace(matte, image=dataclasses.replace(matte.image, width=width,
                                                                 height=height))
    cases = [Case("die", die, lambda k: {"subdivisions": k}),
             Case("die-matte", matte, lambda k: {"subdivisions": k})]
    for n in (20.0, 100.0, 800.0):
        for model in ("blinn", "phong"):
            s = sphere_scene(n, model, width, height)
            cases.append(Case(s.name, s, lambda k: {"segments": 8 * k, "rings": 4 * k}))
    return cases


def image_error(image: np.ndarray, reference: np.ndarray) -> tuple[float, float, float]:
    """RMSE, max |difference| and the share of pixels off by more than 1/255 (linear units)."""
    diff = np.abs(image - reference)
    return (float(np.sqrt(np.mean(diff**2))), float(diff.max()),
            float(np.mean(diff.max(axis=-1) > 1.0 / 255.0)))


ENOUGH_SECONDS = 1.0
"""A point's timed runs stop early once they add up to this (as ``timeit``'s autorange
judges a measurement long enough): a 1024-spp Monte Carlo render is timed once, a 20 ms
rasterisation ``repeats`` times."""


def another_run(seconds: list[float], repeats: int) -> bool:
    """Whether a point timed ``seconds`` so far needs another run: fewer than ``repeats``,
    and less than :data:`ENOUGH_SECONDS` in all."""
    return len(seconds) < repeats and sum(seconds) < ENOUGH_SECONDS


def timed_median(fn, repeats: int):
    """(result, median seconds) of ``repeats`` calls after one warm-up call, fewer where the
    timed calls reach :data:`ENOUGH_SECONDS` in all (at least one is timed)."""
    result = fn()
    seconds: list[float] = []
    while not seconds or another_run(seconds, repeats):
        result, elapsed = timed(fn)
        seconds.append(elapsed)
    return result, statistics.median(seconds)


Peer = Callable[[Scene, int], tuple[np.ndarray, float]]


def run_sweep(cases: Iterable[Case], levels=(1, 2, 4, 8, 16), supersamples=(1, 2, 4),
              reference_supersample: int = 8, repeats: int = 3, progress: bool = True,
              peers: dict[str, tuple[Callable[[Scene], bool], Iterable[int], Peer]] | None = None,
              execution: Execution | None = None) -> list[Row]:
    """Render every case with every method, level and supersampling rate; measure each.

    The exact method has no tessellation (level 0); the reference is the exact
    method at ``reference_supersample``. ``peers`` adds other renderers: name ->
    (applies to a scene?, levels such as sample counts, render(scene, level) ->
    (linear image, seconds)); their rows have that name as method and supersample 0.
    ``progress`` shows a bar on a terminal. ``execution`` runs the renders (each one a
    task: :mod:`refshade.tools.execution`; default: in this process); the errors are
    computed here, in order, so the rows do not depend on where the renders ran (their
    times do: workers sharing cores time each other's contention). Peers run here.
    """
    from ..engines.lifecycle import start_compiled_engine

    start_compiled_engine()      # many renders: worth starting numba once
    with Progress("sweep", enabled=None if progress else False):
        return _sweep(list(cases), levels, supersamples, reference_supersample, repeats,
                      peers or {}, execution or Execution())


def render_task(scene: Scene, method: str, supersample: int, repeats: int,
                files: Files) -> tuple[np.ndarray, float, int]:
    """One timed render of the sweep, where the execution puts it: the image, the median of
    ``repeats`` warm renders (0: untimed, one render) and the triangle count."""
    from .._eye_space import tessellate
    from ..engines.lifecycle import start_compiled_engine
    from .execution import landing

    start_compiled_engine()      # one engine in every process, so rows match to the bit

    with landing() as folder:
        scene = files.localised(scene, folder)
        if not repeats:
            return render(scene, method=method, supersample=supersample), 0.0, 0
        image, seconds = timed_median(lambda: render(scene, method=method, supersample=supersample),
                                      repeats)
        triangles = 0 if method == "exact" else sum(len(m.faces) for m in tessellate(scene))
        return image, seconds, triangles


def _sweep(cases: list[Case], levels: Iterable[int], supersamples: Iterable[int],
           reference_supersample: int, repeats: int,
           peers: dict[str, tuple[Callable[[Scene], bool], Iterable[int], Peer]],
           execution: Execution) -> list[Row]:
    jobs = [(c, m, k, ss) for c in cases for m in METHODS
            for k in ((0,) if m == "exact" else levels) for ss in supersamples]
    peer_jobs = [(c, name, level, render_peer) for c in cases
                 for name, (applies, peer_levels, render_peer) in peers.items()
                 if applies(c.scene) for level in peer_levels]
    files = Files()
    for case in cases:
        files.add_scene(case.scene)
    tasks = [(case.scene, "exact", reference_supersample, 0, files) for case in cases]
    scenes = [_with_params(c.scene, **c.refine(k)) if k else c.scene for c, _, k, _ in jobs]
    tasks += [(scene, method, ss, repeats, files)
              for scene, (_, method, _, ss) in zip(scenes, jobs)]
    share = len(tasks) / (len(tasks) + len(peer_jobs))
    with part(0.0, share):
        results = execution.map(render_task, tasks)
    references = {case.name: image for case, (image, _, _) in zip(cases, results)}
    rows = []
    for scene, (case, method, level, ss), (image, seconds, triangles) in zip(
            scenes, jobs, results[len(cases):]):
        rmse, max_abs, share_over = image_error(image, references[case.name])
        rows.append(Row(case.name, method, scene.shading.specular, level,
                        triangles if level else 0, ss, seconds, rmse, max_abs, share_over))
    warmed = set()
    slices = shares(len(peer_jobs))
    for case, name, level, render_peer in peer_jobs:
        with part(share, 1.0), next(slices):
            if (case.name, name) not in warmed:          # JIT compilation and caches, untimed
                render_peer(case.scene, level)
                warmed.add((case.name, name))
            runs = [render_peer(case.scene, level)]
            while another_run([r[1] for r in runs], repeats):
                runs.append(render_peer(case.scene, level))
            image, seconds = runs[-1][0], statistics.median(r[1] for r in runs)
            rmse, max_abs, share_over = image_error(np.clip(image, 0.0, 1.0),
                                                    references[case.name])
            rows.append(Row(case.name, name, "-", level, 0, 0, seconds, rmse, max_abs, share_over))
    return rows


def machine_description() -> dict[str, str]:
    """What the timings were measured on."""
    from .. import __version__

    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next((line.split(":", 1)[1].strip() for line in f if line.startswith("model name")),
                       cpu)
    except OSError:
        pass
    return {"date": datetime.datetime.now().isoformat(timespec="seconds"), "cpu": cpu,
            "cores": str(os.cpu_count()), "python": platform.python_version(),
            "numpy": np.__version__, "refshade": __version__, "system": platform.platform()}


def write_csv(rows: list[Row], path: Path, info: dict[str, str] | None = None) -> Path:
    """The rows as CSV, the machine and versions as ``# key: value`` lines on top."""
    path = Path(path)
    with atomic_write(path, "w", newline="") as f:
        for key, value in (info or machine_description()).items():
            f.write(f"# {key}: {value}\n")
        writer = csv.writer(f)
        fields = [field.name for field in dataclasses.fields(Row)]
        writer.writerow(fields)
        for row in rows:
            writer.writerow([f"{v:.6g}" if isinstance(v, float) else v
                             for v in dataclasses.astuple(row)])
    return path


def read_csv(path: Path) -> list[Row]:
    """Rows written by :func:`write_csv` (the ``#`` header lines skipped)."""
    with open(path, newline="") as f:
        reader = csv.DictReader(line for line in f if not line.startswith("#"))
        types = {field.name: str(field.type) for field in dataclasses.fields(Row)}
        convert = {"str": str, "int": int, "float": float}
        return [Row(**{k: convert[types[k]](v) for k, v in row.items()}) for row in reader]


def pareto_front(points: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """The points no other point beats in both time and error, by increasing time."""
    front, best = [], np.inf
    for t, e in sorted(points):
        if e < best:
            front.append((t, e))
            best = e
    return front


COLOURS = {"flat": "#d95f02", "gouraud": "#1b9e77", "phong": "#7570b3", "exact": "#000000",
           "mitsuba": "#e7298a"}


def plot(rows: list[Row], path: Path) -> Path:
    """Log-log error (RMSE) against run time, a panel per case, a series per method and
    supersampling rate (points joined from coarse to fine tessellation), the Pareto front
    over all methods dashed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    cases = list(dict.fromkeys(r.case for r in rows))
    cols = 4 if len(cases) > 4 else len(cases)
    nrows = -(-len(cases) // cols)
    fig, axes = plt.subplots(nrows, cols, figsize=(4 * cols, 3.4 * nrows), squeeze=False)
    for ax, case in zip(axes.ravel(), cases):
        mine = [r for r in rows if r.case == case]
        floor = min((r.rmse for r in mine if r.rmse > 0), default=1e-6) / 2
        for method in dict.fromkeys([*METHODS, *(r.method for r in mine)]):
            series = [r for r in mine if r.method == method]
            for ss, marker in zip(sorted({r.supersample for r in series}), "os^D"):
                # joined in order of refinement, coarse to fine
                pts = [(r.seconds, max(r.rmse, floor)) for r in
                       sorted((r for r in series if r.supersample == ss), key=lambda r: r.level)]
                label = f"{method} ss{ss}" if ss else f"{method} (spp {series[0].level}.."\
                    f"{series[-1].level})"
                ax.plot(*zip(*pts), marker=marker if ss else "*", ms=4 if ss else 7, lw=1,
                        color=COLOURS.get(method, "#666666"), label=label)
        front = pareto_front([(r.seconds, max(r.rmse, floor)) for r in mine])
        ax.plot(*zip(*front), "k--", lw=1.5, alpha=0.6, label="Pareto front")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.yaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_title(case, fontsize=10)
        ax.set_xlabel("run time (s)")
        ax.set_ylabel("RMSE vs exact")
        ax.grid(True, which="both", alpha=0.2)
    for ax in axes.ravel()[len(cases):]:
        ax.axis("off")
    by_label: dict[str, Any] = {}
    for ax in axes.ravel()[:len(cases)]:
        for h, label in zip(*ax.get_legend_handles_labels()):
            by_label.setdefault(label, h)
    width, height = 4.0 * cols, 3.4 * nrows        # inches, as the figure was made
    ncol = max(1, min(7, int(width / 1.35)))        # legend entries a line, about 1.3 in each
    fig.legend(list(by_label.values()), list(by_label), loc="lower center", ncol=ncol, fontsize=8)
    fig.suptitle("Error against run time (reference: method 0, the exact surface, 8x8 supersampled)",
                 fontsize=10 if cols < 3 else 12)
    # fixed margins in inches: tight_layout draws the whole figure once more to measure it (3 s)
    legend_lines = -(-len(by_label) // ncol)
    fig.subplots_adjust(left=0.75 / width, right=1 - 0.1 / width,
                        bottom=(0.7 + 0.2 * legend_lines) / height, top=1 - 0.6 / height,
                        wspace=0.3, hspace=0.5)
    path = atomic_save(path, lambda f: fig.savefig(f, format="png", dpi=80))
    plt.close(fig)
    return path
