"""The HTML report (opened in headless Chromium) and `refshade check` on other images."""

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import refshade
from refshade.testing import assert_matches_reference

from helpers import needs

ROOT = Path(__file__).resolve().parents[2]


def run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "refshade", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd)


@pytest.fixture(scope="module")
def small_scene(tmp_path_factory):
    folder = tmp_path_factory.mktemp("check")
    path = folder / "sphere.toml"
    path.write_text('name = "check-sphere"\n[image]\nwidth = 64\nheight = 48\n[[lights]]\n'
                    'position = [1.0, 1.0, 2.0, 0.0]\n[[objects]]\nshape = "sphere"\n'
                    '[objects.material]\nspecular = [0.8, 0.8, 0.8]\nshininess = 30.0\n')
    return path


@needs("scipy", "matplotlib")
def test_check_passes_a_correct_image(small_scene, tmp_path):
    image = tmp_path / "ok.png"
    refshade.save_image(refshade.render(refshade.load_scene(small_scene)), image)
    result = run("check", small_scene, image)
    assert result.returncode == 0, result.stdout + result.stderr
    assert result.stdout.strip().endswith("PASS")


@needs("scipy", "matplotlib")
def test_check_fails_a_wrong_highlight_and_the_difference_shows_it(small_scene, tmp_path):
    scene = refshade.load_scene(small_scene)
    obj = scene.objects[0]
    wrong = dataclasses.replace(scene, objects=(dataclasses.replace(
        obj, material=dataclasses.replace(obj.material, shininess=5.0)),))   # a wider highlight
    image = tmp_path / "wrong.png"
    refshade.save_image(refshade.render(wrong), image)
    diff, verdict = tmp_path / "diff.png", tmp_path / "verdict.json"
    result = run("check", small_scene, image, "--diff", diff, "--json", verdict)
    assert result.returncode == 1 and "FAIL" in result.stdout
    assert refshade.image.written_by_refshade(diff)                    # the signed difference
    region = json.loads(verdict.read_text())["regions"][0]
    assert region["pixels"] > 20 and region["eroded"] > 0
    # the failing region sits around the true highlight's peak
    peak_y, peak_x = np.unravel_index(np.argmax(refshade.render(scene).sum(axis=2)), (48, 64))
    centre_x, centre_y = (region["x0"] + region["x1"]) / 2, (region["y0"] + region["y1"]) / 2
    assert np.hypot(centre_x - peak_x, centre_y - peak_y) < 8


@pytest.mark.parametrize("content", [b"not a png", b"\x89PNG\r\n\x1a\n broken"])
def test_check_refuses_a_malformed_file_in_one_line(small_scene, tmp_path, content):
    bad = tmp_path / "bad.png"
    bad.write_bytes(content)
    result = run("check", small_scene, bad)
    assert result.returncode == 2
    assert len(result.stderr.strip().splitlines()) == 1 and "bad.png" in result.stderr


def test_check_refuses_a_wrong_size(small_scene, tmp_path):
    image = tmp_path / "small.png"
    refshade.save_image(np.zeros((10, 10, 3)), image)
    result = run("check", small_scene, image)
    assert result.returncode == 2 and "10x10" in result.stderr and "64x48" in result.stderr


@needs("scipy", "matplotlib")
def test_pytest_helper_gives_the_same_verdict(small_scene, tmp_path):
    scene = refshade.load_scene(small_scene)
    assert_matches_reference(scene, refshade.render(scene))
    with pytest.raises(AssertionError, match="difference"):
        assert_matches_reference(small_scene, np.zeros((48, 64, 3)), result_dir=tmp_path / "out")
    [folder] = (tmp_path / "out").iterdir()       # one folder, named after this test's node id
    assert "test_pytest_helper_gives_the_same_verdict" in folder.name
    assert sorted(p.name for p in folder.iterdir() if not p.name.startswith(".")) == [
        "actual.png", "difference-map.png", "difference.png", "reference.png", "verdict.json"]
    assert refshade.load_image(folder / "actual.png").max() == 0.0


@needs("scipy", "matplotlib")
@pytest.mark.parametrize("case", ["one", "two"])
def test_two_failing_tests_of_one_scene_keep_their_own_results(small_scene, tmp_path, case):
    out = tmp_path.parent / "shared-results"
    with pytest.raises(AssertionError):
        assert_matches_reference(small_scene, np.full((48, 64, 3), 0.5), result_dir=out)
    assert any(case in p.name for p in out.iterdir())


# -- the report ---------------------------------------------------------------------------

report = pytest.importorskip("refshade.tools.report")
browser = pytest.importorskip("browser")


@pytest.fixture(scope="module")
def built_report(tmp_path_factory, small_scene):
    pytest.importorskip("jinja2")
    folder = tmp_path_factory.mktemp("report")
    evil = folder / "evil.toml"
    evil.write_text('name = "<script>alert(1)</script> & co"\n' + small_scene.read_text().split("\n", 1)[1])
    scenes = [ROOT / "scenes" / "diffuse" / "die-matte.toml", evil]
    index = report.build_report(scenes, folder / "report", figures_from=ROOT / "reports",
                                progress=False, max_width=160)     # small: the peers are slow
    return index, scenes


