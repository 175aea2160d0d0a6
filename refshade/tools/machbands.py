"""The Mach band effect, measured: intensity along a scan line across polygon edges.

The lecture: constant shading emphasises the edges between polygons, and the eye
exaggerates a change of intensity where its continuity breaks (Mach bands).
Along one scan line of a coarsely tessellated sphere this module records the
intensity profile of flat, Gouraud, Phong and exact shading, its first
difference, and two numbers per method at every place the line crosses a polygon
edge (x | x+1):

* the intensity jump, ``|I[x+1] - I[x]|`` less the mean of the neighbouring steps
  (what is left after the smooth change of intensity is taken out), in levels;
* the slope kink, ``|(I[x+2] - I[x+1]) - (I[x] - I[x-1])|``, in levels per pixel.

Flat shading jumps in intensity; Gouraud is continuous but its slope breaks at
every edge; Phong shading interpolates normals, so its slope barely kinks; the
exact surface has neither.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._files import atomic_save, atomic_write
from .._pipeline import rasterize_scene, render
from ..scene import Scene
from ..scenefile import scene_from_dict

METHODS = ("flat", "gouraud", "phong", "exact")


def scanline_scene(width: int = 1200, segments: int = 12, rings: int = 6) -> Scene:
    """A coarse, matte sphere seen through a one-pixel-high slit 0.35 above its centre."""
    height = 5
    half_x = np.tan(np.radians(17.0))
    fovy = 2 * np.degrees(np.arctan(half_x * height / width))
    return scene_from_dict({
        "name": "mach-bands",
        "image": {"width": width, "height": height},
        "camera": {"eye": [0.0, 0.35, 4.0], "target": [0.0, 0.35, 0.0], "fovy": float(fovy)},
        "light_model": {"ambient": [0.1, 0.1, 0.1]},
        "lights": [{"position": [-1.0, 0.6, 1.0, 0.0]}],
        "objects": [{"shape": "sphere", "segments": segments, "rings": rings,
                     "rotate": [[8.0, 0.0, 1.0, 0.0]], "material": {"diffuse": [0.9, 0.9, 0.9]}}]})


@dataclass
class EdgeStatistics:
    method: str
    largest_jump: float        # levels of 255
    largest_kink: float        # levels of 255 per pixel


def scanline(scene: Scene):
    """Profiles (method -> (W,) intensity in levels) of the middle row, the row's polygon
    per pixel (-1 where nothing is drawn) and the edge crossings x (between x and x+1)."""
    w, h = scene.image.width, scene.image.height
    row = h // 2
    profiles = {m: render(scene, method=m, supersample=1)[row].mean(axis=1) * 255.0 for m in METHODS}
    _, fragments = rasterize_scene(scene, w, h)
    face = np.full(w, -1)
    on_row = fragments.pixel // w == row
    face[fragments.pixel[on_row] % w] = fragments.face[on_row]
    x = np.arange(1, w - 2)
    inside = (face[x - 1] >= 0) & (face[x + 2] >= 0)
    crossings = x[inside & (face[x] != face[x + 1])]
    return profiles, face, crossings


def edge_statistics(profile: np.ndarray, crossings: np.ndarray) -> tuple[float, float]:
    """(largest intensity jump, largest slope kink) over the crossings of one profile."""
    i = profile
    x = crossings
    step = np.abs(i[x + 1] - i[x])
    around = 0.5 * (np.abs(i[x] - i[x - 1]) + np.abs(i[x + 2] - i[x + 1]))
    kink = np.abs((i[x + 2] - i[x + 1]) - (i[x] - i[x - 1]))
    return float(np.max(step - around)), float(np.max(kink))


def measure(scene: Scene | None = None) -> tuple[list[EdgeStatistics], dict, np.ndarray]:
    scene = scene or scanline_scene()
    profiles, _, crossings = scanline(scene)
    stats = [EdgeStatistics(m, *edge_statistics(profiles[m], crossings)) for m in METHODS]
    return stats, profiles, crossings


def write_report(folder: Path) -> list[EdgeStatistics]:
    """``mach-bands.png`` (profiles and their first differences) and ``mach-bands.csv``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .sweep import COLOURS

    folder = Path(folder)
    stats, profiles, crossings = measure()
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(11, 6.5), sharex=True)
    x = np.arange(len(profiles["flat"]))
    drawn = profiles["exact"] > profiles["exact"].min()
    lo, hi = np.flatnonzero(drawn)[[0, -1]]
    for m in METHODS:
        top.plot(x[lo:hi], profiles[m][lo:hi], color=COLOURS[m], lw=1, label=m)
        bottom.plot(x[lo + 1:hi], np.diff(profiles[m][lo:hi]), color=COLOURS[m], lw=1, label=m)
    for ax in (top, bottom):
        for c in crossings:
            ax.axvline(c + 0.5, color="0.85", lw=0.6, zorder=0)
    # the smooth methods set the scale; flat's jumps (and the silhouettes) run off it
    inner = slice(crossings[0] - 5, crossings[-1] + 6)
    smooth = np.concatenate([np.diff(profiles[m][inner]) for m in ("gouraud", "phong", "exact")])
    margin = 0.25 * (smooth.max() - smooth.min())
    bottom.set_ylim(smooth.min() - margin, smooth.max() + margin)
    bottom.text(0.01, 0.04, "flat's jumps at the edges run off this scale", transform=bottom.transAxes,
                fontsize=8, color=COLOURS["flat"])
    top.set_ylabel("intensity (levels of 255)")
    bottom.set_ylabel("first difference (levels / pixel)")
    bottom.set_xlabel("pixel along the scan line (grey lines: polygon edges)")
    top.legend(loc="upper right")
    table = "   ".join(f"{s.method}: jump {s.largest_jump:.2f}, kink {s.largest_kink:.3f}"
                       for s in stats)
    fig.suptitle("Mach bands: a scan line across a 12 x 6 sphere\n" + table, fontsize=10)
    fig.tight_layout()
    atomic_save(folder / "mach-bands.png", lambda f: fig.savefig(f, format="png", dpi=80))
    plt.close(fig)
    with atomic_write(folder / "mach-bands.csv", "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["method", "largest_jump_levels", "largest_kink_levels_per_pixel"])
        for s in stats:
            writer.writerow([s.method, f"{s.largest_jump:.4f}", f"{s.largest_kink:.4f}"])
    return stats
