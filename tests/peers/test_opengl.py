"""Cross-check against Mesa's fixed-function OpenGL (OSMesa): one level in 255.

Bounds (issue "to one level in 255"): at most 1 level of difference on at least
99.9 % of the pixels both renderers cover, at most 3 levels anywhere, at most
0.5 % of covered pixels covered by one renderer only. One level is what 8-bit
rounding of two float computations of the same value can differ by (Mesa
lights in float32, refshade in float64). Coverage ties (a sample within one
1/256-pixel snapping step of an edge, given by Mesa to the triangle across the
edge) are counted apart and limited to 0.1 % of pixels.
"""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

import refshade
from refshade.peers import opengl
from refshade.peers.compare import HEADER
from refshade.peers.opengl import compare_opengl, like_for_like

REASON = opengl.unavailable()
pytestmark = [pytest.mark.peers, pytest.mark.skipif(REASON is not None, reason=f"{REASON}")]

SCENES = Path(__file__).resolve().parents[2] / "scenes"
CATALOGUE = sorted((SCENES / "opengl").glob("*.toml")) + [SCENES / "die.toml",
                                                           SCENES / "die-colored.toml"]


def check(scene):
    results = compare_opengl(scene)
    print("\n" + HEADER + "\n" + "\n".join(r.row() for r in results))
    for r in results:
        assert r.both > 500, "the scene must actually cover something"
        assert r.passes(), r.row()
        # every one-level difference is a rounding tie: refshade's value within 1/100 of a
        # level of k + 1/2, where Mesa's float32 arithmetic may round the other way
        assert r.off_tie_one_level == 0, r.row()


@pytest.mark.parametrize("path", CATALOGUE, ids=[p.stem for p in CATALOGUE])
def test_catalogue_scene_agrees_with_mesa(path):
    check(refshade.load_scene(path))


def test_catalogue_exercises_every_opengl_feature():
    scenes = [refshade.load_scene(p) for p in CATALOGUE]
    lights = [l for s in scenes for l in s.lights]
    objects = [o for s in scenes for o in s.objects]
    assert any(l.position[3] == 0 for l in lights) and any(l.position[3] == 1 for l in lights)
    assert any(l.is_spot and l.spot_exponent > 0 for l in lights)
    assert any(l.linear_attenuation and l.quadratic_attenuation and l.constant_attenuation != 1
               for l in lights)
    assert any(any(l.ambient[:3]) for l in lights)
    assert any(len(s.lights) == 8 for s in scenes)
    assert any(s.light_model.local_viewer for s in scenes)
    assert any(s.light_model.two_side for s in scenes)
    assert any(s.shading.cull != "none" for s in scenes)
    assert {o.color_material.mode for o in objects if o.color_material} >= {
        "ambient_and_diffuse", "emission", "specular"}
    assert any(o.material.emission[:3] != (0, 0, 0) for o in objects)


def random_scene(g: np.random.Generator) -> refshade.Scene:
    def colour(scale=1.0):
        return [float(x) for x in g.uniform(0, scale, 3)] + [1.0]

    lights = []
    for _ in range(int(g.integers(1, 4))):
        positional = bool(g.integers(0, 2))
        position = [float(x) for x in g.uniform(-3, 3, 3)] + [1.0 if positional else 0.0]
        light = {"position": position, "ambient": colour(0.2), "diffuse": colour(),
                 "specular": colour()}
        if positional:
            light.update(constant_attenuation=float(g.uniform(0.2, 1.5)),
                         linear_attenuation=float(g.uniform(0, 0.5)),
                         quadratic_attenuation=float(g.uniform(0, 0.3)))
            if g.uniform() < 0.5:
                light.update(spot_direction=[float(x) for x in -np.array(position[:3])
                                             + g.normal(0, 0.5, 3)],
                             spot_cutoff=float(g.uniform(10, 90)),
                             spot_exponent=float(g.uniform(0, 128)))
        lights.append(light)
    material = {"ambient": colour(), "diffuse": colour(), "specular": colour(),
                "emission": colour(0.1), "shininess": float(g.uniform(0.5, 128))}
    shape = [{"shape": "sphere", "segments": 32, "rings": 16},
             {"shape": "cube", "subdivisions": 6},
             {"shape": "die", "subdivisions": 3}][int(g.integers(0, 3))]
    return refshade.scene_from_dict({
        "name": "random",
        "image": {"width": 96, "height": 72},
        "camera": {"eye": [float(x) for x in g.uniform(-1, 1, 3) + [0, 0, 4]], "fovy": 50.0},
        "light_model": {"ambient": colour(0.3), "local_viewer": bool(g.integers(0, 2)),
                        "two_side": bool(g.integers(0, 2))},
        "lights": lights,
        "objects": [{**shape, "material": material, "back_material": {"diffuse": colour()},
                     "rotate": [[float(g.uniform(0, 360)), *map(float, g.normal(size=3))]]}],
    })


