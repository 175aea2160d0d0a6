"""The oracle test: the compiled engine (numba) renders what the NumPy pipeline renders.

Every catalogue scene and seeded random scenes (several lights of every kind, colour
material, two-sided lighting, culling, mixed materials, supersampling), every method:
identical 8-bit images and float differences within 1e-9. The two engines evaluate the
same equations in the same order of operations; what may differ is the order of a
three-term sum (NumPy's einsum against a compiled loop) and libm against LLVM's
intrinsics, each a few units in the last place of values of order 1 -- far below 1e-9.
"""

from pathlib import Path

import numpy as np
import pytest

import refshade
from refshade.engines import by_name, choose_engine

from helpers import needs, run

pytestmark = needs("numba")

SCENES = Path(__file__).resolve().parents[2] / "scenes"
CATALOGUE = sorted(p for p in SCENES.rglob("*.toml") if "models" not in p.parts)
FLOAT_BOUND = 1e-9
METHODS = ("exact", "flat", "gouraud", "phong")


def both(scene, **options):
    return [refshade.render_detailed(scene, margins=False, engine=engine, **options)
            for engine in ("numpy", "numba")]


def assert_same(scene, **options):
    oracle, compiled = both(scene, **options)
    difference = np.abs(oracle.image - compiled.image).max()
    assert difference <= FLOAT_BOUND, difference
    np.testing.assert_array_equal(refshade.to_8bit(oracle.image), refshade.to_8bit(compiled.image))
    np.testing.assert_array_equal(oracle.coverage, compiled.coverage)
    # margins come from fragment arrays built from the same owners: the same in both engines
    with_margins = [refshade.render_detailed(scene, margins=True, engine=engine, **options)
                    for engine in ("numpy", "numba")]
    np.testing.assert_array_equal(with_margins[0].edge_margin, with_margins[1].edge_margin)
    np.testing.assert_array_equal(with_margins[1].image, compiled.image)


@pytest.mark.filterwarnings("ignore::refshade.RefshadeWarning")
@pytest.mark.parametrize("path", CATALOGUE, ids=[str(p.relative_to(SCENES)) for p in CATALOGUE])
def test_every_catalogue_scene_renders_the_same_in_both_engines(path):
    scene = refshade.load_scene(path)
    methods = [m for m in METHODS if m != "exact" or all(
        refshade.shapes.SHAPES[o.shape].analytic for o in scene.objects)]
    for method in methods:
        assert_same(scene, method=method, width=min(scene.image.width, 160),
                    height=min(scene.image.height, 120))


def random_scene(g: np.random.Generator) -> dict:
    def colour(scale=1.0):
        return [float(x) for x in g.uniform(0, scale, 3)] + [1.0]

    lights = []
    for _ in range(int(g.integers(1, 5))):
        positional = bool(g.integers(0, 2))
        light = {"position": [*map(float, g.uniform(-4, 4, 3)), 1.0 if positional else 0.0],
                 "ambient": colour(0.3), "diffuse": colour(), "specular": colour()}
        if positional and g.uniform() < 0.6:
            light.update(constant_attenuation=float(g.uniform(0, 1.5)),
                         linear_attenuation=float(g.uniform(0, 0.5)),
                         quadratic_attenuation=float(g.uniform(0.01, 0.3)))
        if positional and g.uniform() < 0.5:
            light.update(spot_direction=[*map(float, -np.array(light["position"][:3]) + g.normal(0, 0.4, 3))],
                         spot_cutoff=float(g.choice([float(g.uniform(5, 90)), 90.0])),
                         spot_exponent=float(g.uniform(0, 128)))
        lights.append(light)

    def material():
        return {"ambient": colour(), "diffuse": colour(), "specular": colour(),
                "emission": colour(0.1), "shininess": float(g.choice([0.0, g.uniform(1, 200), 1000.0]))}

    objects = [{"shape": "sphere", "segments": 20, "rings": 10, "material": material(),
                "back_material": material(), "translate": [-0.8, 0.0, 0.0]},
               {"shape": "die", "subdivisions": 2, "material": material(), "translate": [0.9, 0.2, -0.3],
                "rotate": [[float(g.uniform(0, 360)), *map(float, g.normal(size=3))]]},
               {"shape": "mesh", "positions": [[-2, -1, -1], [2, -1, -1], [2, -1, 1], [-2, -1, 1]],
                "faces": [[0, 2, 1], [0, 3, 2]], "colors": [colour() for _ in range(4)],
                "color_material": {"mode": str(g.choice(["ambient_and_diffuse", "specular",
                                                         "emission", "diffuse"])),
                                   "face": str(g.choice(["front", "back", "front_and_back"]))},
                "material": material()}]
    return {
        "image": {"width": 72, "height": 54, "background": colour(0.2)[:3]},
        "camera": {"eye": [*map(float, g.uniform(-1.5, 1.5, 2)), 4.5], "fovy": 45.0},
        "light_model": {"ambient": colour(0.3), "local_viewer": bool(g.integers(0, 2)),
                        "two_side": bool(g.integers(0, 2))},
        "shading": {"specular": str(g.choice(["blinn", "phong"])),
                    "cull": str(g.choice(["none", "back", "front"])),
                    "supersample": int(g.integers(1, 3))},
        "lights": lights, "objects": objects}