@pytest.mark.peers
def test_report_pages_exist_and_the_name_is_escaped(built_report):
    index, _ = built_report
    html = index.read_text()
    assert "<script>" not in html and "&lt;script&gt;alert(1)&lt;/script&gt; &amp; co" in html
    pages = sorted(p.name for p in index.parent.glob("*.html"))
    assert len(pages) == 3 and "index.html" in pages


@pytest.mark.peers
@pytest.mark.browser
@pytest.mark.skipif(browser.unavailable() is not None, reason=f"{browser.unavailable()}")
def test_report_opens_in_headless_chromium(built_report, tmp_path):
    index, scenes = built_report
    shot = tmp_path / "screenshot.png"
    info = browser.open_page(index, screenshot=shot)
    assert info["broken"] == [] and info["images"] >= 1
    assert info["rows"] == len(list(_expected_rows(scenes)))     # one per scene and comparison
    assert "<script>alert(1)</script>" in info["text"]                       # shown as text
    assert info["scripts"] == 0        # the scene name injected none (the flip view's is not here)
    assert shot.stat().st_size > 10_000
    for page in index.parent.glob("*.html"):
        assert browser.open_page(page)["broken"] == []


def _expected_rows(scenes):
    from refshade.peers.compare import compare_all

    for path in scenes:
        yield from compare_all(report.fit(refshade.load_scene(path), 160))


@pytest.mark.peers
def test_an_interrupted_report_leaves_the_previous_one(built_report, tmp_path):
    index, scenes = built_report
    before = index.read_text()
    with pytest.raises(refshade.SceneError):
        report.build_report([scenes[0], tmp_path / "missing.toml"], index.parent, progress=False)
    assert index.read_text() == before
    assert not [p for p in index.parent.parent.iterdir() if p.name.startswith(".report.")]


# -- the report of the user's own images ---------------------------------------------------

@pytest.fixture(scope="module")
def users_report(tmp_path_factory):
    pytest.importorskip("jinja2")
    folder = tmp_path_factory.mktemp("users")
    scenes = [ROOT / "scenes" / "check" / f"{name}.toml" for name in ("die", "sphere-two-lights",
                                                                      "spot-card")]
    images = folder / "mine"
    images.mkdir()
    for path in scenes:                              # a correct engine writing sRGB PNGs ...
        refshade.save_image(refshade.render(path), images / f"{path.stem}.png", encoding="srgb")
    wrong = refshade.render(scenes[1], specular="blinn")     # ... but one scene with Blinn's
    refshade.save_image(wrong, images / f"{scenes[1].stem}.png", encoding="srgb")   # highlight
    index = report.build_report(scenes, folder / "report", progress=False, images=images,
                                encoding="srgb", peers=False)
    return index


def test_users_report_lists_the_failure_first_with_its_diagnosis(users_report):
    html = users_report.read_text()
    yours = html[html.index('id="yours"'):]
    rows = yours.split('<tr class="user ')[1:]
    assert [r.split('"')[0] for r in rows] == ["FAIL", "pass", "pass"]
    assert "sphere two lights" in rows[0] and "phong-blinn-swapped" in rows[0]   # the diagnosis
    assert "(&gt;= 99.9 %)" in rows[0]                                        # the bound beside it
    assert 'id="results"' not in html                                          # no peers asked for


@pytest.mark.browser
@pytest.mark.skipif(browser.unavailable() is not None, reason=f"{browser.unavailable()}")
def test_the_flip_view_switches_between_refshade_and_yours(users_report, tmp_path):
    page = users_report.parent / "check-sphere-two-lights.html"
    shot = tmp_path / "flip.png"
    states = browser.evaluate(page, """
        const flip = document.querySelector('.flip'), over = flip.querySelector('.over');
        const seen = [[flip.dataset.showing, over.style.clipPath]];
        flip.querySelector('.flip-button').click();
        seen.push([flip.dataset.showing, over.style.clipPath]);
        flip.querySelector('.flip-button').click();
        seen.push([flip.dataset.showing, over.style.clipPath]);
        flip.querySelector('.flip-button').click();
        const images = Array.from(document.images);
        seen.push(images.filter(i => !(i.complete && i.naturalWidth > 0)).length);
        return seen;""", screenshot=shot)
    # halves, then yours alone (nothing clipped), then refshade's alone (yours clipped away)
    assert states[0] == ["both", "inset(0px 0px 0px 50%)"]
    assert states[1] == ["yours", "inset(0px 0px 0px 0%)"]
    assert states[2] == ["refshade", "inset(0px 0px 0px 100%)"]
    assert states[3] == 0                                                      # no broken image
    assert shot.stat().st_size > 10_000
    first = browser.evaluate(users_report, """
        const rows = Array.from(document.querySelectorAll('#yours tbody tr'));
        return rows.map(r => r.cells[2].innerText.trim());""")
    assert first == ["FAIL", "pass", "pass"]                   # as the reader sees the table
