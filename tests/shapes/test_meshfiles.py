"""OBJ + MTL and glTF read as their formats say: normals, materials, transforms, colours."""

import warnings
from pathlib import Path

import meshfiles
import numpy as np
import pytest

import refshade
from refshade import RefshadeWarning
from refshade.meshfiles import read_mesh_file

from helpers import needs, run

SCENES = Path(__file__).resolve().parents[2] / "scenes"
LIGHT = [{"position": [0.3, 0.4, 1.0, 0.0]}]


def scene_of(path, method="phong", tables="", **obj):
    """A scene file beside the mesh file drawing it (other keys: the object's, as TOML)."""
    toml = Path(path).parent / "scene.toml"
    toml.write_text(
        f'[image]\nwidth = 96\nheight = 72\n[shading]\nmethod = "{method}"\n'
        + (tables or '[camera]\neye = [0.4, 0.8, 3.5]\n[[lights]]\nposition = [0.3, 0.4, 1.0, 0.0]\n')
        + f'[[objects]]\nshape = "mesh"\npath = "{Path(path).name}"\n'
        + "".join(f"{k} = {v}\n" for k, v in obj.items()))
    return refshade.load_scene(toml)


def quiet_read(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RefshadeWarning)
        return read_mesh_file(Path(path))


# -- OBJ normals ------------------------------------------------------------------------

OCTA = """v 1 0 0\nv -1 0 0\nv 0 1 0\nv 0 -1 0\nv 0 0 1\nv 0 0 -1
{s}f 1 3 5\nf 3 2 5\nf 2 4 5\nf 4 1 5\nf 3 1 6\nf 2 3 6\nf 4 2 6\nf 1 4 6
"""


def test_s_off_and_the_default_give_each_polygon_its_own_normal(tmp_path):
    for s in ("", "s off\n", "s 0\n"):
        (tmp_path / "o.obj").write_text(OCTA.format(s=s))
        mesh = quiet_read(tmp_path / "o.obj")
        p = mesh.positions[mesh.faces]
        facet = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        facet /= np.linalg.norm(facet, axis=1, keepdims=True)
        # every corner carries its triangle's own normal: 8 faces x 3 unshared corners
        assert len(mesh.positions) == 24
        np.testing.assert_allclose(mesh.normals[mesh.faces], np.repeat(facet[:, None], 3, 1),
                                   atol=1e-12)


def test_a_smoothing_group_averages_the_normals_at_each_shared_position(tmp_path):
    (tmp_path / "o.obj").write_text(OCTA.format(s="s 1\n"))
    mesh = quiet_read(tmp_path / "o.obj")
    # the octahedron's vertices are shared; each averaged normal is the position's direction
    assert len(mesh.positions) == 6
    np.testing.assert_allclose(mesh.normals, mesh.positions, atol=1e-12)


def test_two_smoothing_groups_do_not_average_across_each_other(tmp_path):
    text = OCTA.format(s="s 1\n").replace("f 3 1 6", "s 2\nf 3 1 6")
    (tmp_path / "o.obj").write_text(text)
    mesh = quiet_read(tmp_path / "o.obj")
    top = mesh.normals[mesh.positions[:, 2] > 0.5]
    bottom = mesh.normals[mesh.positions[:, 2] < -0.5]
    assert len(top) == 1 and len(bottom) == 1
    np.testing.assert_allclose(top[0], [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(bottom[0], [0, 0, -1], atol=1e-12)
    # the equator vertices appear once per group with different averages
    assert len(mesh.positions) == 10


def test_vn_normals_are_used_as_given_normalised(tmp_path):
    (tmp_path / "q.obj").write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvn 0 3 4\nvn 0 0 2\n"
                                    "f 1//1 2//2 3//1 4//2\n")
    mesh = quiet_read(tmp_path / "q.obj")
    by_position = {tuple(p): tuple(n) for p, n in zip(mesh.positions, mesh.normals)}
    assert by_position[(0, 0, 0)] == pytest.approx((0, 0.6, 0.8))
    assert by_position[(1, 0, 0)] == pytest.approx((0, 0, 1))
    # and the render uses them: tilting them changes the image
    flat = tmp_path / "f.obj"
    flat.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n")
    assert not np.array_equal(refshade.render(scene_of(tmp_path / "q.obj")),
                              refshade.render(scene_of(flat)))


def test_a_shared_position_in_one_group_has_one_normal_across_a_material_boundary(tmp_path):
    # the seam trimesh makes at usemtl: here both materials' copies carry the same average
    (tmp_path / "m.mtl").write_text("newmtl a\nKd 1 0 0\nnewmtl b\nKd 0 0 1\n")
    text = OCTA.format(s="mtllib m.mtl\ns 1\nusemtl a\n").replace("f 3 1 6", "usemtl b\nf 3 1 6")
    (tmp_path / "o.obj").write_text(text)
    mesh = quiet_read(tmp_path / "o.obj")
    assert len(mesh.positions) > 6                   # split per material ...
    np.testing.assert_allclose(mesh.normals, mesh.positions, atol=1e-12)   # ... same normals


def test_polygons_become_fans_in_file_order_and_negative_indices_count_back(tmp_path):
    (tmp_path / "p.obj").write_text("v 0 0 0\nv 1 0 0\nv 2 1 0\nv 1 2 0\nv 0 1 0\n"
                                    "f -5 -4 -3 -2 -1\n")
    mesh = quiet_read(tmp_path / "p.obj")
    corners = mesh.positions[mesh.faces][:, :, :2].tolist()
    assert corners == [[[0, 0], [1, 0], [2, 1]], [[0, 0], [2, 1], [1, 2]],
                       [[0, 0], [1, 2], [0, 1]]]


# -- MTL --------------------------------------------------------------------------------

def lit_at_centre(tmp_path, mtl, method="phong"):
    (tmp_path / "m.mtl").write_text(mtl)
    (tmp_path / "q.obj").write_text("mtllib m.mtl\nusemtl x\nv -1 -1 0\nv 1 -1 0\nv 1 1 0\n"
                                    "v -1 1 0\nf 1 2 3 4\n")
    scene = scene_of(tmp_path / "q.obj", method, tables=(
        '[camera]\neye = [0, 0, 2]\nfovy = 20.0\n[light_model]\nambient = [0.5, 0.5, 0.5, 1.0]\n'
        '[[lights]]\nposition = [0, 0, 1, 0]\ndiffuse = [0.25, 0.25, 0.25, 1.0]\n'))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RefshadeWarning)
        image = refshade.render(scene, width=9, height=9)
    return image[4, 4]


