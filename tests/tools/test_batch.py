"""``refshade check --manifest``: twenty cases, JUnit XML and JSON that machines read."""

import json
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

import refshade
from refshade.image import save_image

from helpers import needs, one_error_line, run, small_scene

pytestmark = needs("scipy")
SCENES = Path(__file__).resolve().parents[2] / "scenes"


def wrong(image, how):
    """Images a buggy engine would write."""
    if how == "bright":
        return np.clip(image + 8 / 255, 0, 1)       # an ambient 8 levels too strong
    if how == "dim":
        return image * 0.8                          # a light 20 % too weak
    patch = image.copy()
    patch[10:16, 12:18] = 0.0                       # a blob of black pixels on the sphere
    return patch


@pytest.fixture
def batch(tmp_path):
    """20 cases of one scene: 14 right (8-bit, sRGB, .npy), 6 wrong (3 kinds, twice each)."""
    scene = small_scene(tmp_path)
    image = refshade.render(scene)
    (tmp_path / "images").mkdir()
    cases, failing = [], []
    for i in range(20):
        name = f"case-{i:02d}"
        extra = ""
        if i % 10 in (3, 6, 9):
            picture = wrong(image, ("bright", "dim", "patch")[(i % 10) // 3 - 1])
            failing.append(name)
            path = save_image(picture, tmp_path / "images" / f"{name}.png")
        elif i % 4 == 1:
            path = save_image(image, tmp_path / "images" / f"{name}.png", encoding="srgb")
            extra = 'encoding = "srgb"\n'
        elif i % 4 == 2:
            path = save_image(image, tmp_path / "images" / f"{name}.npy")
        else:
            path = save_image(image, tmp_path / "images" / f"{name}.png")
        cases.append(f'[[case]]\nscene = "small.toml"\nimage = "images/{path.name}"\n'
                     f'name = "{name}"\n{extra}')
    manifest = tmp_path / "cases.toml"
    manifest.write_text("tolerance = 2\n\n" + "\n".join(cases))
    return manifest, failing


def test_twenty_cases_in_junit_xml_count_the_failures_right(tmp_path, capsys, batch):
    manifest, failing = batch
    rc, out, _ = run(capsys, "check", "--manifest", manifest, "--junit", tmp_path / "r.xml",
                     "--json", tmp_path / "r.json", "--no-diagnosis")
    assert rc == 1                                   # some case failed
    lines = out.strip().splitlines()
    assert lines[20].startswith("20 cases: 14 passed, 6 failed")
    assert [line.split()[1] for line in lines[:20] if line.startswith("FAIL")] == failing
    root = ET.parse(tmp_path / "r.xml").getroot()   # the standard library reads it
    suite = root.find("testsuite")
    assert suite.get("tests") == "20" and suite.get("failures") == "6" and suite.get("errors") == "0"
    failed = [c.get("name") for c in suite.iter("testcase") if c.find("failure") is not None]
    assert failed == failing
    data = json.loads((tmp_path / "r.json").read_text())
    assert data["total"] == {"cases": 20, "passed": 14, "failed": 6, "errors": 0}
    assert [c["name"] for c in data["cases"] if c["status"] == "FAIL"] == failing


def test_all_passing_exits_0_and_results_has_a_folder_per_case(tmp_path, capsys):
    scene = small_scene(tmp_path)
    save_image(refshade.render(scene), tmp_path / "a.png")
    (tmp_path / "m.toml").write_text('[[case]]\nscene = "small.toml"\nimage = "a.png"\n')
    rc, out, _ = run(capsys, "check", "--manifest", tmp_path / "m.toml", "--results", tmp_path / "res")
    assert rc == 0 and "1 cases: 1 passed, 0 failed" in out
    folder = tmp_path / "res" / "a"
    assert {p.name for p in folder.iterdir()} >= {"reference.png", "actual.png", "verdict.json"}
    assert json.loads((folder / "verdict.json").read_text())["passed"] is True


@pytest.mark.parametrize("body, key", [
    ('[[case]]\nscene = "small.toml"\n', "case[0].image: missing"),
    ('[[case]]\nscene = "small.toml"\nimage = "nope.png"\n', "case[0].image: no such file"),
    ('[[case]]\nscene = "none.toml"\nimage = "a.png"\n', "case[0].scene"),
    ('[[case]]\nscene = "small.toml"\nimage = "a.png"\ntolerance = -1\n', "case[0].tolerance"),
    ('[[case]]\nscene = "small.toml"\nimage = "a.png"\ncolour = 1\n', "case[0].colour: unknown key"),
    ('[[case]]\nscene = "small.toml"\nimage = "a.png"\nsize = [1, 2, 3]\n', "case[0].size"),
    ('encoding = "gamma"\n[[case]]\nscene = "small.toml"\nimage = "a.png"\n', "m.toml: encoding"),
    ('title = "x"\n', "m.toml: title: unknown key"),
    ('tolerance = 2\n', "m.toml: case: needs at least one"),
    ('[[case]\n', "not valid TOML"),
])
def test_bad_manifests_end_in_one_line_naming_the_key(tmp_path, capsys, body, key):
    small_scene(tmp_path)
    save_image(np.zeros((24, 32, 3)), tmp_path / "a.png")
    (tmp_path / "m.toml").write_text(body)
    rc, out, err = run(capsys, "check", "--manifest", tmp_path / "m.toml", "--junit", tmp_path / "r.xml")
    assert rc == 2 and key in one_error_line(err) and out == ""
    assert not (tmp_path / "r.xml").exists()         # nothing written for bad input


def test_an_unreadable_image_is_an_error_case_and_exit_2(tmp_path, capsys):
    scene = small_scene(tmp_path)
    save_image(refshade.render(scene), tmp_path / "a.png")
    (tmp_path / "b.png").write_text("not a png")
    (tmp_path / "m.toml").write_text('[[case]]\nscene = "small.toml"\nimage = "a.png"\n'
                                     '[[case]]\nscene = "small.toml"\nimage = "b.png"\n')
    rc, out, _ = run(capsys, "check", "--manifest", tmp_path / "m.toml", "--junit", tmp_path / "r.xml")
    assert rc == 2 and "1 unreadable" in out
    suite = ET.parse(tmp_path / "r.xml").getroot().find("testsuite")
    assert suite.get("errors") == "1" and suite.get("failures") == "0"


def test_junit_never_replaces_a_file_refshade_did_not_write(tmp_path, capsys):
    scene = small_scene(tmp_path)
    save_image(refshade.render(scene), tmp_path / "a.png")
    (tmp_path / "m.toml").write_text('[[case]]\nscene = "small.toml"\nimage = "a.png"\n')
    (tmp_path / "mine.xml").write_text("<mine/>")
    rc, _, err = run(capsys, "check", "--manifest", tmp_path / "m.toml", "--junit", tmp_path / "mine.xml")
    assert rc == 2 and "--junit" in one_error_line(err)
    assert (tmp_path / "mine.xml").read_text() == "<mine/>"
    rc, _, _ = run(capsys, "check", "--manifest", tmp_path / "m.toml", "--junit", tmp_path / "r.xml")
    rc, _, _ = run(capsys, "check", "--manifest", tmp_path / "m.toml", "--junit", tmp_path / "r.xml")
    assert rc == 0                                   # its own report it may replace


def test_results_have_an_index_and_a_folder_for_every_case_error_included(tmp_path, capsys, batch):
    manifest, failing = batch
    (tmp_path / "images" / "broken.png").write_text("not a png")
    manifest.write_text(manifest.read_text() + '\n[[case]]\nscene = "small.toml"\n'
                                               'image = "images/broken.png"\nname = "broken"\n')
    rc, _, _ = run(capsys, "check", "--manifest", manifest, "--results", tmp_path / "res",
                   "--junit", tmp_path / "r.xml")
    assert rc == 2                                   # one case could not be read
    folders = {p.name for p in (tmp_path / "res").iterdir() if p.is_dir()}
    assert folders == {f"case-{i:02d}" for i in range(20)} | {"broken"}
    error = json.loads((tmp_path / "res" / "broken" / "verdict.json").read_text())
    assert error["passed"] is False and "broken.png" in error["error"]
    page = (tmp_path / "res" / "index.html").read_text()
    assert "21 checks, 7 failed" in page
    assert page.index("broken") < page.index("case-00")                # failures first
    assert 'src="case-03/difference-map.png"' in page
    # the JUnit file holds each report once: a failure's in <failure>, a pass's in <system-out>
    suite = ET.parse(tmp_path / "r.xml").getroot().find("testsuite")
    for case in suite.iter("testcase"):
        texts = [e.text or "" for e in case if e.tag in ("failure", "system-out")]
        assert len(texts) <= 1, case.get("name")
        if case.get("name") in failing:
            assert case.find("failure") is not None and case.find("system-out") is None


def _wide_results(tmp_path, capsys):
    """A summary page with what widens a table: 640-pixel images, a failing case's sheet,
    a case name of 90 characters with no space to break at, a long scene path."""
    from refshade._pipeline import with_overrides

    scene = with_overrides(refshade.load_scene(SCENES / "check" / "die.toml"), width=640, height=480)
    image = refshade.render(scene)
    save_image(image, tmp_path / "right.png")
    save_image(wrong(image, "bright"), tmp_path / "wrong.png")
    long = "a-case-name-" + "x" * 78
    manifest = tmp_path / "cases.toml"
    manifest.write_text("".join(
        f'[[case]]\nname = "{name}"\nscene = "{SCENES / "check" / "die.toml"}"\n'
        f'image = "{picture}"\nsize = [640, 480]\n\n'
        for name, picture in (("right", "right.png"), ("wrong", "wrong.png"), (long, "wrong.png"))))
    rc, out, err = run(capsys, "check", "--manifest", manifest, "--results", tmp_path / "res", "-q")
    assert rc == 1, out + err
    return tmp_path / "res" / "index.html"


@pytest.mark.browser
def test_the_summary_page_fits_1280_pixels_without_scrolling_sideways(tmp_path, capsys):
    import browser

    if browser.unavailable():
        pytest.skip(browser.unavailable())
    index = _wide_results(tmp_path, capsys)
    width = browser.evaluate(index, """
        const page = document.documentElement;
        return {scroll: page.scrollWidth, client: page.clientWidth,
                widest: Math.max(...Array.from(document.querySelectorAll('table'))
                                 .map(t => t.getBoundingClientRect().right)),
                images: Array.from(document.images).filter(i => i.complete && i.naturalWidth > 0).length};""")
    assert width["client"] <= 1280 and width["scroll"] <= width["client"], width
    assert width["widest"] <= width["client"], width
    assert width["images"] >= 2                      # the failing cases' thumbnails, loaded
