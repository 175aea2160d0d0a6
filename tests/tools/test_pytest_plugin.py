"""The pytest plugin, run by pytest's own ``pytester`` as a user's test suite would run it (in a
subprocess each: NumPy cannot be imported twice into one process, as an in-process run would)."""

import json

import pytest

from helpers import SMALL, needs

pytestmark = needs("scipy", "matplotlib", "jinja2")

USER_TESTS = '''
import numpy as np
import pytest
import refshade


@pytest.mark.refshade("small.toml")
def test_right():
    return refshade.render("small.toml")


@pytest.mark.refshade("small.toml", encoding="srgb")
def test_right_srgb(tmp_path):
    return refshade.save_image(refshade.render("small.toml"), tmp_path / "x.png", encoding="srgb")


def test_wrong(refshade_check):
    refshade_check("small.toml", np.clip(refshade.render("small.toml") * 0.7, 0, 1))


def test_uses_the_fixture_twice(refshade_check):
    image = refshade.render("small.toml")
    refshade_check("small.toml", image)
    refshade_check("small.toml", image, tolerance=1)
'''


@pytest.fixture
def suite(pytester):
    pytester.makefile(".toml", small=SMALL)
    pytester.makepyfile(test_user=USER_TESTS)
    return pytester


def test_passing_and_failing_tests_with_a_results_folder(suite):
    result = suite.runpytest_subprocess("--refshade-results", "res", "-p", "no:cacheprovider")
    result.assert_outcomes(passed=3, failed=1)
    result.stdout.fnmatch_lines(["refshade: the image does not match the reference of *small.toml",
                                 "refshade: 5 checks, 1 failed; summary *index.html"])
    folders = {p.name for p in (suite.path / "res").iterdir() if p.is_dir()}
    assert folders == {"test_user.py-test_right", "test_user.py-test_right_srgb",
                       "test_user.py-test_wrong", "test_user.py-test_uses_the_fixture_twice",
                       "test_user.py-test_uses_the_fixture_twice-2"}
    wrong = suite.path / "res" / "test_user.py-test_wrong"
    assert {"reference.png", "actual.png", "difference.png", "difference-map.png",
            "verdict.json"} <= {p.name for p in wrong.iterdir()}
    verdict = json.loads((wrong / "verdict.json").read_text())
    assert verdict["passed"] is False and verdict["object"]["bias"][0] < -10


def test_the_summary_lists_failures_first_with_thumbnails(suite):
    suite.runpytest_subprocess("--refshade-results", "res")
    page = (suite.path / "res" / "index.html").read_text()
    assert "5 checks, 1 failed" in page
    first_row = page.index('<tr class="check')
    assert page[first_row:].startswith('<tr class="check FAIL"')
    assert page.index("test_wrong") < page.index("test_right")
    assert 'href="test_user.py-test_wrong/difference.png"' in page
    assert 'src="test_user.py-test_wrong/difference-map.png"' in page       # the map, not the sheet
    # two checks of one test: one row each, told apart by their number
    assert "test_user.py::test_uses_the_fixture_twice [1]" in page
    assert "test_user.py::test_uses_the_fixture_twice [2]" in page
    assert "-0.00" not in page


def test_without_a_results_folder_a_failure_names_a_temporary_one(suite):
    result = suite.runpytest_subprocess()
    result.assert_outcomes(passed=3, failed=1)
    result.stdout.fnmatch_lines(["  reference:  */refshade-results-*/test_user.py-test_wrong/reference.png",
                                 "  image:      */test_user.py-test_wrong/actual.png",
                                 "  difference: */test_user.py-test_wrong/difference.png",
                                 "refshade: failing checks' images in *"])
    assert not (suite.path / "res").exists()