def test_illum_2_is_ka_times_ambient_plus_kd_lambert_plus_ks_blinn(tmp_path):
    # light straight on, eye straight on at the centre: N.L = N.H = 1 (directional light,
    # infinite viewer). 0.5 Ka + 0.25 Kd + 1.0 Ks
    got = lit_at_centre(tmp_path, "newmtl x\nKa 0.2 0.4 0.0\nKd 0.4 0.0 0.8\nKs 0.1 0.2 0.05\n"
                                  "Ns 500\nillum 2\n")
    np.testing.assert_allclose(got, [0.1 + 0.1 + 0.1, 0.2 + 0 + 0.2, 0 + 0.2 + 0.05], atol=1e-12)


def test_illum_1_drops_the_highlight_and_illum_0_is_the_constant_kd(tmp_path):
    one = lit_at_centre(tmp_path, "newmtl x\nKa 0.2 0.4 0.0\nKd 0.4 0.0 0.8\nKs 1 1 1\nillum 1\n")
    np.testing.assert_allclose(one, [0.2, 0.2, 0.2], atol=1e-12)
    zero = lit_at_centre(tmp_path, "newmtl x\nKa 1 1 1\nKd 0.3 0.6 0.9\nKs 1 1 1\nillum 0\n")
    np.testing.assert_allclose(zero, [0.3, 0.6, 0.9], atol=1e-12)


def test_missing_mtl_colours_take_opengl_s_defaults_and_one_value_means_grey(tmp_path):
    # Ka default 0.2 * 0.5, Kd 0.5 grey * 0.25, Ks default 0
    got = lit_at_centre(tmp_path, "newmtl x\nKd 0.5\nKe 0.01 0.02 0.03\n")
    np.testing.assert_allclose(got, 0.1 + 0.125 + np.array([0.01, 0.02, 0.03]), atol=1e-12)


def test_usemtl_gives_per_face_materials_and_faces_before_it_the_object_s(tmp_path):
    (tmp_path / "m.mtl").write_text("newmtl red\nKd 1 0 0\nnewmtl green\nKd 0 1 0\n")
    (tmp_path / "t.obj").write_text("mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\n"
                                    "f 1 2 3\nusemtl green\nf 2 4 3\nusemtl red\nf 1 3 4\n")
    scene = scene_of(tmp_path / "t.obj")
    [mesh] = refshade.tessellate(scene)
    diffuse = [mesh.materials[i].diffuse[:3] for i in mesh.material_ids]
    assert diffuse == [(0.8, 0.8, 0.8), (0, 1, 0), (1, 0, 0)]


# -- errors -----------------------------------------------------------------------------

