"""``refshade export``: the files another renderer reads, the glTF read back by trimesh, and
the render overrides of ``check`` and manifests."""

import json
import warnings
from pathlib import Path

import numpy as np
import pytest

import refshade
from refshade.tools.check import check_image
from refshade.tools.export import FILES, MESH_ARRAYS, export

from helpers import needs, one_error_line, run

SCENES = Path(__file__).resolve().parents[2] / "scenes"


def _mesh(folder):
    header = json.loads((folder / "mesh.json").read_text())
    raw = (folder / "mesh.bin").read_bytes()
    arrays = {}
    for entry in header["arrays"]:
        part = raw[entry["offset"]:entry["offset"] + entry["bytes"]]
        arrays[entry["name"]] = np.frombuffer(part, dtype="<" + {"float32": "f4", "uint32": "u4"}
                                              [entry["dtype"]]).reshape(entry["shape"])
    return header, arrays, len(raw)


def test_the_export_holds_every_file_and_the_mesh_as_its_header_says(tmp_path):
    scene = refshade.load_scene(SCENES / "check" / "die.toml")
    written = export(scene, tmp_path / "die", method="gouraud")
    assert sorted(p.name for p in written) == sorted(FILES)
    assert all(p.is_file() for p in written)
    header, arrays, size = _mesh(tmp_path / "die")
    assert size == sum(e["bytes"] for e in header["arrays"])          # nothing left over
    meshes = refshade.tessellate(scene)
    positions = np.concatenate([m.positions for m in meshes])
    # float32 holds the world positions to its own rounding (2^-24 relative)
    assert np.allclose(arrays["positions"], positions, rtol=1e-6, atol=1e-6)
    assert header["vertices"] == len(positions)
    assert [e["name"] for e in header["arrays"]] == [n for n, _, _ in MESH_ARRAYS if n in arrays]
    lit = np.load(tmp_path / "die" / "vertices.npy")
    assert lit.shape == (len(positions), 2, 3)
    state = json.loads((tmp_path / "die" / "scene.json").read_text())
    assert state["shade_model"] == "smooth" and state["not_expressible"] == []
    calls = (tmp_path / "die" / "gl.txt").read_text().splitlines()
    assert calls[1].startswith("viewport 0 0 ") and calls[-1].startswith("mesh mesh.bin ")
    assert (tmp_path / "die" / "reference.png").read_bytes()[24] == 16       # IHDR bit depth


def test_what_fixed_function_cannot_draw_is_said():
    from refshade.tools.export import fixed_function, not_expressible

    highlight = refshade.load_scene(SCENES / "stiff" / "highlight.toml")     # shininess 1000
    assert any("128" in r for r in not_expressible(highlight))
    assert fixed_function(highlight) is None
    phong = refshade.load_scene(SCENES / "check" / "sphere-two-lights.toml")
    assert fixed_function(phong) == {"method": "gouraud", "specular": "blinn"}


def test_export_leaves_a_users_folder_alone(tmp_path, capsys):
    theirs = tmp_path / "mine"
    theirs.mkdir()
    (theirs / "notes.txt").write_text("mine")
    rc, _, err = run(capsys, "export", SCENES / "check" / "die.toml", "-o", theirs)
    assert rc == 2 and "notes.txt" in one_error_line(err)
    assert sorted(p.name for p in theirs.iterdir()) == ["notes.txt"]


