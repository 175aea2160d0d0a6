"""How far float32 shading moves an image: every catalogue scene and method rendered with
``precision = "float32"`` against float64, compared as 8-bit images.

    .venv/bin/python bench/precision.py      # prints the table, writes reports/precision.txt
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import refshade  # noqa: E402
from refshade._files import atomic_write  # noqa: E402
from refshade.shapes import SHAPES  # noqa: E402


def main() -> int:
    warnings.simplefilter("ignore", refshade.RefshadeWarning)
    paths = sorted(p for p in (ROOT / "scenes").rglob("*.toml") if "models" not in p.parts)
    lines = [f"{'scene':<40}{'method':>9}{'pixels':>9}{'same':>10}{'<=1 lvl':>10}{'max lvl':>8}"
             f"{'max float':>12}"]
    totals = {"pixels": 0, "same": 0, "one": 0, "max": 0, "float": 0.0}
    for path in paths:
        scene = refshade.load_scene(path)
        methods = ["flat", "gouraud", "phong"] + (
            ["exact"] if all(SHAPES[o.shape].analytic for o in scene.objects) else [])
        for method in methods:
            a = refshade.render(scene, method=method, precision="float64")
            b = refshade.render(scene, method=method, precision="float32")
            d = np.abs(refshade.to_8bit(a).astype(int) - refshade.to_8bit(b).astype(int)).max(axis=2)
            same, one = int((d == 0).sum()), int((d <= 1).sum())
            worst, float_worst = int(d.max()), float(np.abs(a - b).max())
            lines.append(f"{str(path.relative_to(ROOT / 'scenes')):<40}{method:>9}{d.size:>9}"
                         f"{100 * same / d.size:>9.3f}%{100 * one / d.size:>9.3f}%{worst:>8}"
                         f"{float_worst:>12.2e}")
            totals["pixels"] += d.size
            totals["same"] += same
            totals["one"] += one
            totals["max"] = max(totals["max"], worst)
            totals["float"] = max(totals["float"], float_worst)
    n = totals["pixels"]
    lines.append("")
    lines.append(f"all: {n} pixels; identical {100 * totals['same'] / n:.3f}%, within one level "
                 f"{100 * totals['one'] / n:.3f}%, worst {totals['max']} levels, worst float "
                 f"difference {totals['float']:.2e}")
    text = "\n".join(lines) + "\n"
    print(text)
    with atomic_write(ROOT / "reports" / "precision.txt", "w") as f:
        f.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