@pytest.mark.parametrize("text, message", [
    ("v 0 0 0\nv 1 0 0\nf 1 2 3\n", ":3: vertex index 3 out of range 1..2"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", ":4: index 0"),
    ("v 0 0 zero\n", ":1: 'v' needs numbers"),
    ("v 0 0 0\nf 1 1\n", ":2: a face needs at least 3 corners"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf -4 1 2\n", ":4: relative index -4"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1//1 2 3\n", ":4: normal index out of range"),
    ("v 0 0 0\ns smooth\n", ":2: 's' needs a group number"),
    ("v 0 0 0\n", ": no faces"),
])
def test_a_broken_obj_is_one_line_naming_the_file_line_and_key(tmp_path, capsys, text, message):
    (tmp_path / "bad.obj").write_text(text)
    (tmp_path / "s.toml").write_text('[[objects]]\nshape = "mesh"\npath = "bad.obj"\n')
    status, out, err = run(capsys, "render", str(tmp_path / "s.toml"), "-o", str(tmp_path / "x.png"))
    assert status == 2 and not (tmp_path / "x.png").exists()
    assert err.count("\n") == 1 and "objects[0].path" in err and f"bad.obj{message}" in err, err


def test_a_spectral_mtl_colour_is_refused_naming_the_line(tmp_path):
    (tmp_path / "m.mtl").write_text("newmtl x\nKd spectral wood.rfl\n")
    (tmp_path / "t.obj").write_text("mtllib m.mtl\nusemtl x\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    with pytest.raises(refshade.SceneError, match=r"m\.mtl:2: 'Kd spectral'"):
        refshade.tessellate(scene_of(tmp_path / "t.obj"))


# -- warnings: one per unused thing, naming the file and the line or key ---------------

TRI = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"
OBJ_WARNINGS = [
    ("vt 0 0\n" + TRI + "vt 1 1\n", "t.obj:1: vt (texture coordinates): not used (and 1 more)"),
    (TRI + "l 1 2\n", "t.obj:5: 'l' (lines, not drawn)"),
    (TRI + "p 1\n", "t.obj:5: 'p' (points, not drawn)"),
    (TRI + "usemap wood\n", "t.obj:5: usemap (texture maps)"),
    (TRI + "maplib a.mpc\n", "t.obj:5: maplib (texture maps)"),
    ("cstype bezier\n" + TRI, "t.obj:1: free-form curves and surfaces"),
    (TRI + "lod 3\n", "t.obj:5: 'lod' (a display attribute)"),
    (TRI + "fancy 1\n", "t.obj:5: unknown statements (the first: 'fancy')"),
    ("usemtl nowhere\n" + TRI, "t.obj:1: usemtl of a material the library lacks "
                          "(the object's material is drawn) "
                          "(the first: 'nowhere')"),
    ("mtllib gone.mtl\n" + TRI, "t.obj:1: mtllib of a file that does not exist "
                         "(the object's material is drawn) "
                         "(the first: 'gone.mtl')"),
    ("v 0 0 0 1 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "t.obj:1: vertex colours (given on only some"),
]
MTL_WARNINGS = [
    ("Kd 1 1 1\nnewmtl x\n", "m.mtl:1: statements before any newmtl (the first: 'Kd')"),
    ("newmtl x\nd 0.5\n", "m.mtl:2: d (transparency"),
    ("newmtl x\nTr 0.5\n", "m.mtl:2: Tr (transparency"),
    ("newmtl x\nd -halo 1\n", "m.mtl:2: d (transparency"),
    ("newmtl x\nmap_Kd wood.png\n", "m.mtl:2: map_Kd (a texture map)"),
    ("newmtl x\nillum 7\n", "m.mtl:1: illum 7's reflection and refraction (lit as illum 2)"),
    ("newmtl x\nillum 0\nKs 1 1 1\n", "m.mtl:1: Ks under illum 0"),
    ("newmtl x\nillum 1\nNs 20\n", "m.mtl:1: Ns under illum 1"),
    ("newmtl x\nKs 1 1 1\nNs 0\n", "m.mtl:1: Ks with Ns 0 in material 'x' (a highlight of exponent 0"),
    ("newmtl x\nillum 2\nKs 0.5 0.5 0.5\n", "m.mtl:1: Ks with Ns 0"),      # Ns absent: 0
    ("newmtl x\nwobble 2\n", "m.mtl:2: unknown statements (the first: 'wobble')"),
] + [(f"newmtl x\n{key} 1\n", f"m.mtl:2: {key} (") for key in (
    "Tf", "Ni", "sharpness", "Pr", "Pm", "Ps", "Pc", "Pcr", "aniso", "anisor", "bump", "disp",
    "decal", "refl", "norm")]


def warnings_of(action):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        action()
    return [str(w.message) for w in caught if issubclass(w.category, RefshadeWarning)]


@pytest.mark.parametrize("text, expected", OBJ_WARNINGS,
                         ids=[e.split(": ")[1][:28] for _, e in OBJ_WARNINGS])
def test_each_unused_obj_statement_is_one_warning(tmp_path, text, expected):
    (tmp_path / "t.obj").write_text(text)
    said = warnings_of(lambda: read_mesh_file(tmp_path / "t.obj"))
    assert len(said) == 1 and said[0].startswith(str(tmp_path / expected.split(":")[0])), said
    assert expected in said[0] and said[0].count("not used") == 1


@pytest.mark.parametrize("text, expected", MTL_WARNINGS,
                         ids=[e.split(": ")[1][:28] for _, e in MTL_WARNINGS])
def test_each_unused_mtl_statement_is_one_warning(tmp_path, text, expected):
    (tmp_path / "m.mtl").write_text(text)
    (tmp_path / "t.obj").write_text("mtllib m.mtl\nusemtl x\n" + TRI)
    said = warnings_of(lambda: read_mesh_file(tmp_path / "t.obj"))
    assert len(said) == 1 and expected in said[0], said


@pytest.mark.parametrize("text", ["newmtl x\nillum 1\nKs 0 0 0\nNs 0\n",
                                  "newmtl x\nillum 0\nKa 0 0 0\nKs 0 0 0\n",
                                  "newmtl x\nKs 1 1 1\nNs 32\n"])
def test_zero_colours_and_a_real_highlight_say_nothing(tmp_path, text):
    (tmp_path / "m.mtl").write_text(text)
    (tmp_path / "t.obj").write_text("mtllib m.mtl\nusemtl x\n" + TRI)
    assert warnings_of(lambda: read_mesh_file(tmp_path / "t.obj")) == []


def test_the_shipped_example_scenes_say_nothing():
    for path in sorted((SCENES / "opengl").glob("*.toml")):
        assert warnings_of(lambda: refshade.tessellate(refshade.load_scene(path))) == [], path


def test_a_clean_obj_and_mtl_say_nothing(tmp_path):
    meshfiles.write_obj(meshfiles.two_material_model(), tmp_path, materials={
        "red": {**meshfiles.MATERIALS["red"]}, "blue": {**meshfiles.MATERIALS["blue"], "illum": 2}})
    assert warnings_of(lambda: read_mesh_file(tmp_path / "two-materials.obj")) == []


def test_the_command_line_prints_each_warning_as_one_line(tmp_path, capsys):
    (tmp_path / "t.obj").write_text("vt 0 0\n" + TRI + "l 1 2\n")
    (tmp_path / "s.toml").write_text('[[lights]]\n[[objects]]\nshape = "mesh"\npath = "t.obj"\n')
    status, _, err = run(capsys, "render", str(tmp_path / "s.toml"), "-o", str(tmp_path / "x.png"))
    lines = err.splitlines()
    assert status == 0 and (tmp_path / "x.png").exists()
    assert lines == [f"refshade: warning: {tmp_path / 't.obj'}:1: vt (texture coordinates): not used",
                     f"refshade: warning: {tmp_path / 't.obj'}:6: 'l' (lines, not drawn): not used",
                     f"refshade: warning: {tmp_path / 't.obj'}: no vn and no smoothing groups (s): "
                     'drawn faceted, as the OBJ format says (normals = "smooth" on objects[0] '
                     "averages them)"]


def test_vertex_colours_without_color_material_are_one_warning_and_used_with_it(tmp_path):
    (tmp_path / "c.obj").write_text("v -1 -1 0 1 0 0\nv 1 -1 0 1 0 0\nv 0 1 0 1 0 0\ns 1\nf 1 2 3\n")
    scene = scene_of(tmp_path / "c.obj")
    said = warnings_of(lambda: refshade.tessellate(scene))
    assert len(said) == 1 and "vertex colours: not used (objects[0] has no color_material" in said[0]
    grey = refshade.render(scene)
    red = refshade.render(scene_of(tmp_path / "c.obj", color_material="{}"))
    assert grey[36, 48, 0] == pytest.approx(grey[36, 48, 1]) and red[36, 48, 1] == 0
    assert red[36, 48, 0] > 0.5


# -- glTF -------------------------------------------------------------------------------

TRIANGLE = {"positions": np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]), "indices": np.arange(3),
            "normals": np.array([[0.0, 0, 1]] * 3), "material": "m"}
PLAIN = {"m": {"pbrMetallicRoughness": {"baseColorFactor": [0.2, 0.4, 0.6, 1.0]}}}


def test_node_transforms_compose_parent_then_child_trs_and_matrix(tmp_path):
    half_turn_z = [0.0, 0.0, 1.0, 0.0]                             # quaternion x, y, z, w
    matrix = np.eye(4)
    matrix[:3, 3] = [0.0, 0.0, -2.0]
    nodes = [{"children": [1], "translation": [10.0, 0.0, 0.0], "scale": [2.0, 2.0, 2.0]},
             {"children": [2], "rotation": half_turn_z},
             {"mesh": 0, "matrix": matrix.T.ravel().tolist()}]     # glTF stores column-major
    meshfiles.write_gltf(tmp_path / "t.gltf", [TRIANGLE], PLAIN, nodes=nodes)
    mesh = read_mesh_file(tmp_path / "t.gltf")
    # world = T(10) S(2) Rz(180) T(0, 0, -2): (x, y, z) -> (10 - 2x, -2y, 2z - 4)
    np.testing.assert_allclose(mesh.positions, [[10, 0, -4], [8, 0, -4], [10, -2, -4]], atol=1e-6)
    np.testing.assert_allclose(mesh.normals, [[0, 0, 1]] * 3, atol=1e-6)


@needs("trimesh")
def test_positions_agree_with_trimesh_s_reading_of_the_scene_graph(tmp_path):
    import trimesh

    nodes = [{"children": [1], "rotation": [0.0, 0.3826834, 0.0, 0.9238795],
              "translation": [1.0, 2.0, 3.0]}, {"mesh": 0, "scale": [1.0, 3.0, 0.5]}]
    meshfiles.write_gltf(tmp_path / "t.gltf", [TRIANGLE], PLAIN, nodes=nodes)
    ours = read_mesh_file(tmp_path / "t.gltf").positions
    theirs = trimesh.load(tmp_path / "t.gltf", force="mesh", process=False).vertices
    np.testing.assert_allclose(np.sort(ours, axis=0), np.sort(theirs, axis=0), atol=1e-6)


def test_a_mirroring_node_reverses_the_winding(tmp_path):
    meshfiles.write_gltf(tmp_path / "t.gltf", [TRIANGLE], PLAIN, nodes=[{"mesh": 0, "scale": [-1.0, 1, 1]}])
    mesh = read_mesh_file(tmp_path / "t.gltf")
    p = mesh.positions[mesh.faces[0]]
    # the front still faces +z after the mirror: counter-clockwise seen from +z
    assert np.cross(p[1] - p[0], p[2] - p[0])[2] > 0


def test_missing_normals_are_flat_as_the_specification_requires(tmp_path):
    bent = {"positions": np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 1]]),
            "indices": np.array([0, 1, 2, 2, 1, 3]), "material": "m"}
    meshfiles.write_gltf(tmp_path / "t.gltf", [bent], PLAIN)
    mesh = read_mesh_file(tmp_path / "t.gltf")
    assert len(mesh.positions) == 6                             # corners unshared
    np.testing.assert_allclose(mesh.normals[:3], [[0, 0, 1]] * 3, atol=1e-7)
    np.testing.assert_allclose(mesh.normals[3:], [[-1 / 3 ** 0.5, -1 / 3 ** 0.5, 1 / 3 ** 0.5]] * 3,
                               atol=1e-7)