@pytest.mark.parametrize("seed", range(12))
def test_seeded_random_scenes_render_the_same_in_both_engines(seed):
    scene = refshade.scene_from_dict(random_scene(np.random.default_rng(seed)))
    for method in ("flat", "gouraud", "phong"):
        assert_same(scene, method=method)
    for flat in ("polygon", "provoking"):
        assert_same(scene, method="flat", flat=flat)


@pytest.mark.parametrize("seed", range(4))
def test_seeded_random_scenes_by_the_exact_method(seed):
    description = random_scene(np.random.default_rng(100 + seed))
    description["objects"] = description["objects"][:2]
    assert_same(refshade.scene_from_dict(description), method="exact")


PRIMITIVE_SHAPES = [("sphere", {"radius": 1.3}), ("cube", {"size": 2.0, "subdivisions": 1}),
                    ("cylinder", {"radius": 0.7, "height": 1.5, "segments": 8}),
                    ("die", {"size": 2.0, "bevel": 0.16, "pip_radius": 0.17, "subdivisions": 1}),
                    ("die", {"size": 2.0, "bevel": 0.0, "pip_radius": 0.17, "subdivisions": 1}),
                    ("die", {"size": 2.0, "bevel": 0.9, "pip_radius": 0.01, "subdivisions": 1})]


SEAMS = np.array([0.0, 0.1, 0.7, 0.75, 0.84, 1.0, 1.3])
"""Where the pieces of PRIMITIVE_SHAPES' surfaces meet: half-widths of the flat faces, radii,
half-heights, silhouettes."""


def hard_rays(g: np.random.Generator, count: int) -> tuple[np.ndarray, np.ndarray]:
    """Rays from outside and inside: a quarter with zero direction components (the slabs'
    and caps' divisions by zero), a quarter aimed at points near the seams, and half parallel
    to an axis at 0, 1e-10, 1e-8 or 1e-6 from a seam, where the pieces' tolerance (1e-9 of
    the size) decides which piece is hit."""
    o = g.normal(size=(count, 3)) * np.where(g.random((count, 1)) < 0.5, 3.0, 0.3)
    d = g.normal(size=(count, 3))
    quarter = count // 4
    d[:quarter] *= g.integers(0, 2, size=(quarter, 3))
    d[quarter:2 * quarter] = g.choice(np.concatenate([SEAMS, -SEAMS]), size=(quarter, 3)) - \
        o[quarter:2 * quarter]
    rest = slice(2 * quarter, count)
    n = count - 2 * quarter
    offsets = g.choice([0.0, 1e-10, -1e-10, 1e-8, -1e-8, 1e-6, -1e-6], size=(n, 3))
    o[rest] = g.choice(np.concatenate([SEAMS, -SEAMS]), size=(n, 3)) + offsets
    axis = g.integers(0, 3, n)
    o[rest][np.arange(n), axis] = 0.0
    along = np.zeros((n, 3))
    along[np.arange(n), axis] = g.choice([-1.0, 1.0], n)
    o[rest] = o[rest] - 5.0 * along
    d[rest] = along
    return o, d