def test_generate_then_compare_against_the_stored_references(suite):
    result = suite.runpytest_subprocess("--refshade-generate", "refs")
    result.assert_outcomes(passed=4)                 # generating checks nothing
    # one scene, five checks: one reference, shared, a 16-bit PNG a reviewer can open
    result.stdout.fnmatch_lines(["refshade: stored 1 references in refs"])
    [stored] = list((suite.path / "refs").glob("*.png"))
    assert stored.name.startswith("small-") and stored.read_bytes()[24] == 16
    assert b"refshade-scene-digest" in stored.read_bytes()[:200]
    result = suite.runpytest_subprocess("--refshade-reference", "refs")
    result.assert_outcomes(passed=3, failed=1)       # the same verdicts as rendering


def test_a_changed_scene_makes_its_stored_reference_stale(suite):
    suite.runpytest_subprocess("--refshade-generate", "refs")
    (suite.path / "small.toml").write_text(SMALL.replace("width = 32", "width = 34"))
    result = suite.runpytest_subprocess("--refshade-reference", "refs", "-k", "test_right and not srgb")
    result.assert_outcomes(failed=1)
    result.stdout.fnmatch_lines(["*stored for another version of the scene*--refshade-generate refs*"])


def test_a_missing_reference_says_how_to_make_it(suite):
    result = suite.runpytest_subprocess("--refshade-reference", "empty", "-k", "test_right and not srgb")
    result.assert_outcomes(failed=1)
    result.stdout.fnmatch_lines(["*no stored reference empty/small-*.png; make it with "
                                 "--refshade-generate empty*"])


def test_a_failing_test_says_it_in_a_few_lines_naming_the_three_paths(suite):
    result = suite.runpytest_subprocess("--refshade-results", "res", "-k", "test_wrong")
    lines = result.stdout.lines
    start = next(i for i, line in enumerate(lines) if "_ test_wrong _" in line)
    end = next(i for i, line in enumerate(lines) if "short test summary" in line or
               (i > start and line.startswith("====")))
    section = lines[start:end]
    assert len(section) <= 15, "\n".join(section)
    text = "\n".join(section)
    for name in ("reference.png", "actual.png", "difference.png"):
        assert f"res/test_user.py-test_wrong/{name}" in text
    assert "pytest_plugin.py" not in text and "testing.py" not in text     # no frames of ours


def test_a_test_in_a_sub_folder_finds_its_scene_beside_it(pytester):
    sub = pytester.mkdir("sub")
    (sub / "scene.toml").write_text(SMALL)
    (sub / "test_sub.py").write_text(
        "import pytest, refshade\nfrom pathlib import Path\n\n"
        "@pytest.mark.refshade('scene.toml')\ndef test_beside():\n"
        "    return refshade.render(Path(__file__).parent / 'scene.toml')\n\n"
        "def test_fixture(refshade_check):\n"
        "    refshade_check('scene.toml', refshade.render(Path(__file__).parent / 'scene.toml'))\n")
    result = pytester.runpytest_subprocess()          # from the project's root
    result.assert_outcomes(passed=2)


def test_advice_is_in_the_markers_terms(pytester):
    pytester.makefile(".toml", small=SMALL)
    pytester.makepyfile("import numpy as np, pytest\n\n@pytest.mark.refshade('small.toml')\n"
                        "def test_other_size():\n    return np.zeros((10, 10, 3))\n")
    result = pytester.runpytest_subprocess()
    result.assert_outcomes(failed=1)
    result.stdout.fnmatch_lines(['*size="image"*'])
    assert "--size" not in result.stdout.str()