def test_base_colour_is_ambient_and_diffuse_and_color_0_multiplies_it(tmp_path):
    coloured = {**TRIANGLE, "colors": np.array([[1.0, 0.5, 0.0]] * 3)}
    meshfiles.write_gltf(tmp_path / "t.gltf", [coloured], PLAIN)
    mesh = read_mesh_file(tmp_path / "t.gltf")
    assert mesh.materials[0]["diffuse"] == mesh.materials[0]["ambient"] == (0.2, 0.4, 0.6, 1.0)
    assert "specular" not in mesh.materials[0]             # the scene object's, as documented
    np.testing.assert_allclose(mesh.colors[:, :3], [[0.2, 0.2, 0.0]] * 3, atol=1e-7)
    assert mesh.color_material.mode == "ambient_and_diffuse"


def test_unlit_is_the_base_colour_and_emissive_strength_scales_emission(tmp_path):
    materials = {"m": {"pbrMetallicRoughness": {"baseColorFactor": [0.2, 0.4, 0.6, 1.0]},
                       "extensions": {"KHR_materials_unlit": {}}},
                 "e": {"emissiveFactor": [0.1, 0.2, 0.3],
                       "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 2.0}}}}
    meshfiles.write_gltf(tmp_path / "t.gltf", [TRIANGLE, {**TRIANGLE, "material": "e"}], materials)
    m, e = read_mesh_file(tmp_path / "t.gltf").materials
    assert m["emission"] == (0.2, 0.4, 0.6, 1.0) and m["diffuse"][:3] == m["ambient"][:3] == (0, 0, 0)
    assert m["specular"][:3] == (0, 0, 0)
    assert e["emission"] == pytest.approx((0.2, 0.4, 0.6, 1.0))


def test_strips_and_fans_follow_the_specification_s_order(tmp_path):
    quad = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]])
    meshfiles.write_gltf(tmp_path / "s.gltf", [{"positions": quad, "indices": np.arange(4),
                                               "material": "m", "mode": 5}], PLAIN)
    strip = read_mesh_file(tmp_path / "s.gltf")
    p = strip.positions[strip.faces]
    assert len(strip.faces) == 2 and all(np.cross(t[1] - t[0], t[2] - t[0])[2] > 0 for t in p)