@pytest.mark.parametrize("shape, params", PRIMITIVE_SHAPES,
                         ids=[f"{s}-{p.get('bevel', '')}" for s, p in PRIMITIVE_SHAPES])
def test_the_compiled_ray_cast_hits_what_the_oracle_hits_to_the_last_bit(shape, params):
    """Entry and exit ``t`` equal bit for bit, so every hit decision on a seam, a silhouette or
    the near plane is the same in both engines."""
    from refshade.engines import numba_engine

    o, d = hard_rays(np.random.default_rng(5), 30_000)
    with np.errstate(all="ignore"):
        expected = refshade.shapes.SHAPES[shape].intersect(params, o, d)
    got = numba_engine.intersect(refshade.shapes.SHAPES[shape], params, o, d)
    assert 0.02 < np.isfinite(expected[0]).mean() < 0.98     # the rays both hit and miss
    for oracle, compiled in zip(expected, got):
        np.testing.assert_array_equal(oracle, compiled)


def test_the_fragments_are_identical_not_just_close():
    from refshade._eye_space import projection_of
    from refshade._pipeline import rasterize_scene

    scene = refshade.scene_from_dict(random_scene(np.random.default_rng(7)))
    data, _ = rasterize_scene(scene, 200, 150)
    clip = np.concatenate([data.positions, np.ones((len(data.positions), 1))], axis=1) @ \
        projection_of(scene).T
    from refshade._raster import Frame, rasterize

    a = rasterize(clip, data.faces, 200, 150, margins=True)
    numba = by_name("numba")
    b = Frame(numba.setup_triangles(clip, data.faces, 200, 150), 200, 150, numba).fragments(
        range(150), margins=True)
    np.testing.assert_array_equal(a.pixel, b.pixel)
    np.testing.assert_array_equal(a.face, b.face)
    np.testing.assert_array_equal(a.front, b.front)
    np.testing.assert_array_equal(a.edge_margin, b.edge_margin)
    assert np.abs(a.weights - b.weights).max() <= 1e-15


def test_colour_index_lighting_is_the_same_in_both_engines():
    scene = refshade.scene_from_dict({
        "image": {"width": 64, "height": 48}, "shading": {"color_mode": "index"}, "lights": [{}],
        "objects": [{"shape": "sphere", "material": {"color_indexes": [2, 20, 31], "shininess": 9}}]})
    for method in METHODS:
        np.testing.assert_allclose(refshade.render_color_index(scene, method=method, engine="numba"),
                                   refshade.render_color_index(scene, method=method, engine="numpy"),
                                   rtol=0, atol=FLOAT_BOUND)


def test_the_engine_is_chosen_by_the_scene_the_override_and_auto(monkeypatch):
    from refshade.engines import lifecycle

    scene = refshade.scene_from_dict({"shading": {"engine": "numpy"}})
    assert choose_engine(scene).NAME == "numpy"
    assert choose_engine(refshade.scene_from_dict({"shading": {"engine": "numba"}})).NAME == "numba"
    big = refshade.scene_from_dict({"image": {"width": 2048, "height": 2048}})
    assert choose_engine(big).NAME == "numba"                          # auto, worth starting
    monkeypatch.setattr(lifecycle, "_started", __import__("threading").Event())
    monkeypatch.setattr(lifecycle, "_ahead_built", False)
    assert choose_engine(refshade.scene_from_dict({})).NAME == "numpy"   # small, not started
    monkeypatch.setattr(lifecycle, "_ahead_built", True)
    assert choose_engine(refshade.scene_from_dict({})).NAME == "numba"   # built: starts at once
    monkeypatch.setattr(lifecycle, "_ahead_built", False)
    lifecycle._started.set()
    assert choose_engine(refshade.scene_from_dict({})).NAME == "numba"   # started in this process
    with pytest.raises(refshade.SceneError, match=r"shading\.engine"):
        refshade.scene_from_dict({"shading": {"engine": "cuda"}})
    with pytest.raises(refshade.SceneError, match="engine"):
        refshade.render({}, engine="cuda")


