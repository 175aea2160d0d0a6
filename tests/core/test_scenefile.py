"""Loading scene files: OpenGL's defaults, the lecture's vocabulary, and errors that name file and key."""

import math
import subprocess
import sys
from pathlib import Path

import pytest

import refshade
from refshade import Light, Material, SceneError


def write(tmp_path, text, name="scene.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_opengl_defaults():
    scene = refshade.scene_from_dict({"lights": [{}, {}], "objects": [{}]})
    first, second = scene.lights
    assert first.diffuse == first.specular == (1.0, 1.0, 1.0, 1.0)          # GL_LIGHT0 only
    assert second.diffuse == second.specular == (0.0, 0.0, 0.0, 1.0)
    assert first.position == (0.0, 0.0, 1.0, 0.0) and first.spot_cutoff == 180.0
    assert scene.light_model.ambient == (0.2, 0.2, 0.2, 1.0)
    assert not scene.light_model.two_side and not scene.light_model.local_viewer
    m = scene.objects[0].material
    assert (m.ambient, m.diffuse, m.specular, m.shininess) == (
        (0.2, 0.2, 0.2, 1.0), (0.8, 0.8, 0.8, 1.0), (0.0, 0.0, 0.0, 1.0), 0.0)
    assert scene.objects[0].back_material == Material()
    assert scene.shading.method == "phong" and scene.shading.specular == "blinn"
    assert scene.shading.flat == "polygon" and scene.shading.cull == "none"
    assert (scene.image.width, scene.image.height) == (640, 480)
    assert scene.camera.eye == (0.0, 0.0, 5.0) and scene.camera.fovy == 40.0


def test_rgb_means_alpha_one():
    scene = refshade.scene_from_dict({"lights": [{"ambient": [0.1, 0.2, 0.3]}]})
    assert scene.lights[0].ambient == (0.1, 0.2, 0.3, 1.0)


def test_lecture_vocabulary_maps_to_opengl():
    scene = refshade.scene_from_dict({"objects": [{"material": {
        "color": [1.0, 0.5, 0.25], "ka": 0.2, "kd": 0.8, "ks": 0.5, "n": 100.0}}]})
    m = scene.objects[0].material
    assert m.ambient == pytest.approx((0.2, 0.1, 0.05, 1.0))
    assert m.diffuse == pytest.approx((0.8, 0.4, 0.2, 1.0))
    assert m.specular == (0.5, 0.5, 0.5, 1.0) and m.shininess == 100.0


def test_colours_take_any_finite_value_like_opengl():
    scene = refshade.scene_from_dict({"lights": [{"diffuse": [10.0, -1.0, 2.0]}]})
    assert scene.lights[0].diffuse[:3] == (10.0, -1.0, 2.0)


BAD = [
    ({"lights": [{}, {"spot_cutoff": 120.0}]}, "lights[1].spot_cutoff"),
    ({"objects": [{"material": {"shininess": -1.0}}]}, "objects[0].material.shininess"),
    ({"lights": [{"positon": [0, 0, 1, 0]}]}, "lights[0].positon"),
    ({"camera": {"eye": [0, 0]}}, "camera.eye"),
    ({"camera": {"fovy": "wide"}}, "camera.fovy"),
    ({"image": {"width": 0}}, "image.width"),
    ({"image": {"width": 64.5}}, "image.width"),
    ({"lights": [{"diffuse": [1.0, math.nan, 1.0]}]}, "lights[0].diffuse[1]"),
    ({"lights": [{"spot_exponent": 129.0}]}, "lights[0].spot_exponent"),
    ({"lights": [{"linear_attenuation": -0.1}]}, "lights[0].linear_attenuation"),
    ({"lights": [{}] * 9}, "lights"),
    ({"shading": {"method": "raytrace"}}, "shading.method"),
    ({"shading": {"supersample": 0}}, "shading.supersample"),
    ({"light_model": {"two_side": 1}}, "light_model.two_side"),
    ({"objects": [{"shape": "teapot"}]}, "objects[0].shape"),
    ({"objects": [{"shape": "sphere", "bevel": 0.1}]}, "objects[0].bevel"),
    ({"objects": [{"material": {"color": [1, 1, 1], "diffuse": [1, 1, 1]}}]}, "objects[0].material.color"),
    ({"objects": [{"material": {"ka": 1.5}}]}, "objects[0].material.ka"),
    ({"objects": [{"face_materials": [{}] * 5}]}, "objects[0].face_materials"),
    ({"objects": [{"bevel": 1.0}]}, "objects[0].bevel"),
    ({"objects": [{"pip_radius": 0.5}]}, "objects[0].pip_radius"),
    ({"objects": [{"shape": "mesh", "positions": [[0, 0, 0]], "faces": [[0, 0, 1]]}]},
     "objects[0].faces[0]"),
    ({"objects": [{"shape": "mesh", "positions": [[0, 0]], "faces": [[0, 0, 0]]}]},
     "objects[0].positions[0]"),
    ({"objects": [{"shape": "mesh", "faces": [[0, 1, 2]]}]}, "objects[0].positions"),
    ({"objects": [{"scale": [1, 0, 1]}]}, "objects[0].scale"),
    ({"objects": [{"rotate": [[30, 0, 0, 0]]}]}, "objects[0].rotate[0]"),
    ({"camera": {"eye": [0, 0, 0]}}, "camera.target"),
    ({"camera": {"near": 2.0, "far": 1.0}}, "camera.far"),
    ({"format": 2}, "format"),
    ({"lights": {"position": [0, 0, 1, 0]}}, "lights"),
]


@pytest.mark.parametrize("data,key", BAD, ids=[k for _, k in BAD])
def test_bad_input_names_the_key(data, key):
    with pytest.raises(SceneError) as info:
        refshade.scene_from_dict(data, source="bad.toml")
    assert info.value.key == key
    assert str(info.value).startswith(f"bad.toml: {key}: ")


def test_nan_in_a_toml_file(tmp_path):
    path = write(tmp_path, "[[objects]]\n[objects.material]\nshininess = nan\n")
    with pytest.raises(SceneError, match=r"scene\.toml: objects\[0\]\.material\.shininess: must be finite"):
        refshade.load_scene(path)


@pytest.mark.parametrize("content", [b"[camera\neye = [0, 0, 5]\n", b"\xff\xfe[image]\n", b"x = \n"])
def test_unreadable_toml_names_the_file(tmp_path, content):
    path = tmp_path / "broken.toml"
    path.write_bytes(content)
    with pytest.raises(SceneError, match="broken.toml"):
        refshade.load_scene(path)


def test_missing_file_is_a_scene_error(tmp_path):
    with pytest.raises(SceneError, match="cannot read"):
        refshade.load_scene(tmp_path / "nope.toml")


def test_mesh_path_outside_the_scene_folder_is_refused(tmp_path):
    sub = tmp_path / "scenes"
    sub.mkdir()
    path = write(sub, '[[objects]]\nshape = "mesh"\npath = "../secret.obj"\n')
    with pytest.raises(SceneError, match=r"objects\[0\]\.path: .*outside"):
        refshade.load_scene(path)


def test_cli_prints_one_line_and_writes_nothing(tmp_path):
    path = write(tmp_path, "[[lights]]\nspot_cutoff = 120.0\n")
    out = tmp_path / "out.png"
    result = subprocess.run([sys.executable, "-m", "refshade", "render", str(path), "-o", str(out)],
                            capture_output=True, text=True)
    assert result.returncode != 0
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert "lights[0].spot_cutoff" in lines[0] and str(path) in lines[0]
    assert not out.exists()


def test_bad_override_is_a_scene_error():
    scene = refshade.scene_from_dict({})
    with pytest.raises(SceneError, match="method"):
        refshade.render(scene, method="toon")
    with pytest.raises(SceneError, match="width"):
        refshade.render(scene, width=0)


def test_builtin_die_is_the_repository_scene():
    repo = Path(__file__).resolve().parents[2] / "scenes" / "die.toml"
    assert repo.read_bytes() == refshade.builtin_scene_path("die").read_bytes()
    scene = refshade.builtin_scene()
    assert isinstance(scene.lights[0], Light) and scene.objects[0].shape == "die"


def test_mesh_path_outside_is_allowed_when_asked(tmp_path):
    pytest.importorskip("trimesh")
    (tmp_path / "tri.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    sub = tmp_path / "scenes"
    sub.mkdir()
    path = write(sub, '[[objects]]\nshape = "mesh"\npath = "../tri.obj"\n')
    scene = refshade.load_scene(path, allow_outside_paths=True)
    assert len(refshade.tessellate(scene)[0].faces) == 1