def test_a_required_extension_refshade_cannot_read_is_an_error(tmp_path):
    meshfiles.write_gltf(tmp_path / "t.gltf", [TRIANGLE], PLAIN,
                         extra={"extensionsRequired": ["KHR_draco_mesh_compression"],
                                "extensionsUsed": ["KHR_draco_mesh_compression"]})
    with pytest.raises(refshade.SceneError, match="extensionsRequired: the file needs "
                                                  "KHR_draco_mesh_compression"):
        refshade.tessellate(scene_of(tmp_path / "t.gltf"))


GLTF_WARNINGS = [
    ({"extra": {"extensionsUsed": ["EXT_fancy"]}}, "t.gltf: extensionsUsed: extension EXT_fancy"),
    ({"extra": {"cameras": [{"type": "perspective"}]}}, "t.gltf: cameras (the scene file's camera"),
    ({"extra": {"animations": [{"channels": []}]}}, "t.gltf: animations: not used"),
    ({"extra": {"skins": [{"joints": [0]}]}}, "t.gltf: skins: not used"),
    ({"m": {"metallicFactor": 0.0}},
     "materials[0].pbrMetallicRoughness.metallicFactor: metallicFactor"),
    ({"m": {"roughnessFactor": 0.5}}, "materials[0].pbrMetallicRoughness.roughnessFactor"),
    ({"m": {"baseColorTexture": {"index": 0}}},
     "materials[0].pbrMetallicRoughness.baseColorTexture: texture maps"),
    ({"material": {"normalTexture": {"index": 0}}}, "materials[0].normalTexture: texture maps"),
    ({"material": {"alphaMode": "BLEND"}}, "materials[0].alphaMode: alphaMode (transparency"),
    ({"material": {"doubleSided": True}}, "materials[0].doubleSided: doubleSided"),
    ({"material": {"extensions": {"KHR_materials_clearcoat": {}}}},
     "materials[0].extensions.KHR_materials_clearcoat: material extension"),
    ({"node": {"camera": 0}}, "nodes[0].camera: cameras"),
    ({"node": {"extensions": {"KHR_lights_punctual": {"light": 0}}}}, "nodes[0].extensions: lights"),
    ({"primitive": {"mode": 1}}, "meshes[0].primitives[1].mode: points and lines (not drawn)"),
    ({"attributes": {"TEXCOORD_0": 0}},
     "meshes[0].primitives[0].attributes.TEXCOORD_0: attribute TEXCOORD"),
    ({"targets": [{"POSITION": 0}]}, "meshes[0].primitives[0].targets: morph targets"),
]


@pytest.mark.parametrize("change, expected", GLTF_WARNINGS,
                         ids=[e.split(": ")[-1][:30] for _, e in GLTF_WARNINGS])