def test_without_numba_auto_falls_back_and_numba_is_one_clear_error(monkeypatch):
    import importlib.util

    from refshade.engines import lifecycle

    monkeypatch.setattr(lifecycle, "_started", __import__("threading").Event())
    monkeypatch.setattr(lifecycle, "_ahead_built", False)      # nor built ahead of time
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "numba" else real(name, *a))
    big = refshade.scene_from_dict({"image": {"width": 2048, "height": 2048}})
    assert choose_engine(big).NAME == "numpy"
    with pytest.raises(refshade.SceneError, match=r"shading\.engine: the numba engine needs numba"):
        choose_engine(refshade.scene_from_dict({"shading": {"engine": "numba"}}))
    from refshade.engines import lifecycle

    assert lifecycle.start_compiled_engine() is False


def test_the_command_line_takes_engine(tmp_path, capsys):
    from helpers import small_scene

    path = small_scene(tmp_path)
    for engine in ("numpy", "numba"):
        status, _, err = run(capsys, "render", str(path), "-o", str(tmp_path / f"{engine}.png"),
                             "--engine", engine)
        assert status == 0, err
    assert (tmp_path / "numpy.png").read_bytes() == (tmp_path / "numba.png").read_bytes()
    with pytest.raises(SystemExit) as info:
        run(capsys, "render", str(path), "-o", str(tmp_path / "x.png"), "--engine", "gpu")
    assert info.value.code == 2 and "--engine" in capsys.readouterr().err
    assert not (tmp_path / "x.png").exists()


@pytest.mark.parametrize("method", ["flat", "gouraud", "phong"])
def test_bands_of_rows_give_the_whole_frame_s_render(monkeypatch, method):
    from refshade import _pipeline

    scene = refshade.scene_from_dict(random_scene(np.random.default_rng(3)))
    scene = _pipeline.with_overrides(scene, supersample=2, method=method)
    whole = refshade.render_detailed(scene, aovs=True, engine="numpy")
    monkeypatch.setattr(_pipeline, "SAMPLES_PER_BAND", 144 * 5)     # 5 sample rows: odd, not even
    banded = refshade.render_detailed(scene, aovs=True, engine="numba")
    for name in ("coverage", "edge_margin", "depth"):
        np.testing.assert_array_equal(getattr(whole, name), getattr(banded, name), err_msg=name)
    assert np.abs(whole.image - banded.image).max() <= FLOAT_BOUND
    assert np.abs(whole.normal - banded.normal).max() <= FLOAT_BOUND


def test_a_large_render_is_estimated_band_by_band(monkeypatch):
    from refshade import _limits

    monkeypatch.setenv("REFSHADE_MEMORY_LIMIT_GB", "1.5")
    big = refshade.scene_from_dict({"image": {"width": 4096, "height": 4096},
                                    "shading": {"supersample": 2}, "objects": [{"shape": "die"}]})
    _limits.check_memory(big, samples_at_once=1 << 20)        # within 1.5 GiB in bands
    with pytest.raises(refshade.SceneError, match="image"):
        _limits.check_memory(big)                                 # whole-frame: refused