@needs("trimesh")
@pytest.mark.parametrize("name", ["check/die", "opengl/two-side", "opengl/face-materials"])
def test_the_gltf_read_by_trimesh_renders_the_same_image(tmp_path, name):
    import trimesh

    scene = refshade.load_scene(SCENES / f"{name}.toml")
    export(scene, tmp_path / "x")
    document = json.loads((tmp_path / "x" / "scene.gltf").read_text())
    with warnings.catch_warnings():
        warnings.simplefilter("error")             # read without a warning
        loaded = trimesh.load(tmp_path / "x" / "scene.gltf", process=False, force="scene")
    primitives = document["meshes"][0]["primitives"]
    geometries = list(loaded.geometry.values())
    assert len(geometries) == len(primitives)
    objects = []
    for primitive, geometry in zip(primitives, geometries):
        material = document["materials"][primitive["material"]]["extras"]["refshade"]
        obj = {"shape": "mesh", "positions": np.asarray(geometry.vertices).tolist(),
               "faces": np.asarray(geometry.faces).tolist(),
               "normals": np.asarray(geometry.vertex_normals).tolist(),
               "material": material["front"], "back_material": material["back"]}
        objects.append(obj)
    tables = {"image": {"width": scene.image.width, "height": scene.image.height,
                        "background": list(scene.image.background)},
              "camera": {k: getattr(scene.camera, k) for k in ("eye", "target", "up", "fovy",
                                                                "near", "far")},
              "shading": {"method": scene.shading.method, "specular": scene.shading.specular,
                          "supersample": scene.shading.supersample, "flat": scene.shading.flat,
                          "cull": scene.shading.cull},
              "light_model": {"ambient": list(scene.light_model.ambient),
                              "local_viewer": scene.light_model.local_viewer,
                              "two_side": scene.light_model.two_side},
              "lights": [{k: list(v) if isinstance(v, tuple) else v for k, v in
                          vars(light.resolved(i)).items()} for i, light in enumerate(scene.lights)],
              "objects": objects}
    again = refshade.scene_from_dict(tables)
    verdict = check_image(scene, refshade.to_8bit(refshade.render(again)), strict=True,
                          diagnose=False)
    # float32 positions move an edge by ~1e-7 pixel: the same image to 8-bit rounding
    assert verdict.passed and verdict.max_levels <= 1.0, verdict.report()


def test_check_takes_the_render_overrides(tmp_path, capsys):
    scene = SCENES / "check" / "sphere-two-lights.toml"
    image = tmp_path / "gouraud.png"
    refshade.save_image(refshade.render(scene, method="gouraud"), image)
    rc, out, _ = run(capsys, "check", scene, image, "--method", "gouraud", "--no-diff")
    assert rc == 0, out
    rc, out, _ = run(capsys, "check", scene, image, "--no-diff")       # the scene's Phong
    assert rc == 1 and "per-vertex-lighting" in out


def test_a_manifest_takes_the_render_overrides_and_names_a_bad_one(tmp_path, capsys):
    scene = SCENES / "check" / "sphere-two-lights.toml"
    refshade.save_image(refshade.render(scene, method="gouraud"), tmp_path / "g.png")
    manifest = tmp_path / "cases.toml"
    manifest.write_text(f'[[case]]\nscene = "{scene}"\nimage = "g.png"\nmethod = "gouraud"\n')
    rc, out, _ = run(capsys, "check", "--manifest", manifest, "-q")
    assert rc == 0, out
    manifest.write_text(f'[[case]]\nscene = "{scene}"\nimage = "g.png"\nmethod = "gooraud"\n')
    rc, _, err = run(capsys, "check", "--manifest", manifest)
    assert rc == 2 and "case[0].method" in one_error_line(err)


@pytest.mark.parametrize("name", ["check/die", "opengl/face-materials", "check/sphere-two-lights"])
def test_the_gltf_read_by_refshades_own_reader_renders_the_same_image(tmp_path, name):
    """The front materials come back from ``extras`` exactly (a back material and a
    colour-material mode are the scene object's, as for any mesh file)."""
    import tomllib

    scene = refshade.load_scene(SCENES / f"{name}.toml")
    export(scene, tmp_path / "x")
    tables = tomllib.loads((SCENES / f"{name}.toml").read_text())
    tables["objects"] = [{"shape": "mesh", "path": "scene.gltf"}]
    with warnings.catch_warnings(record=True) as said:
        warnings.simplefilter("always")
        again = refshade.scene_from_dict(tables, source=str(tmp_path / "x" / "scene.toml"))
        image = refshade.render(again)
    # the one thing a mesh file's reader leaves: the export's camera and lights (the scene
    # file's own are used)
    told = [str(w.message) for w in said]
    assert len(told) == 2 and "cameras (the scene file's camera is used)" in told[0] \
        and "lights (the scene file's lights are used)" in told[1], told
    verdict = check_image(scene, refshade.to_8bit(image), strict=True, diagnose=False)
    assert verdict.passed and verdict.max_levels <= 1.0, verdict.report()


def test_a_hostile_refshade_material_in_a_gltf_is_one_error(tmp_path):
    from refshade.meshfiles import MeshFileError
    from refshade.meshfiles.gltf import _refshade_material

    bad = {"extras": {"refshade": {"front": {"ambient": [1, 2], "diffuse": [0, 0, 0],
                                             "specular": [0, 0, 0], "emission": [0, 0, 0],
                                             "shininess": 1}}}}
    with pytest.raises(MeshFileError, match=r"materials\[0\]\.extras\.refshade\.front\.ambient"):
        _refshade_material(bad, "materials[0]")