@pytest.mark.parametrize("seed", range(24))
def test_random_lights_and_materials_agree_with_mesa(seed):
    check(random_scene(np.random.default_rng(1000 + seed)))


def _quad(material, lights, **extra):
    return refshade.scene_from_dict({
        "name": "quad", "image": {"width": 64, "height": 64},
        "camera": {"eye": [0.0, 0.0, 5.0], "fovy": 40.0},
        "light_model": {"ambient": [0.0, 0.0, 0.0]}, "lights": lights,
        "objects": [{"shape": "cube", "size": 2.0, "subdivisions": 8, "scale": [1.0, 1.0, 0.001],
                     "material": material}], **extra})


def test_shininess_above_128_is_not_applicable():
    scene = _quad({"specular": [1, 1, 1], "shininess": 1000.0}, [{}])
    assert "128" in opengl.PEER.can_render(scene, "gouraud")
    with pytest.raises(RuntimeError, match="128"):
        opengl.PEER.render(scene, "gouraud")
    assert np.all(np.isfinite(refshade.render(scene)))        # refshade itself renders it


def test_spot_cone_boundary_is_the_only_difference():
    """Points exactly on a 90 degree cone: inside by the spec (refshade), outside for Mesa."""
    light = {"position": [0.0, 0.0, 0.0, 1.0], "spot_direction": [0.0, 0.0, -1.0],
             "spot_cutoff": 90.0, "ambient": [0.5, 0.5, 0.5], "diffuse": [0, 0, 0],
             "specular": [0, 0, 0]}
    flat_plane = refshade.scene_from_dict({
        "name": "cone", "image": {"width": 64, "height": 64},
        "camera": {"eye": [0.0, 0.0, 5.0], "fovy": 40.0},
        "lights": [light],
        "objects": [{"shape": "mesh", "positions": [[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]],
                     "faces": [[0, 1, 2], [0, 2, 3]]}]})
    [ours] = compare_opengl(flat_plane, methods=("gouraud",))
    gl = opengl.PEER.render(like_for_like(flat_plane, "gouraud"), "gouraud")
    image = refshade.to_8bit(refshade.render(flat_plane, method="gouraud", supersample=1))
    covered = gl.covered
    # refshade: global ambient 0.2*0.2 + the light's ambient 0.5*0.2 (the vertices are inside)
    assert np.all(image[covered] == round(0.14 * 255))
    assert np.all(gl.image[covered] == round(0.04 * 255))     # Mesa: outside, no light ambient
    # and with the vertices just outside the cone, both agree
    outside = dataclasses.replace(flat_plane, lights=(dataclasses.replace(
        flat_plane.lights[0], spot_cutoff=89.99),))
    [agreement] = compare_opengl(outside, methods=("gouraud",))
    assert agreement.passes() and not ours.passes()


def test_mesa_shininess_zero_with_attenuation_is_the_known_deviation():
    """Mesa 22.3 turns a shininess-0 specular into (n.l)^(n.l) when attenuation is on.

    ffvertex_prog.c, material_shininess_is_zero: ``dots`` gets DP3(normal, VP) in
    all four components, then LIT with attenuation reads y as n.h and w as the
    exponent. The specification gives the full product s_cm s_cl wherever n.l > 0.
    """
    light = {"position": [0.5, 0.8, 1.5, 1.0], "constant_attenuation": 0.0,
             "quadratic_attenuation": 0.25, "diffuse": [0, 0, 0], "specular": [0.5, 0.5, 0.5]}
    material = {"ambient": [0, 0, 0], "diffuse": [0, 0, 0], "specular": [1, 1, 1], "shininess": 0.0}
    scene = _quad(material, [light])
    gl = opengl.PEER.render(like_for_like(scene, "gouraud"), "gouraud")
    ours = refshade.to_8bit(refshade.render(scene, method="gouraud", supersample=1))
    assert np.abs(ours[gl.covered].astype(int) - gl.image[gl.covered]).max() > 3
    # Mesa's value predicted per vertex, att * s_cm s_cl * (n.l)^(n.l), drawn by refshade as
    # the emission of an unlit mesh so that refshade's rasteriser does the interpolation
    mesh = refshade.tessellate(scene)[0]
    to_light = np.array(light["position"][:3]) - mesh.positions
    d = np.linalg.norm(to_light, axis=1)
    n_dot_l = np.maximum(np.sum(mesh.normals * to_light, axis=1) / d, 0)
    predicted = 0.5 / (0.25 * d**2) * n_dot_l ** n_dot_l
    colours = np.repeat(predicted[:, None], 3, axis=1)
    prediction = refshade.scene_from_dict({
        "image": {"width": 64, "height": 64}, "camera": {"eye": [0.0, 0.0, 5.0], "fovy": 40.0},
        "light_model": {"ambient": [0, 0, 0]},
        "objects": [{"shape": "mesh", "positions": mesh.positions.tolist(), "faces": mesh.faces.tolist(),
                     "normals": mesh.normals.tolist(), "colors": colours.tolist(),
                     "material": {"ambient": [0, 0, 0], "diffuse": [0, 0, 0]},
                     "color_material": {"mode": "emission"}}]})
    predicted_image = refshade.to_8bit(refshade.render(prediction, method="gouraud", supersample=1))
    assert np.abs(predicted_image[gl.covered].astype(int) - gl.image[gl.covered]).max() <= 1


