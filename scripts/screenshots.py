"""Screenshots of what a user reads when a check fails (issues 27 and 37), for reports/.

    .venv/bin/python scripts/screenshots.py          # writes reports/screenshots/*.png

A small project of a user's is made in a temporary folder: one pytest test passing and one
failing by 3 levels inside the die, run with ``--refshade-results``; the same image checked
by ``refshade report --images``. Headless Chromium (Debian's chromium and chromedriver,
through Selenium: ``tests/browser.py``) shoots the plugin's summary page and the report's
scene page; the difference sheet is the check's own PNG. Each is shrunk to at most 900
pixels wide, but for three kept at their size: a manifest's ``--results`` summary in a
1280-pixel window (``summary-1280.png``), the sheet of a 64 x 48 scene (``sheet-64x48.png``),
and the three.js example drawing the matte die from its export (``three-die.png``,
``examples/webgl/``; needs ``npm ci`` there, which ``./setup.sh`` runs).
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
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


def shrink(path: Path, target: Path, width: int | None = WIDTH) -> None:
    from PIL import Image

    with Image.open(path) as im:
        im = im.convert("RGB")
        if width is not None and im.width > width:
            im = im.resize((width, round(im.height * width / im.width)), Image.LANCZOS)
        # a page's few colours in a palette: a third of the bytes, for the repository
        im.convert("P", palette=Image.ADAPTIVE, colors=128).save(target, optimize=True)


def shoot(page: Path | str, target: Path, height: int, width: int | None = WIDTH,
          webgl: bool = False) -> None:
    """A 1280-pixel wide window's screenshot of ``page``, shrunk to ``width`` (None: not)."""
    with chromium(page, width=1280, height=height, webgl=webgl) as driver:
        if webgl:                       # wait for the page's drawing
            for _ in range(600):
                if driver.execute_script("return window.refshadeResult || null"):
                    break
                time.sleep(0.05)
        raw = target.with_suffix(".raw.png")
        driver.save_screenshot(str(raw))
    shrink(raw, target, width)
    raw.unlink()


def summary_at_1280(project: Path) -> None:
    """A manifest of the die at 640 x 480, one right, two wrong (one with a long name)."""
    from refshade._pipeline import with_overrides

    scene = with_overrides(refshade.load_scene(SCENE), width=640, height=480)
    image = refshade.render(scene)
    refshade.save_image(image, project / "right.png")
    refshade.save_image(np.clip(image + 8 / 255, 0, 1), project / "bright.png")
    refshade.save_image(image * 0.8, project / "dim.png")
    (project / "cases.toml").write_text("".join(
        f'[[case]]\nname = "{name}"\nscene = "{SCENE}"\nimage = "{picture}"\nsize = [640, 480]\n\n'
        for name, picture in (("die-right", "right.png"), ("die-ambient-8-levels-too-bright", "bright.png"),
                              ("die-light-20-percent-too-weak-in-a-renderer-with-a-long-name", "dim.png"))))
    subprocess.run([sys.executable, "-m", "refshade", "check", "--manifest", str(project / "cases.toml"),
                    "--results", str(project / "results"), "-q"], capture_output=True)
    shoot(project / "results" / "index.html", OUT / "summary-1280.png", 900, width=None)


def sheet_of_a_small_scene(project: Path) -> None:
    from refshade._pipeline import with_overrides

    small = with_overrides(refshade.load_scene(SCENE), width=64, height=48)
    image = refshade.to_8bit(refshade.render(small)).astype(int)
    image[15:30, 20:40] += 9
    verdict = check_image(small, np.clip(image, 0, 255).astype(np.uint8))
    save_difference(verdict, project / "small-sheet.png")
    shrink(project / "small-sheet.png", OUT / "sheet-64x48.png", None)


def three_js_die(project: Path) -> None:
    import importlib.util

    from refshade.tools.export import export

    webgl = ROOT / "examples" / "webgl"
    if not (webgl / "node_modules" / "three").is_dir():
        print("screenshots: three.js is not installed (./setup.sh): three-die.png not made")
        return
    export(ROOT / "scenes" / "diffuse" / "die-matte.toml", project / "exports", method="phong")
    spec = importlib.util.spec_from_file_location("serve", webgl / "serve.py")
    serve = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(serve)
    server, url = serve.start(project / "exports")
    try:
        shoot(f"{url}/three.html?export=exports", OUT / "three-die.png", 600, width=None, webgl=True)
    finally:
        server.shutdown()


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
        summary_at_1280(project)
        sheet_of_a_small_scene(project)
        three_js_die(project)
    for path in sorted(OUT.glob("*.png")):
        print(f"wrote {path.relative_to(ROOT)} ({path.stat().st_size // 1024} KB)")


if __name__ == "__main__":
    main()