def test_float32_shading_computes_in_single_precision_and_stays_within_a_level():
    from refshade._pipeline import rasterize_scene

    scene = refshade.scene_from_dict(random_scene(np.random.default_rng(5)))
    single = refshade._pipeline.with_overrides(scene, precision="float32")
    data, _ = rasterize_scene(single, 72, 54)
    assert data.positions.dtype == data.front.diffuse.dtype == data.lights[0].diffuse.dtype == np.float32
    for method in ("flat", "gouraud", "phong", "exact"):
        if method == "exact":
            single = refshade._pipeline.with_overrides(refshade.scene_from_dict(
                {**random_scene(np.random.default_rng(5)), "objects": random_scene(
                    np.random.default_rng(5))["objects"][:2]}), precision="float32")
        a = refshade.render(single, method=method, precision="float64")
        b = refshade.render(single, method=method)
        difference = np.abs(a - b).max()
        # float32 carries 24 bits: lighting sums of order 1 move by 1e-7 .. 1e-5 (the
        # shininess power amplifies the relative error of n . h by the exponent), never
        # near a level (1/255), and never exactly 0 (the arithmetic really is float32)
        assert 0 < difference < 1e-4, (method, difference)
        levels = np.abs(refshade.to_8bit(a).astype(int) - refshade.to_8bit(b).astype(int))
        assert levels.max() <= 1, method
    with pytest.raises(refshade.SceneError, match=r"shading\.precision"):
        refshade.render(single, engine="numba")