def test_a_hash_library_made_then_passed_on_and_a_mismatch_failed(suite):
    result = suite.runpytest_subprocess("--refshade-generate-hash-library", "hashes.json")
    result.assert_outcomes(passed=3, failed=1)          # checked as usual while recording
    library = json.loads((suite.path / "hashes.json").read_text())
    # the images that passed, one key per check (a test's second check numbered)
    assert set(library["hashes"]) == {"test_user.py::test_right", "test_user.py::test_right_srgb",
                                      "test_user.py::test_uses_the_fixture_twice",
                                      "test_user.py::test_uses_the_fixture_twice#2"}
    result = suite.runpytest_subprocess("--refshade-hash-library", "hashes.json")
    result.assert_outcomes(passed=3, failed=1)
    result.stdout.fnmatch_lines(["*hashes.json has no hash for test_user.py::test_wrong*"])
    library["hashes"]["test_user.py::test_right"] = "0" * 64
    (suite.path / "hashes.json").write_text(json.dumps(library))
    result = suite.runpytest_subprocess("--refshade-hash-library", "hashes.json", "-k", "test_right")
    result.assert_outcomes(passed=1, failed=1)
    result.stdout.fnmatch_lines(["*differs from hashes.json's 0000000000000000 for "
                                 "test_user.py::test_right (against refshade's render: PASS)*"])


def test_a_results_folder_of_the_users_is_refused(suite):
    (suite.path / "mine").mkdir()
    (suite.path / "mine" / "notes.txt").write_text("mine")
    result = suite.runpytest_subprocess("--refshade-results", "mine")
    assert result.ret == pytest.ExitCode.USAGE_ERROR
    result.stderr.fnmatch_lines(["*mine: holds files refshade did not write*"])
    assert [p.name for p in (suite.path / "mine").iterdir()] == ["notes.txt"]


def test_a_marked_test_that_returns_nothing_fails_with_why(pytester):
    pytester.makefile(".toml", small=SMALL)
    pytester.makepyfile("import pytest\n\n@pytest.mark.refshade('small.toml')\ndef test_x():\n    pass\n")
    result = pytester.runpytest_subprocess()
    result.assert_outcomes(failed=1)
    result.stdout.fnmatch_lines(["*must return its image*"])


OVERRIDE_TESTS = '''
import pytest
import refshade


def gouraud():
    return refshade.render("die.toml", method="gouraud")


@pytest.mark.refshade("die.toml", method="gouraud")
def test_marker_takes_the_method():
    return gouraud()


def test_fixture_takes_the_method(refshade_check):
    refshade_check("die.toml", gouraud(), method="gouraud", strict=True, alpha="refuse")


@pytest.mark.refshade("die.toml")
def test_without_the_override_the_gouraud_image_fails():
    return gouraud()


@pytest.mark.refshade("die.toml", tolerence=3)
def test_misspelt_option():
    return gouraud()


def test_bad_override_value(refshade_check):
    refshade_check("die.toml", gouraud(), method="gourad")
'''


def test_every_check_option_and_override_in_the_marker_and_the_fixture(pytester):
    # the die's Phong highlight drawn per vertex differs by far more than the tolerance
    # (tests/tools/test_verdict.py); the same image passes once the marker asks for Gouraud
    from refshade.tools.export import catalogue

    die = next(p for p in catalogue() if p.name == "die.toml" and p.parent.name == "check")
    pytester.makefile(".toml", die=die.read_text())
    pytester.makepyfile(test_overrides=OVERRIDE_TESTS)
    result = pytester.runpytest_subprocess("-p", "no:cacheprovider")
    result.assert_outcomes(passed=2, failed=3)
    out = result.stdout.str()
    result.stdout.fnmatch_lines([
        "*refshade: test_overrides.py::test_misspelt_option: tolerence: unknown option "
        "(did you mean 'tolerance'?); the options are tolerance, share, *method, specular, flat, "
        "supersample",
        "*refshade: test_overrides.py::test_bad_override_value: method: *gourad*"])
    assert "Traceback" not in out and "pytest_plugin.py" not in out and "TypeError" not in out
    failed = {line.split(" - ")[0] for line in out.splitlines() if line.startswith("FAILED")}
    assert failed == {f"FAILED test_overrides.py::{t}" for t in (
        "test_without_the_override_the_gouraud_image_fails", "test_misspelt_option",
        "test_bad_override_value")}
