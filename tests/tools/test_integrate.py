"""Plugging in another renderer (docs/integrate.md): the fixed-function C example of
``examples/fixed-function-c/`` draws every catalogue scene it can express from an export
folder alone, and refshade's verdicts on its images and its lit vertices pass; the same
program with one mistake compiled in fails the suite with that mistake named. Lit vertices
with each lighting mistake, made by an independent per-vertex lighting in the tests
(``tests/user_shader.py``), are caught and named by ``check --vertices``."""

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from user_shader import lit_vertices_like_a_user

import refshade
from refshade.tools.batch import read_manifest, run_batch
from refshade.tools.export import export_suite
from refshade.tools.vertices import check_vertices, vertex_recipes

from helpers import run

ROOT = Path(__file__).resolve().parents[2]
SOURCE = ROOT / "examples" / "fixed-function-c" / "draw_export.c"
CHECK_SCENES = ["die", "sphere-two-lights", "spot-card", "backlit"]


def _build(tmp_path_factory, *defines):
    if shutil.which("gcc") is None or not Path("/usr/include/GL/osmesa.h").is_file():
        pytest.skip("needs gcc and libosmesa6-dev (./setup.sh installs them)")
    out = tmp_path_factory.mktemp("bin") / "draw_export"
    subprocess.run(["gcc", "-O2", "-Wall", "-Werror", *defines, "-o", str(out), str(SOURCE),
                    "-lOSMesa", "-lm"], check=True, capture_output=True)
    return out


@pytest.fixture(scope="module")
def suite(tmp_path_factory):
    folder = tmp_path_factory.mktemp("suite") / "suite"
    manifest = export_suite(folder, fixed=True)
    return folder, manifest


def _draw(program, folder, manifest):
    names = [p.name for p in folder.iterdir() if p.is_dir() and p.name != "renders"]
    for name in names:
        subprocess.run([str(program), str(folder / name), str(folder / "renders" / f"{name}.png"),
                        str(folder / "renders" / f"{name}.vertices.bin")], check=True,
                       capture_output=True, timeout=120)
    return names


def test_the_c_example_passes_the_whole_suite_images_and_vertices(tmp_path_factory, suite, capsys):
    folder, manifest = suite
    names = _draw(_build(tmp_path_factory), folder, manifest)
    assert len(names) >= 25                 # the catalogue less what GL cannot express
    rc, out, _ = run(capsys, "check", "--manifest", manifest, "--junit", folder / "out.xml", "-q")
    assert rc == 0, out
    for case in read_manifest(manifest, {}).cases:
        verdict = check_vertices(case.scene, folder / "renders" / f"{case.name}.vertices.bin")
        # GL's float32 lighting against float64: far under a level (measured 3e-4)
        assert verdict.passed and verdict.max_levels < 0.05, (case.name, verdict.report())


def test_one_mistake_in_the_c_example_fails_the_suite_with_its_id(tmp_path_factory, suite):
    folder, manifest = suite
    _draw(_build(tmp_path_factory, "-DMISTAKE_AMBIENT_MISSING"), folder, manifest)
    batch = run_batch(read_manifest(manifest, {}))
    failed = [c for c in batch.cases if not c.verdict.passed]
    named = [c for c in failed if c.verdict.causes]
    # the scenes whose ambient is black (grazing, overbright) pass, as they should
    assert len(failed) >= 20
    assert all(c.verdict.causes[0].id == "ambient-missing" for c in named)
    assert len(named) >= len(failed) - 2, [(c.name, c.verdict.report()) for c in failed]


CASES = [(name, mistake) for name in CHECK_SCENES
         for mistake in vertex_recipes(refshade.load_scene(ROOT / "scenes" / "check" / f"{name}.toml"))]