@needs("jinja2")
def test_the_report_takes_the_render_overrides(tmp_path, capsys):
    rc, _, err = run(capsys, "report", SCENES / "check" / "spot-card.toml", "--no-peers",
                     "--method", "gouraud", "--size", "80x60", "-o", tmp_path / "report", "-q")
    assert rc == 0, err
    page = (tmp_path / "report" / "check-spot-card.html").read_text()
    assert "gouraud" in page
    assert refshade.load_image(tmp_path / "report" / "check-spot-card.png").shape[:2] == (60, 80)


def _gltf(tmp_path, scene, **overrides):
    export(scene, tmp_path / "g", **overrides)
    return json.loads((tmp_path / "g" / "scene.gltf").read_text())


@needs("trimesh")
@pytest.mark.parametrize("name", ["check/die", "opengl/orthographic"])
def test_the_gltf_camera_is_the_scenes_as_trimesh_reads_it(tmp_path, name):
    import trimesh

    scene = refshade.load_scene(SCENES / f"{name}.toml")
    document = _gltf(tmp_path, scene)
    camera = document["cameras"][0]
    view = np.asarray(refshade.matrices(scene)["view"])
    node = next(n for n in document["nodes"] if "camera" in n)
    # the camera node's matrix is camera-to-world: the inverse of the view (float64 JSON)
    np.testing.assert_allclose(np.reshape(node["matrix"], (4, 4)).T, np.linalg.inv(view),
                               atol=1e-12)
    if scene.camera.orthographic:                 # trimesh reads perspective cameras only
        assert camera["orthographic"]["ymag"] == pytest.approx(scene.camera.height / 2)
        assert camera["orthographic"]["xmag"] == pytest.approx(
            scene.camera.height / 2 * scene.image.width / scene.image.height)
    else:
        loaded = trimesh.load(tmp_path / "g" / "scene.gltf", process=False, force="scene")
        np.testing.assert_allclose(loaded.camera_transform, np.linalg.inv(view), atol=1e-12)
        assert loaded.camera.fov[1] == pytest.approx(scene.camera.fovy)
        assert camera["perspective"]["aspectRatio"] == scene.image.width / scene.image.height


def _light_nodes(document):
    lights = document["extensions"]["KHR_lights_punctual"]["lights"]
    for node in document["nodes"]:
        if "extensions" in node:
            matrix = np.asarray(node.get("matrix", np.eye(4).ravel())).reshape(4, 4).T  # column-major
            yield lights[node["extensions"]["KHR_lights_punctual"]["light"]], matrix


@pytest.mark.parametrize("name", ["check/die", "opengl/spot", "stiff/degenerate"])
def test_the_gltf_lights_are_the_scenes_glLights(tmp_path, name):
    scene = refshade.load_scene(SCENES / f"{name}.toml")
    document = _gltf(tmp_path, scene)
    assert document["extensionsUsed"] == ["KHR_lights_punctual"]
    found = list(_light_nodes(document))
    assert len(found) == len(scene.lights)
    for i, (entry, matrix) in enumerate(found):
        gl = scene.lights[i].resolved(i)
        position, pointing = np.asarray(gl.position), matrix @ [0.0, 0.0, -1.0, 0.0]
        np.testing.assert_allclose(matrix[:3, :3] @ matrix[:3, :3].T, np.eye(3), atol=1e-12)
        if position[3] == 0:
            assert entry["type"] == "directional"       # shines from the position's direction
            np.testing.assert_allclose(pointing[:3], -position[:3] / np.linalg.norm(position[:3]),
                                       atol=1e-12)
        else:
            np.testing.assert_allclose(matrix[:3, 3], position[:3] / position[3], atol=1e-12)
            if gl.spot_cutoff != 180:
                assert entry["type"] == "spot"
                s = np.asarray(gl.spot_direction)
                np.testing.assert_allclose(pointing[:3], s / np.linalg.norm(s), atol=1e-12)
                assert entry["spot"]["outerConeAngle"] == pytest.approx(np.radians(gl.spot_cutoff))
        # glTF's Lambert reflects albedo / pi of color x intensity; GL's reflects d_cm x d_cl
        k = 1.0 if position[3] == 0 else sum(gl.attenuation)
        np.testing.assert_allclose(np.asarray(entry["color"]) * entry["intensity"] / np.pi,
                                   np.asarray(gl.diffuse[:3]) / k, atol=1e-12)