def test_each_unused_gltf_thing_is_one_warning_naming_its_key(tmp_path, change, expected):
    import json

    material = {"pbrMetallicRoughness": {"baseColorFactor": [1, 1, 1, 1], **change.get("m", {})},
                **change.get("material", {})}
    primitives = [TRIANGLE] + ([{**TRIANGLE, "mode": 1}] if "primitive" in change else [])
    meshfiles.write_gltf(tmp_path / "t.gltf", primitives, {"m": material},
                         nodes=[{"mesh": 0, **change.get("node", {})}], extra=change.get("extra"))
    if "attributes" in change or "targets" in change:
        document = json.loads((tmp_path / "t.gltf").read_text())
        primitive = document["meshes"][0]["primitives"][0]
        primitive["attributes"].update(change.get("attributes", {}))
        if "targets" in change:
            primitive["targets"] = change["targets"]
        (tmp_path / "t.gltf").write_text(json.dumps(document))
    said = warnings_of(lambda: read_mesh_file(tmp_path / "t.gltf"))
    assert len(said) == 1 and expected in said[0] and said[0].startswith(str(tmp_path / "t.gltf")), said


@pytest.mark.parametrize("document, message", [
    ({"asset": {"version": "1.0"}}, "asset.version: refshade reads glTF 2.x"),
    ({"asset": {"version": "2.0"}, "nodes": [{"mesh": 3}], "scenes": [{"nodes": [0]}]},
     "nodes[0].mesh: no meshes[3]"),
    ({"asset": {"version": "2.0"}, "meshes": [{"primitives": [{"attributes": {}}]}],
      "nodes": [{"mesh": 0}]}, "meshes[0].primitives[0].attributes: no POSITION"),
    ({"asset": {"version": "2.0"}}, "no triangles in the default scene"),
])
def test_a_broken_gltf_names_the_key(tmp_path, document, message):
    import json

    (tmp_path / "t.gltf").write_text(json.dumps(document))
    with pytest.raises(refshade.SceneError, match=message.replace("[", r"\[").replace("]", r"\]")):
        refshade.tessellate(scene_of(tmp_path / "t.gltf"))


# -- the same model as OBJ and as glTF ---------------------------------------------------

def test_the_catalogue_files_are_the_tested_model(tmp_path):
    meshfiles.write_obj(meshfiles.two_material_model(), tmp_path)
    meshfiles.write_catalogue_gltf(tmp_path / "two-materials.gltf")
    for name in ("two-materials.obj", "two-materials.mtl", "two-materials.gltf"):
        assert (tmp_path / name).read_text() == (SCENES / "opengl" / "models" / name).read_text()


@pytest.mark.parametrize("method", ["flat", "gouraud", "phong"])
def test_the_model_as_obj_and_as_gltf_renders_the_same(tmp_path, method):
    # exact mapping: Ka = Kd = base colour, no specular (illum 1)
    exact = {name: {"Ka": m["Kd"], "Kd": m["Kd"], "Ks": (0.0, 0.0, 0.0), "Ns": 0, "illum": 1}
             for name, m in meshfiles.MATERIALS.items()}
    model = meshfiles.two_material_model()
    meshfiles.write_obj(model, tmp_path, materials=exact)
    meshfiles.write_gltf(tmp_path / "two-materials.gltf", meshfiles.gltf_primitives(model),
                         meshfiles.gltf_materials_of_mtl())
    # flat = GL_FLAT, lit per vertex: it needs the per-vertex normals to agree as well
    images = [refshade.to_8bit(refshade.render(scene_of(tmp_path / f"two-materials.{suffix}", method,
                                                        rotate="[[25, 0, 1, 0]]") if method != "flat"
                                               else scene_of(tmp_path / f"two-materials.{suffix}",
                                                             method)))
              for suffix in ("obj", "gltf")]
    difference = np.abs(images[0].astype(int) - images[1].astype(int))
    assert images[0].max() > 100
    # the glTF holds the smoothed normals as float32 (the OBJ's are computed in float64):
    # a rounding tie may fall the other way on a few pixels, never by more than one level
    assert difference.max() <= 1 and (difference == 0).mean() >= 0.999


# -- trimesh and arrays through the API ------------------------------------------------

@needs("trimesh")
def test_a_trimesh_object_renders_as_its_arrays_do():
    import trimesh

    ball = trimesh.creation.icosphere(subdivisions=2)
    common = {"image": {"width": 48, "height": 36}, "lights": [{}]}
    from_trimesh = refshade.render({**common, "objects": [{"shape": "mesh", "trimesh": ball}]})
    from_arrays = refshade.render({**common, "objects": [{"shape": "mesh", "positions": ball.vertices,
                                                         "faces": ball.faces}]})
    np.testing.assert_array_equal(from_trimesh, from_arrays)
    with pytest.raises(refshade.SceneError, match=r"objects\[0\]\.trimesh: must be a trimesh"):
        refshade.scene_from_dict({"objects": [{"shape": "mesh", "trimesh": "ball.obj"}]})
    with pytest.raises(refshade.SceneError, match=r"objects\[0\]\.positions: give either a trimesh"):
        refshade.scene_from_dict({"objects": [{"shape": "mesh", "trimesh": ball,
                                               "positions": ball.vertices}]})