@pytest.mark.parametrize("name, mistake", CASES)
def test_check_vertices_names_each_lighting_mistake(tmp_path, name, mistake):
    scene = refshade.load_scene(ROOT / "scenes" / "check" / f"{name}.toml")
    lit = lit_vertices_like_a_user(scene, mistake)
    right = lit_vertices_like_a_user(scene)
    if np.abs(lit - right).max() * 255 <= 2:
        pytest.skip(f"{mistake} does not show at the vertices of {name}")
    np.save(tmp_path / "lit.npy", lit)
    verdict = check_vertices(scene, tmp_path / "lit.npy")
    assert not verdict.passed
    assert verdict.causes and verdict.causes[0].id == mistake, verdict.report()


@pytest.mark.parametrize("name", CHECK_SCENES)
def test_correct_lit_vertices_pass_in_every_format(tmp_path, name, capsys):
    scene_path = ROOT / "scenes" / "check" / f"{name}.toml"
    lit = lit_vertices_like_a_user(refshade.load_scene(scene_path))
    np.save(tmp_path / "lit.npy", lit)
    lit.astype("<f4").tofile(tmp_path / "lit.bin")
    np.savetxt(tmp_path / "lit.csv", lit.reshape(len(lit), 6), delimiter=",")
    for suffix in ("npy", "bin", "csv"):
        rc, out, _ = run(capsys, "check", scene_path, "--vertices", tmp_path / f"lit.{suffix}")
        assert rc == 0, out


def test_a_vertex_file_of_the_wrong_length_is_one_line(tmp_path, capsys):
    np.zeros((5, 3)).astype("<f4").tofile(tmp_path / "lit.bin")
    rc, _, err = run(capsys, "check", ROOT / "scenes" / "check" / "die.toml", "--vertices",
                     tmp_path / "lit.bin")
    assert rc == 2 and err.strip().count("\n") == 0 and "lit.bin" in err and "vertices" in err


GLSL = ROOT / "examples" / "glsl" / "draw_export.py"


def _draw_glsl(folder, names, mistake=None):
    """Every case drawn by the GLSL example in one process (it imports nothing of refshade's)."""
    script = (f"import sys; sys.path.insert(0, {str(GLSL.parent)!r}); import draw_export\n"
              f"for name in {names!r}:\n"
              f"    draw_export.draw(__import__('pathlib').Path({str(folder)!r}) / name, "
              f"__import__('pathlib').Path({str(folder)!r}) / 'renders' / (name + '.png'), "
              f"{mistake!r})\n")
    subprocess.run([sys.executable, "-c", script], check=True, capture_output=True, timeout=600)


@pytest.fixture(scope="module")
def per_pixel_suite(tmp_path_factory):
    from refshade.peers import opengl

    if opengl.unavailable():
        pytest.skip(opengl.unavailable())
    folder = tmp_path_factory.mktemp("glsl") / "suite"
    manifest = export_suite(folder, method="phong")
    names = [p.name for p in folder.iterdir() if p.is_dir() and p.name != "renders"]
    return folder, manifest, names


def test_the_glsl_example_passes_the_whole_suite(per_pixel_suite, capsys):
    folder, manifest, names = per_pixel_suite
    assert "import refshade" not in GLSL.read_text() and "from refshade" not in GLSL.read_text()
    _draw_glsl(folder, names)
    assert len(names) >= 26              # every catalogue scene: a shader has no limit of 128
    rc, out, _ = run(capsys, "check", "--manifest", manifest, "-q")
    assert rc == 0, out


def test_the_glsl_example_with_the_viewer_reversed_is_caught(per_pixel_suite):
    folder, manifest, _ = per_pixel_suite
    names = ["check-die", "check-sphere-two-lights", "opengl-local-viewer"]
    _draw_glsl(folder, names, "viewer-reversed")
    batch = run_batch(read_manifest(manifest, {}))
    for case in batch.cases:
        if case.name in names:
            assert not case.verdict.passed
            assert case.verdict.causes[0].id == "viewer-reversed", case.verdict.report()