def test_cli_compare_prints_the_table(tmp_path):
    import subprocess
    import sys

    result = subprocess.run([sys.executable, "-m", "refshade", "compare",
                             str(SCENES / "opengl" / "spot.toml"), "--with", "opengl"],
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    rows = [l.split() for l in result.stdout.splitlines() if not l.startswith("(")]
    assert [r[:4] for r in rows] == [["spot", "opengl", "gouraud", "pass"],
                                     ["spot", "opengl", "flat", "pass"]]
    shiny = tmp_path / "shiny.toml"
    shiny.write_text('[image]\nwidth = 32\nheight = 32\n[[lights]]\n[[objects]]\nshape = "sphere"\n'
                     "[objects.material]\nspecular = [1, 1, 1]\nshininess = 800.0\n")
    result = subprocess.run([sys.executable, "-m", "refshade", "compare", str(shiny),
                             "--with", "opengl"], capture_output=True, text=True)
    assert result.returncode == 0 and result.stdout.count(" n/a ") == 2
    assert "128" in result.stdout


def test_matrices_are_the_ones_mesa_builds_from_the_glu_calls():
    """``refshade matrices`` against Mesa's own gluLookAt / gluPerspective / glTranslate /
    glRotate / glScale and the eye-space light position it stores (glGetLightfv)."""
    import ctypes

    from OpenGL import GL, GLU, osmesa

    scene = refshade.scene_from_dict({
        "image": {"width": 80, "height": 50},
        "camera": {"eye": [3.0, 2.0, 4.0], "target": [0.5, -0.2, 0.1], "up": [0.1, 1.0, 0.0],
                   "fovy": 42.0, "near": 0.7, "far": 30.0},
        "lights": [{"position": [1.0, 5.0, 2.0, 1.0]}],
        "objects": [{"shape": "cube", "translate": [0.5, 0.0, -0.5],
                     "rotate": [[30, 0, 1, 0], [-20, 1, 0, 1]], "scale": [1.0, 0.5, 2.0]}]})
    m = refshade.matrices(scene)
    context = osmesa.OSMesaCreateContextExt(osmesa.OSMESA_RGBA, 24, 0, 0, None)
    buffer = (ctypes.c_ubyte * 4)()
    try:
        assert osmesa.OSMesaMakeCurrent(context, buffer, GL.GL_UNSIGNED_BYTE, 1, 1)
        cam = scene.camera
        GL.glMatrixMode(GL.GL_PROJECTION)
        GL.glLoadIdentity()
        GLU.gluPerspective(cam.fovy, 80 / 50, cam.near, cam.far)
        projection = np.asarray(GL.glGetDoublev(GL.GL_PROJECTION_MATRIX)).reshape(4, 4).T
        GL.glMatrixMode(GL.GL_MODELVIEW)
        GL.glLoadIdentity()
        GLU.gluLookAt(*cam.eye, *cam.target, *cam.up)
        view = np.asarray(GL.glGetDoublev(GL.GL_MODELVIEW_MATRIX)).reshape(4, 4).T
        GL.glLightfv(GL.GL_LIGHT0, GL.GL_POSITION, scene.lights[0].position)
        light = np.asarray(GL.glGetLightfv(GL.GL_LIGHT0, GL.GL_POSITION))
        obj = scene.objects[0]
        GL.glTranslated(*obj.translate)
        for angle, *axis in obj.rotate:
            GL.glRotated(angle, *axis)
        GL.glScaled(*obj.scale)
        model_view = np.asarray(GL.glGetDoublev(GL.GL_MODELVIEW_MATRIX)).reshape(4, 4).T
    finally:
        osmesa.OSMesaDestroyContext(context)
    # Mesa builds GLU's matrices in double but stores GL matrices in float32: 1e-6 relative
    assert np.allclose(m["projection"], projection, rtol=1e-6, atol=1e-6)
    assert np.allclose(m["view"], view, rtol=1e-6, atol=1e-6)
    assert np.allclose(m["objects"][0]["model_view"], model_view, rtol=1e-6, atol=1e-6)
    assert np.allclose(m["lights"][0]["position"], light, rtol=1e-6, atol=1e-5)


def test_the_orthographic_projection_is_mesa_s_glortho():
    import ctypes

    from OpenGL import GL, osmesa

    camera = refshade.Camera(projection="orthographic", height=3.2, near=1.0, far=20.0)
    context = osmesa.OSMesaCreateContextExt(osmesa.OSMESA_RGBA, 24, 0, 0, None)
    buffer = (ctypes.c_ubyte * 4)()
    try:
        assert osmesa.OSMesaMakeCurrent(context, buffer, GL.GL_UNSIGNED_BYTE, 1, 1)
        GL.glMatrixMode(GL.GL_PROJECTION)
        GL.glLoadIdentity()
        GL.glOrtho(-1.6 * 4 / 3, 1.6 * 4 / 3, -1.6, 1.6, 1.0, 20.0)
        mesa = np.asarray(GL.glGetDoublev(GL.GL_PROJECTION_MATRIX)).reshape(4, 4).T
    finally:
        osmesa.OSMesaDestroyContext(context)
    assert np.allclose(camera.projection_matrix(4 / 3), mesa, rtol=1e-6, atol=1e-7)  # float32


def test_mesa_has_no_colour_index_visual_so_no_peer_draws_colour_index_lighting():
    # the fact behind the peers' n/a: an OSMesa context asked for GL_COLOR_INDEX is made but
    # cannot be made current, and an RGBA context is not in index mode
    import ctypes

    from OpenGL import GL, osmesa

    buffer = (ctypes.c_ubyte * (8 * 8 * 4))()
    indexed = osmesa.OSMesaCreateContextExt(GL.GL_COLOR_INDEX, 24, 0, 0, None)
    try:
        assert not osmesa.OSMesaMakeCurrent(indexed, buffer, GL.GL_UNSIGNED_BYTE, 8, 8)
    finally:
        if ctypes.cast(indexed, ctypes.c_void_p).value:
            osmesa.OSMesaDestroyContext(indexed)
    rgba = osmesa.OSMesaCreateContextExt(osmesa.OSMESA_RGBA, 24, 0, 0, None)
    try:
        assert osmesa.OSMesaMakeCurrent(rgba, buffer, GL.GL_UNSIGNED_BYTE, 8, 8)
        assert not GL.glGetBooleanv(GL.GL_INDEX_MODE) and GL.glGetIntegerv(GL.GL_INDEX_BITS) == 0
    finally:
        osmesa.OSMesaDestroyContext(rgba)
    scene = refshade.scene_from_dict({"shading": {"color_mode": "index"}, "lights": [{}],
                                      "objects": [{"shape": "sphere"}]})
    from refshade.peers import PEERS, get_peer

    native = {"opengl": "gouraud", "pyrender": "phong", "mitsuba": "exact", "povray": "exact"}
    assert set(native) == set(PEERS)
    for name, method in native.items():
        assert "colour-index" in (get_peer(name).can_render(scene, method) or ""), name


def test_a_local_viewer_under_glortho_is_lit_from_the_eye_origin_as_mesa_lights_it():
    """OpenGL 2.1, 2.14.1: with GL_LIGHT_MODEL_LOCAL_VIEWER the view vector points to the
    eye-coordinate origin whatever the projection; refshade and Mesa agree to one level on
    a shiny sphere seen through glOrtho, Gouraud and flat (lit by an infinite viewer, as
    refshade did before, 19 % of its pixels were more than one level off, by up to 27)."""
    scene = refshade.scene_from_dict({
        "image": {"width": 160, "height": 120},
        "camera": {"eye": [1.0, 0.8, 3.0], "projection": "orthographic", "height": 2.6},
        "light_model": {"local_viewer": True},
        "lights": [{"position": [2.0, 3.0, 4.0, 1.0]}],
        "shading": {"method": "gouraud"},
        "objects": [{"shape": "sphere", "radius": 1.0, "segments": 96, "rings": 48,
                     "material": {"specular": [0.9, 0.9, 0.9], "shininess": 30.0}}]})
    check(scene)
    infinite = dataclasses.replace(scene, light_model=dataclasses.replace(
        scene.light_model, local_viewer=False))
    shift = np.abs(refshade.render(scene) - refshade.render(infinite)).max() * 255
    assert shift > 10                     # the test can tell the two viewers apart
