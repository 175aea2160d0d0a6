"""The browser examples of ``examples/webgl/`` (docs/integrate.md), driven in headless
Chromium on SwiftShader: the WebGL 1 page draws the whole catalogue from export folders
alone, per vertex (the ``--fixed-function`` suite) and per pixel (``--method phong``), and
every image passes refshade's check; the three.js page loads ``scene.gltf`` with its camera
and lights and, with its compensations, draws every scene MeshLambertMaterial can draw as
GL does. A planted mistake is caught and named. Skipped, with the reason, where Chromium,
its driver or the npm install of three.js is missing (``./setup.sh`` installs all three).
"""

from __future__ import annotations

import base64
import importlib.util
import json
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest

import refshade
from refshade._pipeline import with_overrides
from refshade.tools.batch import read_manifest, run_batch
from refshade.tools.check import check_image
from refshade.tools.export import catalogue, export_suite

from browser import chromium, unavailable

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples" / "webgl"
THREE = EXAMPLES / "node_modules" / "three" / "package.json"
MATTE = sorted((ROOT / "scenes" / "diffuse").glob("*.toml"))
"""The matte scenes beside the catalogue: what MeshLambertMaterial can draw."""
PAGE_TIMEOUT = 120.0           # SwiftShader draws the largest catalogue scene in ~2 s

pytestmark = pytest.mark.browser


def _server_module():
    spec = importlib.util.spec_from_file_location("refshade_webgl_serve", EXAMPLES / "serve.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def exports(tmp_path_factory):
    """Both suites, served with the pages; one Chromium for every case."""
    if unavailable():
        pytest.skip(unavailable())
    root = tmp_path_factory.mktemp("webgl")
    suites = {"vertex": export_suite(root / "vertex", fixed=True),
              "pixel": export_suite(root / "pixel", catalogue() + MATTE, method="phong")}
    server, url = _server_module().start(root)
    try:
        with chromium(f"{url}/gl21.html", webgl=True) as driver:
            yield root, url, driver, suites
    finally:
        server.shutdown()


def _draw(driver, url):
    """Load a page; the image it drew (row 0 at the top) and what it said."""
    driver.get(url)
    start = time.monotonic()
    while (said := driver.execute_script("return window.refshadeResult || null")) is None:
        assert time.monotonic() - start < PAGE_TIMEOUT, f"{url}: nothing drawn"
        time.sleep(0.05)
    assert "error" not in said, said["error"]
    rgb = np.frombuffer(base64.b64decode(said["rgb"]), np.uint8)
    return rgb.reshape(said["height"], said["width"], 3), said


def _cases(manifest):
    """The case names (the manifest's images are not drawn yet, so read it as TOML)."""
    return [case["name"] for case in tomllib.loads(manifest.read_text())["case"]]


def _draw_suite(exports, kind, page, query="", names=None):
    root, url, driver, suites = exports
    said = {}
    for name in names or _cases(suites[kind]):
        image, said[name] = _draw(driver, f"{url}/{page}?export=exports/{kind}/{name}{query}")
        refshade.save_image(image, root / kind / "renders" / f"{name}.png")
    return suites[kind], said


def _failures(manifest, names=None):
    batch = run_batch(read_manifest(manifest, {}))
    return {c.name: c.verdict for c in batch.cases
            if (names is None or c.name in names) and not c.verdict.passed}


@pytest.mark.parametrize("kind, lit", [("vertex", "per vertex"), ("pixel", "per pixel")])
def test_the_webgl_page_passes_the_whole_catalogue(exports, kind, lit):
    manifest, said = _draw_suite(exports, kind, "gl21.html")
    assert len(said) >= 25                     # the catalogue (less what GL cannot say, per vertex)
    assert {s["shading"] for s in said.values()} == {lit}
    failed = _failures(manifest)
    assert not failed, {name: v.report() for name, v in failed.items()}


def test_the_webgl_page_with_the_viewer_reversed_is_caught_and_named(exports):
    names = ["check-die", "check-sphere-two-lights", "opengl-local-viewer"]
    manifest, _ = _draw_suite(exports, "pixel", "gl21.html", "&mistake=viewer-reversed", names)
    failed = _failures(manifest, names)
    assert sorted(failed) == sorted(names)
    for verdict in failed.values():
        # the first entry of the diagnosis, a cause or the nearest: SwiftShader covers the
        # die's outline otherwise than refshade (as GL allows), and the share still counts
        # those pixels (issue 34), so on the die it is "nearest", not yet "the cause"
        assert verdict.diagnosis[0].id == "viewer-reversed", verdict.report()
    assert any(v.causes and v.causes[0].id == "viewer-reversed" for v in failed.values())


def _three_or_skip():
    if not THREE.is_file():
        pytest.skip(f"{THREE} is missing: run ./setup.sh (npm ci in examples/webgl; needs npm)")
    pinned = json.loads((EXAMPLES / "package.json").read_text())["dependencies"]["three"]
    installed = json.loads(THREE.read_text())["version"]
    if installed != pinned:
        pytest.skip(f"three {installed} is installed, package.json pins {pinned}: run ./setup.sh")


def test_three_js_loads_the_gltf_camera_and_lights_and_draws_gls_lambert(exports):
    _three_or_skip()
    root = exports[0]
    manifest, said = _draw_suite(exports, "pixel", "three.html")
    for name, page in said.items():
        state = json.loads((root / "pixel" / name / "scene.json").read_text())
        assert page["cameras"] == 1 and page["lights"] == len(state["lights"]), (name, page)
    drawable = [name for name, page in said.items() if not page["not_drawable"]]
    # the matte scenes (no highlight, no spot exponent, no back material, every normal a
    # unit one): scenes/diffuse and two of the catalogue's
    assert len(drawable) >= len(MATTE) + 2, {name: page["not_drawable"] for name, page in said.items()}
    failed = _failures(manifest, drawable)
    assert not failed, {name: v.report() for name, v in failed.items()}
    # and what it says it cannot draw as GL does, it indeed does not (a highlight is missing)
    assert "check-die" not in drawable and "check-die" in _failures(manifest, ["check-die"])


def test_three_js_with_srgb_output_passes_as_srgb(exports):
    _three_or_skip()
    _, url, driver, _ = exports
    scene = with_overrides(refshade.load_scene(ROOT / "scenes" / "diffuse" / "die-matte.toml"),
                           method="phong")
    image, said = _draw(driver, f"{url}/three.html?export=exports/pixel/diffuse-die-matte&encoding=srgb")
    assert not said["not_drawable"] and said["encoding"] == "srgb"
    assert check_image(scene, image, encoding="srgb", diagnose=False).passed
    # read as linear values, the same image is the catalogue's srgb-encoded mistake
    verdict = check_image(scene, image)
    assert not verdict.passed and verdict.causes[0].id == "srgb-encoded", verdict.report()