@pytest.mark.parametrize("cull", ["none", "back", "front"])
def test_the_triangle_set_up_is_identical_with_clipping_and_culling(cull):
    g = np.random.default_rng(11)
    # triangles crossing the near plane (w small or negative), the guard band and the
    # frame's edges, degenerate ones (repeated vertices) and ordinary ones
    clip = np.concatenate([g.normal(0, 1.5, (300, 3)), g.uniform(-0.5, 3, (300, 1))], axis=1)
    clip[:50, 2] = clip[:50, 3] * g.uniform(-1.5, 1.5, 50)
    faces = g.integers(0, 300, (900, 3))
    faces[:20, 1] = faces[:20, 0]
    a = by_name("numpy").setup_triangles(clip, faces, 97, 61, cull)
    b = by_name("numba").setup_triangles(clip, faces, 97, 61, cull)
    assert len(a.origin) > 300
    for name in ("x", "y", "z", "w", "weights", "origin", "front", "edges", "box"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def test_a_banded_render_reports_progress_band_by_band(monkeypatch):
    from refshade import _pipeline
    from refshade._progress import listening

    monkeypatch.setattr(_pipeline, "SAMPLES_PER_BAND", 64 * 6)
    seen = []
    with listening(seen.append):
        refshade.render({"image": {"width": 64, "height": 48}, "lights": [{}],
                         "objects": [{"shape": "sphere"}]}, engine="numba")
    bands = sorted({round(v, 6) for v in seen})
    assert len(bands) >= 8 and bands[-1] == 1.0 and seen == sorted(seen)


def test_the_compiled_engine_keeps_freed_frames_unless_asked_not_to(monkeypatch):
    import platform

    from refshade import _heap

    monkeypatch.setenv("REFSHADE_KEEP_HEAP", "0")
    assert _heap.keep_freed_memory() is False
    monkeypatch.delenv("REFSHADE_KEEP_HEAP")
    assert _heap.keep_freed_memory() is (platform.libc_ver()[0] == "glibc")


@pytest.mark.parametrize("ss", [2, 3, 4, 16])
def test_the_compiled_box_filter_sums_as_numpy_does(ss):
    from refshade._pipeline import _box_filter

    g = np.random.default_rng(ss)
    width, height = 7 * ss, 5 * ss
    image, coverage = g.random((width * height, 3)), g.random(width * height)
    oracle = _box_filter(image, coverage, None, ss, width, height)
    compiled = _box_filter(image, coverage, None, ss, width, height, engine=by_name("numba"))
    np.testing.assert_array_equal(oracle.image, compiled.image)
    np.testing.assert_array_equal(oracle.coverage, compiled.coverage)


def test_the_two_engines_have_one_interface():
    """pytorch3d's naive reference beside its fast twin: the same functions, the same
    parameters, in both engine modules."""
    import inspect

    from refshade.engines import numba_engine, numpy_engine

    names = ("classify", "setup_triangles", "depth_planes", "owners", "weight_planes", "weights",
             "shade_band", "shade_points", "box_mean", "intersect", "start_render")
    for name in names:
        ours, theirs = getattr(numpy_engine, name), getattr(numba_engine, name)
        assert list(inspect.signature(ours).parameters) == list(inspect.signature(theirs).parameters), name


def test_compile_engine_compiles_every_kernel():
    """Every kernel that Python or another kernel calls has a compiled signature once
    ``compile_engine`` has run (the first test that needs one then pays nothing)."""
    from refshade._pipeline import compile_engine
    from refshade.engines import numba_kernels

    compile_engine()
    kernels = numba_kernels.kernels()
    short = {name.rsplit(".", 1)[1] for name in kernels}
    assert {"_owners", "_setup", "_phong_pixels", "_gouraud_pixels", "_flat_pixels", "_points",
            "_weights", "_box_mean", "_sphere", "_rounded_box"} <= short
    uncompiled = sorted(name for name, kernel in kernels.items() if not kernel.signatures)
    assert uncompiled == []


def mistakes_in_both_engines(scene):
    """The diagnosis's variants (inputs changed, methods, equation flaws, the terms alone)
    shaded by both engines over their own samples: within the engines' contract."""
    from refshade._pipeline import sample
    from refshade.verify.catalogue import CATALOGUE, variants
    from refshade.verify.passes import Passes
    from refshade.verify.terms import term_images

    method = scene.shading.method
    images = []
    for engine in ("numpy", "numba"):
        picked = refshade._pipeline.with_overrides(scene, engine=engine)
        passes = Passes(picked, sample(picked))
        reference = passes.sampled.shade().image
        images.append({**variants(picked, reference, passes), **term_images(picked, passes)})
    assert images[0].keys() == images[1].keys()
    if method in ("phong", "exact"):
        # every step of the equation made per pixel shows in a per-pixel scene
        per_pixel = {"specular-not-gated", "normal-not-renormalised", "light-vector-not-normalised",
                     "lambert-not-clamped", "specular-times-diffuse"}
        assert per_pixel <= images[0].keys() and per_pixel <= set(CATALOGUE)
    for name in images[0]:
        difference = np.abs(images[0][name] - images[1][name]).max()
        assert difference <= FLOAT_BOUND, (method, name, difference)
        np.testing.assert_array_equal(refshade.to_8bit(images[0][name]),
                                      refshade.to_8bit(images[1][name]), err_msg=name)


@pytest.mark.parametrize("seed", range(3))
def test_every_mistake_of_the_catalogue_is_the_same_in_both_engines(seed):
    description = random_scene(np.random.default_rng(200 + seed))
    for method in ("phong", "gouraud", "exact"):
        if method == "exact":
            description = {**description, "objects": description["objects"][:2]}
        mistakes_in_both_engines(refshade._pipeline.with_overrides(
            refshade.scene_from_dict(description), method=method))


CHECK_SCENES = sorted((SCENES / "check").glob("*.toml"))


@pytest.mark.parametrize("path", CHECK_SCENES, ids=[p.stem for p in CHECK_SCENES])
def test_every_mistake_is_the_same_in_both_engines_on_the_check_scenes(path):
    scene = refshade.load_scene(path)
    mistakes_in_both_engines(refshade._pipeline.with_overrides(scene, width=160, height=120))


def test_the_kernel_threads_follow_the_variable_the_role_and_the_free_cores(monkeypatch):
    from refshade.engines import threads

    monkeypatch.setattr(threads, "_fixed", None)
    monkeypatch.delenv("PYTEST_XDIST_WORKER", raising=False)
    monkeypatch.setattr(threads, "usable_cores", lambda: 8)
    monkeypatch.setattr(threads, "_runnable_elsewhere", lambda: 0)
    assert threads.kernel_threads() == 8                        # an idle machine: every core
    monkeypatch.setattr(threads, "_runnable_elsewhere", lambda: 3)
    assert threads.kernel_threads() == 5                        # three busy neighbours
    monkeypatch.setattr(threads, "_runnable_elsewhere", lambda: 40)
    assert threads.kernel_threads() == 1                        # never none
    monkeypatch.setenv("PYTEST_XDIST_WORKER", "gw1")
    assert threads.kernel_threads() == 1                        # the workers are the parallelism
    threads.share_cores(2)
    assert threads.kernel_threads() == 2                        # a Dask worker's own threads
    monkeypatch.setenv("REFSHADE_THREADS", "3")
    assert threads.kernel_threads() == 3                        # the user's word first
    for bad in ("0", "two", "-1", "1.5"):
        monkeypatch.setenv("REFSHADE_THREADS", bad)
        with pytest.raises(refshade.SceneError, match="REFSHADE_THREADS: must be a positive whole"):
            threads.kernel_threads()


def test_the_compiled_engine_runs_on_the_threads_chosen_for_the_render(monkeypatch):
    import numba

    from refshade.engines import lifecycle

    with lifecycle.using("jit"):
        monkeypatch.setenv("REFSHADE_THREADS", "1")
        refshade.render({"image": {"width": 16, "height": 12}, "lights": [{}],
                         "objects": [{"shape": "sphere"}]}, engine="numba")
        assert numba.get_num_threads() == 1
        monkeypatch.setenv("REFSHADE_THREADS", str(numba.config.NUMBA_NUM_THREADS))
        refshade.render({"image": {"width": 16, "height": 12}, "lights": [{}],
                         "objects": [{"shape": "sphere"}]}, engine="numba")
        assert numba.get_num_threads() == numba.config.NUMBA_NUM_THREADS


def test_a_library_user_s_second_render_starts_the_compiled_engine():
    """A fresh process without the ahead-of-time build: the first small ``auto`` render runs
    in NumPy, the second starts numba's own build and runs in it, as every later one does."""
    import os
    import subprocess
    import sys

    code = ("import refshade\n"
            "from refshade import _pipeline, engines\n"
            "scene = refshade.scene_from_dict({'image': {'width': 32, 'height': 24}, 'lights': [{}],"
            " 'objects': [{'shape': 'sphere'}]})\n"
            "names = [_pipeline.Sampled(scene).engine.NAME for _ in range(3)]\n"
            "print(*names)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={**os.environ, "REFSHADE_KERNELS": "jit"})
    assert out.stdout.split() == ["numpy", "numba", "numba"]


def test_refshade_render_starts_no_compiled_engine_for_its_one_render(tmp_path, capsys, monkeypatch):
    from refshade.engines import lifecycle

    from helpers import small_scene

    monkeypatch.setattr(lifecycle, "_auto_start", True)
    monkeypatch.setattr(lifecycle, "_auto_renders", 5)          # as if it had rendered before
    monkeypatch.setattr(lifecycle, "_started", __import__("threading").Event())
    status, _, err = run(capsys, "render", str(small_scene(tmp_path)), "-o", str(tmp_path / "x.png"))
    assert status == 0, err
    assert not lifecycle.started() and lifecycle._auto_start is False


def test_a_frame_too_large_to_keep_is_sampled_again_for_each_pass(monkeypatch):
    """Past KEEP_SAMPLES the samples are found again for each shading pass (bounded memory),
    and every pass gives what a kept frame gives."""
    from refshade import _pipeline

    scene = refshade.scene_from_dict(random_scene(np.random.default_rng(9)))
    kept = _pipeline.sample(scene, engine="numba")
    monkeypatch.setattr(_pipeline, "KEEP_SAMPLES", 100)
    again = _pipeline.sample(scene, engine="numba")
    assert kept.keep and not again.keep
    for flaws in (0, 1):
        np.testing.assert_array_equal(kept.shade(flaws=flaws).image, again.shade(flaws=flaws).image)
    assert again._kept == {}


def test_the_engine_starts_without_numbas_blas_probe_and_others_numba_code_keeps_blas():
    """The compiled engine starts without numba importing SciPy's linear algebra (0.3 to
    0.4 s of a start), in any process; numba code of others in the same process still gets
    the answer numba's probe gives (here: BLAS present, so np.correlate of floats, the one
    user of the probe's answer, takes BLAS's path and the probe runs then), and SciPy stays
    importable."""
    import subprocess
    import sys

    pytest.importorskip("scipy")
    code = ("import sys, numpy as np, numba, refshade\n"
            "from refshade.engines import lifecycle\n"
            "lifecycle.start_compiled_engine(warm=False)\n"
            "refshade.render({'image': {'width': 16, 'height': 12}, 'lights': [{}],"
            " 'objects': [{'shape': 'sphere'}]}, engine='numba')\n"
            "skipped = 'scipy.linalg' not in sys.modules\n"
            "theirs = numba.njit(lambda a, b: np.correlate(a, b)[0])\n"
            "value = theirs(np.arange(3.0), np.arange(3.0))\n"
            "from numba.np import arraymath\n"
            "import scipy.linalg\n"
            "print(skipped, value, arraymath._HAVE_BLAS, scipy.linalg.det([[2.0]]))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["True", "5.0", "True", "2.0"]


@pytest.mark.parametrize("method", ["phong", "exact"])
@pytest.mark.parametrize("flaw", [f for f in __import__("refshade.engines.records", fromlist=["Flaw"]).Flaw
                                  if f], ids=lambda f: f.name)
def test_each_flaw_of_the_equation_is_made_alike_by_both_engines(flaw, method):
    """The diagnosis shades its equation mistakes, the envelope's gate and the other
    engines' models (``Flaw``) in whichever engine runs: both agree on each, as on the
    equation itself."""
    from refshade import _pipeline

    spec = random_scene(np.random.default_rng(21))
    if method == "exact":                              # analytic surfaces only
        spec["objects"] = [o for o in spec["objects"] if o["shape"] in ("sphere", "cube", "die")]
    scene = refshade.scene_from_dict({**spec, "shading": {"method": method}})
    oracle, compiled = (_pipeline.sample(scene, engine=e).shade(flaws=int(flaw)).image
                        for e in ("numpy", "numba"))
    assert np.abs(oracle - compiled).max() <= FLOAT_BOUND
    if flaw.name == "THREE_PHONG":                     # the flaw does change the image
        plain = _pipeline.sample(scene, engine="numpy").shade().image
        assert np.abs(plain - oracle).max() > 1 / 255


@needs("numba")
def test_the_compiled_power_is_numpy_s_within_the_bound_the_engines_keep():
    """Whole exponents up to 2^16 are raised by repeated squaring (about ``s`` ulps of
    relative error: 2.2e-16 each), others by libm's pow (within an ulp of NumPy's SIMD power)."""
    from refshade.engines.numba_kernels import _power

    x = np.concatenate([np.linspace(0.0, 1.0, 1001), [1.0 - 1e-12, 1e-300, 1.0 + 1e-15]])
    for s in (0.0, 1.0, 2.0, 5.0, 60.0, 128.0, 1000.0, 65536.0):
        got = np.array([_power(v, s) for v in x])
        np.testing.assert_allclose(got, np.power(x, s), rtol=(s + 1) * 2.3e-16, atol=1e-300,
                                   err_msg=str(s))
        assert np.abs(got - np.power(x, s)).max() <= FLOAT_BOUND
    for s in (0.5, 12.7, 65537.0, 1000.25):
        np.testing.assert_allclose([_power(v, s) for v in x], np.power(x, s), rtol=4.5e-16,
                                   atol=1e-300, err_msg=str(s))
