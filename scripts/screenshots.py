"""Screenshots of what a user reads when a check fails by 3 levels (issue 27), for reports/.

    .venv/bin/python scripts/screenshots.py          # writes reports/screenshots/*.png

A small project of a user's is made in a temporary folder: one pytest test passing and one
failing by 3 levels inside the die, run with ``--refshade-results``; the same image checked
by ``refshade report --images``. Headless Chromium (Debian's chromium and chromedriver,
through Selenium: ``tests/browser.py``) shoots the plugin's summary page and the report's
scene page; the difference sheet is the check's own PNG. Each is shrunk to at most 900
pixels wide.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

import refshade  # noqa: E402
from refshade.tools.check import check_image  # noqa: E402
from refshade.tools.sheet import save_difference  # noqa: E402

from browser import chromium, unavailable  # noqa: E402

OUT = ROOT / "reports" / "screenshots"
SCENE = ROOT / "scenes" / "check" / "die.toml"
WIDTH = 900


def three_levels_off() -> np.ndarray:
    image = refshade.to_8bit(refshade.render(SCENE)).astype(int)
    image[40:80, 60:110] += 3
    return np.clip(image, 0, 255).astype(np.uint8)


def shrink(path: Path, target: Path) -> None:
    from PIL import Image

    with Image.open(path) as im:
        im = im.convert("RGB")
        if im.width > WIDTH:
            im = im.resize((WIDTH, round(im.height * WIDTH / im.width)), Image.LANCZOS)
        # a page's few colours in a palette: a third of the bytes, for the repository
        im.convert("P", palette=Image.ADAPTIVE, colors=128).save(target, optimize=True)


def shoot(page: Path, target: Path, height: int) -> None:
    with chromium(page, width=1280, height=height) as driver:
        raw = target.with_suffix(".raw.png")
        driver.save_screenshot(str(raw))
    shrink(raw, target)
    raw.unlink()


def main() -> None:
    reason = unavailable()
    if reason:
        sys.exit(f"screenshots: {reason}")
    OUT.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        project = Path(tmp)
        refshade.save_image(three_levels_off(), project / "die.png")
        (project / "die.toml").write_text(SCENE.read_text())
        (project / "test_die.py").write_text(
            "import pytest, refshade\n\n"
            "@pytest.mark.refshade('die.toml')\ndef test_the_die_right():\n"
            "    return refshade.render('die.toml')\n\n"
            "@pytest.mark.refshade('die.toml')\ndef test_the_die_three_levels_off():\n"
            "    return 'die.png'\n")
        subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                        "--refshade-results", "res"], cwd=project, capture_output=True)
        shoot(project / "res" / "index.html", OUT / "pytest-summary.png", 700)
        images = project / "images"
        images.mkdir()
        refshade.save_image(three_levels_off(), images / "die.png")
        subprocess.run([sys.executable, "-m", "refshade", "report", str(project / "die.toml"),
                        "--images", str(images), "--no-peers", "-o", str(project / "report"), "-q"],
                       check=True, capture_output=True)
        page = next((project / "report").glob("*die*.html"))
        shoot(page, OUT / "report-page.png", 1400)
        shoot(project / "report" / "index.html", OUT / "report-index.png", 700)
        verdict = check_image(refshade.load_scene(SCENE), three_levels_off())
        save_difference(verdict, project / "sheet.png")
        shrink(project / "sheet.png", OUT / "difference-sheet.png")
    for path in sorted(OUT.glob("*.png")):
        print(f"wrote {path.relative_to(ROOT)} ({path.stat().st_size // 1024} KB)")


if __name__ == "__main__":
    main()
