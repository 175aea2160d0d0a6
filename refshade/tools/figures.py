"""The lecture's example figures, regenerated as labelled image sheets.

* terms: ambient only / diffuse / specular (shininess 20) / ambient + diffuse + specular
  (slides "Megvilágítás", "Tükröző visszaverődés");
* shading: constant / Gouraud / Phong on a coarse sphere (slide "Poligonokból álló
  felületek fényessége");
* highlights: Phong's model with n = 100 and n = 800;
* die: the exercise, in its own colours and in six face colours.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .._files import atomic_save
from .._pipeline import render
from ..scenefile import scene_from_dict
from ..scenes import builtin_scene


def _sphere(material: dict, *, segments: int = 64, rings: int = 32, light: dict | None = None,
            ambient=(0.3, 0.3, 0.3)):
    return scene_from_dict({
        "image": {"width": 220, "height": 220, "background": [0.08, 0.08, 0.1]},
        "camera": {"eye": [0.0, 0.0, 4.0], "fovy": 36.0},
        "light_model": {"ambient": list(ambient)},
        "shading": {"specular": "phong", "supersample": 2},
        "lights": [light or {"position": [2.0, 2.0, 3.0, 1.0]}],
        "objects": [{"shape": "sphere", "segments": segments, "rings": rings, "material": material}]})


OD = [0.85, 0.3, 0.15]


def term_scenes():
    """label -> scene of the "terms" sheet: each term of the equation alone, then all."""
    od = OD
    terms: dict[str, dict[str, Any]] = {
        "ambient only: I_a k_a O_d": dict(material={"color": od, "ka": 0.6, "kd": 0.0, "ks": 0.0}),
        "diffuse: I_p k_d O_d (N.L)": dict(material={"color": od, "ka": 0.0, "kd": 0.8, "ks": 0.0},
                                           ambient=(0, 0, 0)),
        "specular: k_s (R.V)^20": dict(material={"color": od, "ka": 0.0, "kd": 0.0, "ks": 0.7,
                                                 "n": 20.0}, ambient=(0, 0, 0)),
        "ambient + diffuse + specular": dict(material={"color": od, "ka": 0.6, "kd": 0.8,
                                                       "ks": 0.7, "n": 20.0}),
    }
    return {label: _sphere(**kw) for label, kw in terms.items()}


def sheets() -> dict[str, list[tuple[str, np.ndarray]]]:
    """Every sheet: name -> [(label, image)]."""
    shiny = {"color": [0.25, 0.45, 0.85], "ka": 0.3, "kd": 0.8, "ks": 0.6, "n": 30.0}
    coarse = _sphere(shiny, segments=16, rings=8)
    die, colored = builtin_scene("die"), builtin_scene("die-colored")
    return {
        "lecture-terms": [(label, render(s, method="phong")) for label, s in term_scenes().items()],
        "lecture-shading": [("constant (flat)", render(coarse, method="flat")),
                            ("Gouraud", render(coarse, method="gouraud")),
                            ("Phong", render(coarse, method="phong"))],
        "lecture-highlights": [(f"n = {n}", render(_sphere({**shiny, "n": float(n)}), method="phong"))
                               for n in (100, 800)],
        "lecture-die": [("the die (Phong)", render(die)),
                        ("six face colours", render(colored))],
    }


def write_sheets(folder: Path) -> list[Path]:
    """One labelled PNG per sheet in ``folder``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder = Path(folder)
    written = []
    for name, panels in sheets().items():
        fig, axes = plt.subplots(1, len(panels), figsize=(3.2 * len(panels), 3.5), squeeze=False)
        for ax, (label, image) in zip(axes[0], panels):
            ax.imshow(np.clip(image, 0, 1), interpolation="nearest")
            ax.set_title(label, fontsize=10)
            ax.axis("off")
        fig.tight_layout()
        written.append(atomic_save(folder / f"{name}.png",
                                   lambda f: fig.savefig(f, format="png", dpi=80)))
        plt.close(fig)
    return written


__all__ = ["sheets", "write_sheets"]