@needs("trimesh")
def test_a_glb_and_a_gltf_with_an_external_buffer_read_as_trimesh_writes_them(tmp_path):
    import trimesh

    box = trimesh.creation.box(extents=(1.0, 2.0, 3.0))
    box.export(tmp_path / "box.glb")
    ours = quiet_read(tmp_path / "box.glb")
    assert len(ours.faces) == 12
    np.testing.assert_allclose(np.sort(ours.positions[ours.faces].reshape(-1, 3), axis=0),
                               np.sort(box.vertices[box.faces].reshape(-1, 3), axis=0), atol=1e-6)
    # the same triangle with its buffer in a .bin beside the .gltf (a relative uri)
    import base64
    import json

    meshfiles.write_gltf(tmp_path / "t.gltf", [TRIANGLE], PLAIN)
    document = json.loads((tmp_path / "t.gltf").read_text())
    data = base64.b64decode(document["buffers"][0]["uri"].split(",", 1)[1])
    (tmp_path / "t data.bin").write_bytes(data)
    document["buffers"][0]["uri"] = "t%20data.bin"
    (tmp_path / "external.gltf").write_text(json.dumps(document))
    np.testing.assert_array_equal(quiet_read(tmp_path / "external.gltf").positions,
                                  quiet_read(tmp_path / "t.gltf").positions)
    (tmp_path / "t data.bin").unlink()
    with pytest.raises(refshade.SceneError, match=r"buffers\[0\]\.uri: cannot read"):
        refshade.tessellate(scene_of(tmp_path / "external.gltf"))


def test_obj_text_as_exporters_write_it_crlf_tabs_comments_and_continuations(tmp_path):
    text = ("# exported\r\nv\t0 0 0\r\nv 1 0 0 # a comment\r\nv 0 1 0\r\n"
            "v 1 1 0\r\ng quad\r\no thing\r\nf 1 2 \\\r\n 4 3\r\n")
    (tmp_path / "q.obj").write_bytes(text.encode())
    mesh = quiet_read(tmp_path / "q.obj")
    assert len(mesh.faces) == 2
    np.testing.assert_allclose(mesh.positions[mesh.faces].reshape(-1, 3)[:, :2].tolist(),
                               [[0, 0], [1, 0], [1, 1], [0, 0], [1, 1], [0, 1]])


PLY_HEADER = ("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
              "property float z\n{vertex}element face 1\nproperty list uchar int vertex_indices\n"
              "{face}{extra}end_header\n0 0 0 {values}\n1 0 0 {values}\n0 1 0 {values}\n"
              "3 0 1 2{face_values}\n")
PLY_WARNINGS = [
    ({"vertex": "property float nx\nproperty float ny\nproperty float nz\n", "values": "0 0 1"},
     ":7: vertex normals (nx, ny, nz"),
    ({"vertex": "property float u\nproperty float v\n", "values": "0 0"}, ":7: texture coordinates"),
    ({"vertex": "property float quality\n", "values": "1"}, ":7: vertex property 'quality'"),
    ({"face": "property uchar red\n", "face_values": " 255"}, ":9: face property 'red'"),
    ({"extra": "element material 0\nproperty float shininess\n"}, ":9: element 'material'"),
]


@needs("trimesh")
@pytest.mark.parametrize("parts, expected", PLY_WARNINGS,
                         ids=[e.split(": ")[1][:24] for _, e in PLY_WARNINGS])
def test_each_unused_ply_property_is_one_warning_at_its_header_line(tmp_path, parts, expected):
    text = PLY_HEADER.format(**{"vertex": "", "face": "", "extra": "", "values": "",
                                "face_values": "", **parts})
    (tmp_path / "t.ply").write_text(text)
    said = warnings_of(lambda: read_mesh_file(tmp_path / "t.ply"))
    assert len(said) == 1 and f"t.ply{expected}" in said[0], said
    assert warnings_of(lambda: read_mesh_file(tmp_path / "t.ply")) == said     # the same, again


@needs("trimesh")
def test_a_plain_ply_says_nothing(tmp_path):
    (tmp_path / "t.ply").write_text(PLY_HEADER.format(vertex="", face="", extra="", values="",
                                                      face_values=""))
    assert warnings_of(lambda: read_mesh_file(tmp_path / "t.ply")) == []


@needs("trimesh")
def test_an_stl_s_facet_normals_are_one_warning(tmp_path):
    import trimesh

    trimesh.creation.box().export(tmp_path / "b.stl")
    said = warnings_of(lambda: read_mesh_file(tmp_path / "b.stl"))
    assert said == [f"{tmp_path / 'b.stl'}: facets: facet normals (refshade averages the faces' "
                    "normals): not used"]


@pytest.mark.filterwarnings("ignore::refshade.RefshadeWarning")
@pytest.mark.parametrize("model", ["obj-materials", "gltf-materials"])
def test_the_terms_of_a_model_file_s_materials_add_up_to_its_render(model):
    import dataclasses

    from refshade.verify.terms import term_images

    scene = refshade.load_scene(SCENES / "opengl" / f"{model}.toml")
    scene = dataclasses.replace(scene, image=dataclasses.replace(scene.image, background=(0, 0, 0)))
    scene = refshade._pipeline.with_overrides(scene, method="phong")
    whole = refshade.render(scene)
    terms = term_images(scene)
    assert "emission" not in terms                      # the files give no emission: no pixel lit
    specular = sum(image for name, image in terms.items() if name.endswith("specular"))
    diffuse = sum(image for name, image in terms.items() if name.endswith("diffuse"))
    assert specular.max() > 0.0 and specular.mean() < diffuse.mean()
    # the terms are separate sums before the clamp: where nothing saturates, they add up
    total = sum(terms.values())
    unsaturated = (total < 1.0) & (whole < 1.0)
    np.testing.assert_allclose(total[unsaturated], whole[unsaturated], atol=1e-12)


