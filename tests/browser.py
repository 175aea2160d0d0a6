"""Open a report in headless Chromium (Debian's chromium and chromedriver, through Selenium)."""

from __future__ import annotations

import contextlib
import functools
import shutil
import tempfile
from pathlib import Path

CHROMIUM = "/usr/bin/chromium"
CHROMEDRIVER = "/usr/bin/chromedriver"


@functools.lru_cache(maxsize=1)
def unavailable() -> str | None:
    try:
        import selenium  # noqa: F401
    except ImportError:
        return "selenium is not installed (./setup.sh installs the test extra)"
    for path in (CHROMIUM, CHROMEDRIVER):
        if not Path(path).exists() and not shutil.which(Path(path).name):
            return f"{path} is missing: run ./setup.sh as root (apt-get install chromium chromium-driver)"
    return None


@contextlib.contextmanager
def chromium(page: Path | str, width: int = 1280, height: int = 2000, webgl: bool = False):
    """A headless Chromium with ``page`` loaded (a path, or an http URL; a private profile).
    ``webgl``: WebGL on SwiftShader, Chromium's software rasteriser, instead of no GPU."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM if Path(CHROMIUM).exists() else shutil.which("chromium")
    profile = tempfile.mkdtemp(prefix="refshade-chromium-")
    gpu = ("--use-angle=swiftshader", "--enable-unsafe-swiftshader") if webgl else ("--disable-gpu",)
    for flag in ("--headless=new", "--no-sandbox", *gpu, "--disable-quic",
                 "--no-first-run", "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", f"--user-data-dir={profile}", f"--window-size={width},{height}"):
        options.add_argument(flag)
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER if Path(CHROMEDRIVER).exists()
                                              else shutil.which("chromedriver")), options=options)
    try:
        driver.get(page if isinstance(page, str) else Path(page).resolve().as_uri())
        yield driver
    finally:
        driver.quit()
        shutil.rmtree(profile, ignore_errors=True)


def open_page(index: Path, screenshot: Path | None = None, width: int = 1280, height: int = 2000):
    """Load ``index``; return what the page says about itself.

    Returns a dict: ``images`` (count), ``broken`` (sources of images that did not load),
    ``rows`` (rows of the results table), ``scripts`` (script elements found).
    """
    with chromium(index, width, height) as driver:
        info = driver.execute_script("""
            const images = Array.from(document.images);
            return {images: images.length,
                    broken: images.filter(i => !(i.complete && i.naturalWidth > 0)).map(i => i.src),
                    rows: document.querySelectorAll('#results tbody tr').length,
                    scripts: document.querySelectorAll('script').length,
                    text: document.body.innerText};""")
        if screenshot is not None:
            driver.save_screenshot(str(screenshot))
        return info


def evaluate(page: Path, script: str, screenshot: Path | None = None):
    """Load ``page`` and return what ``script`` (a function body; it may click) returns."""
    with chromium(page, height=1400) as driver:
        result = driver.execute_script(script)
        if screenshot is not None:
            driver.save_screenshot(str(screenshot))
        return result
