"""Inline meshes and mesh files."""

import re

import numpy as np
import pytest

import refshade

from helpers import mesh_of


def test_inline_mesh_keeps_order_winding_and_normals():
    positions = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]]
    faces = [[0, 1, 2], [3, 2, 1]]
    mesh = mesh_of({"shape": "mesh", "positions": positions, "faces": faces,
                    "normals": [[0, 0, 2]] * 4})
    np.testing.assert_array_equal(mesh.faces, faces)
    np.testing.assert_allclose(mesh.normals, [[0, 0, 1]] * 4)      # unit, as given


def test_mesh_file_through_trimesh(tmp_path):
    pytest.importorskip("trimesh")
    (tmp_path / "tri.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    (tmp_path / "s.toml").write_text('[[objects]]\nshape = "mesh"\npath = "tri.obj"\n')
    mesh = refshade.tessellate(refshade.load_scene(tmp_path / "s.toml"))[0]
    np.testing.assert_array_equal(mesh.faces, [[0, 1, 2]])
    np.testing.assert_allclose(mesh.normals, [[0, 0, 1]] * 3)


# -- per-face materials ---------------------------------------------------------------------

QUAD = {"shape": "mesh", "positions": [[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]],
        "faces": [[0, 1, 2], [0, 2, 3]],
        "materials": [{"diffuse": [1, 0, 0], "ambient": [0, 0, 0]},
                      {"diffuse": [0, 0, 1], "ambient": [0, 0, 0]}],
        "material_ids": [0, 1]}


def quad_scene(method, **obj):
    return refshade.scene_from_dict({
        "image": {"width": 64, "height": 64}, "camera": {"eye": [0, 0, 3], "fovy": 60.0},
        "shading": {"method": method}, "lights": [{"position": [0, 0, 1, 0]}],
        "objects": [{**QUAD, **obj}]})


@pytest.mark.parametrize("method", ["flat", "gouraud", "phong"])
def test_each_face_takes_its_own_material_even_at_shared_vertices(method):
    image = refshade.render(quad_scene(method))
    lower_right, upper_left = image[40:50, 40:50], image[14:24, 14:24]
    # the light is along the normal: each face is exactly its diffuse colour; a vertex lit
    # once for both faces (not split per material) would bleed one colour into the other
    assert np.allclose(lower_right, [1, 0, 0]) and np.allclose(upper_left, [0, 0, 1])
    diagonal = image[np.arange(8, 56), np.arange(8, 56)]
    assert np.all((diagonal[:, 0] == 0) | (diagonal[:, 2] == 0))     # never a mixture


@pytest.mark.parametrize("change, key", [
    ({"material_ids": [0, 2]}, "material_ids[1]: material index out of range 0..1, got 2"),
    ({"material_ids": [0]}, "material_ids: needs one entry per face (2), got 1"),
    ({"materials": []}, "materials: must hold at least one material table"),
    ({"material_ids": [0, -1]}, "material_ids[1]: material index out of range"),
])
def test_bad_per_face_materials_name_the_key(change, key):
    with pytest.raises(refshade.SceneError, match=re.escape(key)):
        refshade.scene_from_dict({"objects": [{**QUAD, **change}]})


def test_materials_without_ids_are_refused():
    obj = {k: v for k, v in QUAD.items() if k != "material_ids"}
    with pytest.raises(refshade.SceneError, match="material_ids: per-face materials need both"):
        refshade.scene_from_dict({"objects": [obj]})


def test_per_face_materials_from_numpy_arrays_through_the_api():
    obj = refshade.SceneObject(shape="mesh", params={
        "positions": np.array(QUAD["positions"], float), "faces": np.array(QUAD["faces"]),
        "materials": (refshade.Material(diffuse=(1.0, 0.0, 0.0)),
                      refshade.Material(diffuse=(0.0, 0.0, 1.0))),
        "material_ids": np.array([1, 0])})
    [mesh] = refshade.tessellate(refshade.Scene(objects=(obj,)))
    assert [m.diffuse[:3] for m in mesh.materials] == [(1.0, 0.0, 0.0), (0.0, 0.0, 1.0)]
    assert mesh.material_ids.tolist() == [1, 0] and len(mesh.positions) == 6   # split per material
