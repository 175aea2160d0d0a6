"""One checking path: files, dicts, keyword overrides and dataclasses built directly."""

import dataclasses

import numpy as np
import pytest

import refshade
from refshade import Light, SceneError


def file_error(tmp_path, text):
    path = tmp_path / "s.toml"
    path.write_text(text)
    with pytest.raises(SceneError) as info:
        refshade.load_scene(path)
    return info.value


def test_a_light_built_directly_is_refused_like_a_file(tmp_path):
    from_file = file_error(tmp_path, "[[lights]]\nspot_cutoff = 120.0\n")
    with pytest.raises(SceneError) as info:
        Light(spot_cutoff=120)
    assert str(info.value) == f"Light: spot_cutoff: {from_file.reason}"
    assert from_file.key == "lights[0].spot_cutoff"


@pytest.mark.parametrize("override,key,text", [
    ({"supersample": 17}, "supersample", "[shading]\nsupersample = 17\n"),
    ({"width": 20000}, "width", "[image]\nwidth = 20000\n"),
    ({"height": 0}, "height", "[image]\nheight = 0\n"),
    ({"method": "toon"}, "method", '[shading]\nmethod = "toon"\n'),
])
def test_an_override_is_refused_like_a_file(tmp_path, override, key, text):
    from_file = file_error(tmp_path, text)
    with pytest.raises(SceneError) as info:
        refshade.render(refshade.builtin_scene(), **override)
    assert str(info.value) == f"<override>: {key}: {from_file.reason}"


def test_a_scene_built_from_dataclasses_is_checked_everywhere():
    with pytest.raises(SceneError, match=r"^Camera: far: must exceed camera.near"):
        refshade.Camera(near=2.0, far=1.0)
    with pytest.raises(SceneError, match=r"^SceneObject: params.bevel: must be below size/2"):
        refshade.SceneObject(shape="die", params={"bevel": 1.5})
    with pytest.raises(SceneError, match=r"^SceneObject: params.radius: unknown key for a die"):
        refshade.SceneObject(shape="die", params={"radius": 1.0})
    with pytest.raises(SceneError, match=r"^Scene: lights: at most 8"):
        refshade.Scene(lights=(Light(),) * 9)
    with pytest.raises(SceneError, match=r"^Material: shininess: must be in \[0"):
        refshade.Material(shininess=-1)


def test_unset_light_colours_take_opengls_default_for_their_place():
    """As in a file: GL_LIGHT0 is white, every other light black (OpenGL 2.1, table 6.11)."""
    scene = refshade.Scene(lights=(Light(), Light(), Light(diffuse=(0.5, 0.5, 0.5))))
    assert scene.lights[0].diffuse == scene.lights[0].specular == (1.0, 1.0, 1.0, 1.0)
    assert scene.lights[1].diffuse == scene.lights[1].specular == (0.0, 0.0, 0.0, 1.0)
    assert scene.lights[2].diffuse == (0.5, 0.5, 0.5, 1.0)
    assert scene.lights[2].specular == (0.0, 0.0, 0.0, 1.0)
    from_file = refshade.scene_from_dict({"lights": [{}, {}, {"diffuse": [0.5, 0.5, 0.5]}]})
    assert from_file.lights == scene.lights


def test_numpy_values_and_tuples_are_numbers_and_vectors():
    scene = refshade.scene_from_dict({
        "image": {"width": np.int64(64), "height": 48},
        "camera": {"eye": np.array([0.0, 0.0, 4.0]), "fovy": np.float32(45.0)},
        "lights": [{"position": (1.0, 1.0, 1.0, 0.0)}],
        "objects": [{"shape": "mesh", "positions": np.array([[-1, -1, 0], [1, -1, 0], [0, 1, 0.]]),
                     "faces": np.array([[0, 1, 2]])}]})
    assert scene.image.width == 64 and type(scene.image.width) is int
    assert scene.camera.eye == (0.0, 0.0, 4.0) and type(scene.camera.fovy) is float
    assert refshade.render(scene).shape == (48, 64, 3)


def test_replacing_a_field_checks_it_again():
    shading = refshade.Shading()
    with pytest.raises(SceneError, match="supersample"):
        dataclasses.replace(shading, supersample=0)


def test_render_takes_a_path_or_a_dict_and_names_anything_else(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('[image]\nwidth = 16\nheight = 12\n[[objects]]\nshape = "sphere"\n')
    from_path = refshade.render(path)
    assert from_path.shape == (12, 16, 3)
    assert np.array_equal(refshade.render(str(path)), from_path)
    assert refshade.render({"image": {"width": 16, "height": 12}}).shape == (12, 16, 3)
    with pytest.raises(TypeError, match="got int"):
        refshade.render(5)
    with pytest.raises(TypeError, match="got list"):
        refshade.tessellate([])


def test_tuples_and_paths_where_lists_and_strings_are_meant(tmp_path):
    trimesh = pytest.importorskip("trimesh")
    trimesh.creation.box().export(tmp_path / "box.ply")
    scene = refshade.scene_from_dict({"lights": ({"position": (0, 0, 1, 0)},),
                                      "objects": ({"shape": "mesh", "path": tmp_path / "box.ply",
                                                   "rotate": ((30.0, 0, 1, 0),)},)},
                                     source=str(tmp_path / "x.toml"))
    assert len(refshade.tessellate(scene)[0].faces) == 12