def _sphere(rings=12, segments=24):
    """A UV sphere's positions (float32 values, as a glTF holds them) and triangles."""
    t, p = np.meshgrid(np.linspace(0.1, np.pi - 0.1, rings), np.linspace(0, 2 * np.pi, segments,
                                                                          endpoint=False), indexing="ij")
    v = np.stack([np.sin(t) * np.cos(p), np.cos(t), np.sin(t) * np.sin(p)], -1).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(rings - 1), np.arange(segments), indexing="ij")
    a, b = i * segments + j, i * segments + (j + 1) % segments
    faces = np.concatenate([np.stack([a, a + segments, b], -1).reshape(-1, 3),
                            np.stack([b, a + segments, b + segments], -1).reshape(-1, 3)])
    return v.astype(np.float32).astype(np.float64), faces


def _sphere_obj(path, smoothing):
    """The sphere written as a scanned model is (no vn), with or without ``s 1``."""
    v, faces = _sphere()
    lines = [f"v {float(x)!r} {float(y)!r} {float(z)!r}" for x, y, z in v] + (["s 1"] if smoothing else [])
    path.write_text("\n".join(lines + [f"f {x + 1} {y + 1} {z + 1}" for x, y, z in faces]) + "\n")
    return path


def _normal_at_positions(mesh):
    order = np.lexsort(mesh.positions.T[::-1])
    return mesh.positions[order], mesh.normals[order]


def test_smooth_normals_on_a_faceted_obj_are_the_smooth_spheres(tmp_path):
    bare = _sphere_obj(tmp_path / "bare.obj", smoothing=False)
    smooth = _sphere_obj(tmp_path / "smooth.obj", smoothing=True)
    [averaged] = refshade.tessellate(scene_of(bare, normals="\"smooth\""))
    [grouped] = refshade.tessellate(scene_of(smooth))
    pa, na = _normal_at_positions(averaged)
    pg, ng = _normal_at_positions(grouped)
    assert np.array_equal(pa, pg) and np.abs(na - ng).max() < 1e-12


def test_smooth_and_flat_normals_on_a_gltf(tmp_path):
    """A glTF without NORMAL is flat (its specification); ``normals = "smooth"`` averages it
    as a smoothing group does, and ``"flat"`` replaces the normals a file gives."""
    v, faces = _sphere()
    meshfiles.write_gltf(tmp_path / "bare.gltf", [{"positions": v, "indices": faces.ravel(),
                                                   "material": "m"}], PLAIN)
    [averaged] = refshade.tessellate(scene_of(tmp_path / "bare.gltf", normals="\"smooth\""))
    [grouped] = refshade.tessellate(scene_of(_sphere_obj(tmp_path / "smooth.obj", smoothing=True)))
    pa, na = _normal_at_positions(averaged)
    pg, ng = _normal_at_positions(grouped)
    assert np.array_equal(pa, pg) and np.abs(na - ng).max() < 1e-12

    meshfiles.write_gltf(tmp_path / "given.gltf", [{"positions": v, "normals": v, "indices": faces.ravel(),
                                                    "material": "m"}], PLAIN)
    [flat] = refshade.tessellate(scene_of(tmp_path / "given.gltf", normals="\"flat\""))
    p = flat.positions[flat.faces]
    facet = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    facet /= np.linalg.norm(facet, axis=1, keepdims=True)
    assert np.abs(flat.normals[flat.faces] - facet[:, None]).max() < 1e-12
    [given] = refshade.tessellate(scene_of(tmp_path / "given.gltf"))
    pg, ng = _normal_at_positions(given)
    assert np.abs(ng - pg / np.linalg.norm(pg, axis=1, keepdims=True)).max() < 1e-6  # float32 file


def test_a_bare_obj_warns_once_naming_the_option(tmp_path):
    bare = _sphere_obj(tmp_path / "bare.obj", smoothing=False)
    said = warnings_of(lambda: refshade.tessellate(scene_of(bare)))
    assert len(said) == 1 and 'normals = "smooth"' in said[0] and "drawn faceted" in said[0]
    assert warnings_of(lambda: refshade.tessellate(scene_of(bare, normals="\"smooth\""))) == []


@pytest.mark.parametrize("crease, sharp", [(45.0, True), (180.0, False)])
def test_the_crease_angle_keeps_a_cubes_edges_sharp(tmp_path, crease, sharp):
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    lines = [f"v {x} {y} {z}" for x, y, z in corners]
    lines += [f"f {a + 1} {b + 1} {c + 1} {d + 1}" for a, b, c, d in quads]
    (tmp_path / "cube.obj").write_text("\n".join(lines) + "\n")
    [mesh] = refshade.tessellate(scene_of(tmp_path / "cube.obj", normals="\"smooth\"", crease_angle=crease))
    along_an_axis = (np.abs(mesh.normals).max(axis=1) > 1 - 1e-12).all()
    assert along_an_axis == sharp
    if not sharp:                     # averaged over the three faces at each corner
        assert np.allclose(np.abs(mesh.normals), 1 / np.sqrt(3))


def test_flat_normals_and_a_bad_mode_on_an_inline_mesh():
    tables = {"lights": [{}], "objects": [{"shape": "mesh", "normals": "flat",
              "positions": [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]],
              "faces": [[0, 1, 2], [0, 3, 1]]}]}
    [mesh] = refshade.tessellate(refshade.scene_from_dict(tables))
    assert len(mesh.positions) == 6 and np.allclose(mesh.normals[:3], [0, 0, 1])
    tables["objects"][0]["normals"] = "smoothed"
    with pytest.raises(refshade.SceneError,
                       match=r"objects\[0\]\.normals: must be one of file, smooth, flat"):
        refshade.scene_from_dict(tables)