def _quad(cull="none", two_side=False, facing=1.0):
    """One square at z = 0 seen by a camera on +z; ``facing = -1`` turns its front away."""
    faces = [[0, 1, 2], [0, 2, 3]] if facing > 0 else [[0, 2, 1], [0, 3, 2]]
    return refshade.scene_from_dict({
        "image": {"width": 32, "height": 24}, "camera": {"eye": [0, 0, 3], "target": [0, 0, 0]},
        "shading": {"method": "gouraud", "cull": cull},
        "light_model": {"two_side": two_side},
        "lights": [{"position": [0, 0, 1, 0]}],
        "objects": [{"shape": "mesh", "positions": [[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]],
                     "faces": faces, "normals": [[0, 0, facing]] * 4}]})


@pytest.mark.parametrize("cull, two_side, facing, double", [
    ("none", False, 1.0, False),       # only fronts shown: nothing to draw from behind
    ("none", False, -1.0, True),       # its back shown and not culled
    ("back", False, -1.0, False),      # culled: GL draws nothing of it
    ("back", True, -1.0, False),
    ("none", True, 1.0, True),         # two-sided lighting asks for both sides
])
def test_double_sided_only_where_gl_draws_back_faces(tmp_path, cull, two_side, facing, double):
    document = _gltf(tmp_path, _quad(cull, two_side, facing))
    assert [m["doubleSided"] for m in document["materials"]] == [double]
    lost = " ".join(document["extras"]["not_expressible"])
    assert ("one-sided lighting of visible back faces" in lost) == (double and not two_side)


def test_the_scene_json_names_the_lights_world_space_and_keeps_the_old_name(tmp_path):
    scene = refshade.load_scene(SCENES / "check" / "die.toml")
    export(scene, tmp_path / "x")
    state = json.loads((tmp_path / "x" / "scene.json").read_text())
    for i, light in enumerate(state["lights"]):
        assert light["world_space"]["position"] == list(scene.lights[i].resolved(i).position)
        assert light["after_view"] == light["world_space"]          # deprecated, same values
    assert "lights[].after_view" in state["deprecated"]


def test_a_directional_light_of_no_direction_is_a_dark_gltf_light_not_nan(tmp_path):
    scene = refshade.scene_from_dict({
        "image": {"width": 16, "height": 12}, "lights": [{"position": [0, 0, 0, 0]}],
        "objects": [{"shape": "sphere"}]})
    document = _gltf(tmp_path, scene)                       # strict JSON: no NaN anywhere
    light = document["extensions"]["KHR_lights_punctual"]["lights"][0]
    assert light["type"] == "directional" and light["intensity"] == 0.0
    assert any("direction (0, 0, 0)" in line for line in document["extras"]["not_expressible"])


VALIDATOR = Path(__file__).resolve().parents[2] / "examples" / "webgl"


def test_every_exported_gltf_passes_khronos_validator(tmp_path):
    """The catalogue's glTF (camera, KHR_lights_punctual, materials, buffers) and the
    corner cases (back faces, a light of no direction) are valid glTF 2.0 for Khronos's own
    validator: no error, no warning."""
    import shutil
    import subprocess

    from refshade.tools.export import catalogue

    if shutil.which("node") is None or not (VALIDATOR / "node_modules" / "gltf-validator").is_dir():
        pytest.skip("needs node and gltf-validator (./setup.sh runs npm ci in examples/webgl)")
    scenes = [refshade.load_scene(p) for p in catalogue()]
    scenes += [_quad("none", False, -1.0), _quad("back", True, 1.0), refshade.scene_from_dict({
        "image": {"width": 16, "height": 12}, "lights": [{"position": [0, 0, 0, 0]}],
        "objects": [{"shape": "sphere"}]})]
    files = []
    for i, scene in enumerate(scenes):
        export(scene, tmp_path / f"e{i}", width=32, height=24)
        files.append(str(tmp_path / f"e{i}" / "scene.gltf"))
    done = subprocess.run(["node", str(VALIDATOR / "validate-gltf.mjs"), *files],
                          capture_output=True, text=True, timeout=300, check=True)
    reports = [json.loads(line) for line in done.stdout.splitlines()]
    assert len(reports) == len(files)
    bad = [r for r in reports if r["errors"] or r["warnings"]]
    assert not bad, bad
    # zero normals (four catalogue scenes) are written as unit ones, and said so
    lost = json.loads((tmp_path / "e0" / "scene.gltf").read_text())["extras"]["not_expressible"]
    assert not any("without a normal" in line for line in lost)         # the die has none
