"""The compiled engine's two builds (refshade.engines.ahead): the ahead-of-time module gives
numba's own build's bits, starts without numba, is never loaded stale, and refuses an
argument it would misread."""

from __future__ import annotations

import importlib.machinery
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import refshade
from refshade._pipeline import sample, with_overrides
from refshade.engines import ahead, lifecycle
from refshade.engines.records import Flaw

pytest.importorskip("numba")

SCENES = Path(__file__).resolve().parents[2] / "scenes"
SUFFIX = importlib.machinery.EXTENSION_SUFFIXES[0]
STALE = f"_ahead_{'0' * 16}{SUFFIX}"


@pytest.fixture(scope="session")
def built(tmp_path_factory) -> Path:
    """A build of the current sources in a fresh folder, beside a module this function built
    for other sources (stale) and files it did not write."""
    missing = ahead.toolchain_missing()
    if missing is not None:
        pytest.skip(f"the ahead-of-time build needs a C toolchain: {missing}")
    folder = tmp_path_factory.mktemp("ahead")
    (folder / STALE).write_bytes(b"an older build")
    (folder / f"_ahead_notes{SUFFIX}").write_bytes(b"not ours: not a digest")
    (folder / f"{STALE}.bak").write_bytes(b"not ours: another suffix")
    ahead.build(folder)
    return folder


@pytest.fixture(scope="session")
def kernels_folder(built) -> Path:
    """Where this run's ahead-of-time kernels are: beside the sources where ./setup.sh built
    them (what users run), else this session's own build."""
    return ahead.HERE if ahead.module_path().is_file() else built


def test_the_build_replaces_only_what_it_built(built):
    assert ahead.module_path(built).is_file()
    assert not (built / STALE).exists()
    assert (built / f"_ahead_notes{SUFFIX}").read_bytes() == b"not ours: not a digest"
    assert (built / f"{STALE}.bak").exists()
    assert not list(built.glob(".ahead-build-*"))         # the scratch folder is gone
    assert ahead.load(built) is not None


def test_the_argument_table_is_what_numba_s_own_dispatch_compiles():
    """ARGUMENTS (the build's signatures and the guard's checks) equals the types numba
    infers from the engine's own calls: every kernel compiled once, with exactly those."""
    from refshade._pipeline import compile_engine
    from refshade.engines import numba_kernels

    compile_engine()
    for name, dispatcher in numba_kernels.kernels().items():
        short = name.rsplit(".", 1)[1]
        assert dispatcher.signatures == [ahead.signature(short)], short


def renders_in_both(scene, monkeypatch, folder, **options):
    """The scene rendered by each build, the ahead-of-time one split into three uneven parts
    of at least 64 samples (so that every split of a band, of points and of rays is used)."""
    from refshade.engines import numba_engine

    monkeypatch.setattr(numba_engine, "PART", 64)
    monkeypatch.setenv("REFSHADE_THREADS", "3")
    images = []
    for form in ("ahead", "jit"):
        with lifecycle.using(form, folder if form == "ahead" else None):
            images.append(refshade.render_detailed(scene, engine="numba", **options))
    return images


CATALOGUE = sorted(p for p in SCENES.rglob("*.toml") if "models" not in p.parts)


@pytest.mark.filterwarnings("ignore::refshade.RefshadeWarning")
@pytest.mark.parametrize("path", CATALOGUE, ids=[str(p.relative_to(SCENES)) for p in CATALOGUE])
def test_both_builds_give_the_same_bits(path, monkeypatch, kernels_folder):
    scene = refshade.load_scene(path)
    methods = ["flat", "gouraud", "phong"]
    if all(refshade.shapes.SHAPES[o.shape].analytic for o in scene.objects):
        methods.append("exact")
    for method in methods:
        a, j = renders_in_both(scene, monkeypatch, kernels_folder, method=method, width=80,
                               height=60, supersample=2, aovs=True)
        np.testing.assert_array_equal(a.image, j.image, err_msg=method)
        np.testing.assert_array_equal(a.coverage, j.coverage, err_msg=method)


@pytest.mark.parametrize("method", ["phong", "exact"])
def test_every_flaw_of_the_equation_is_the_same_in_both_builds(method, monkeypatch, kernels_folder):
    from refshade.engines import numba_engine

    monkeypatch.setattr(numba_engine, "PART", 64)
    monkeypatch.setenv("REFSHADE_THREADS", "2")
    die = with_overrides(refshade.builtin_scene("die"), width=96, height=72, method=method)
    for flaw in Flaw:
        shaded = []
        for form in ("ahead", "jit"):
            with lifecycle.using(form, kernels_folder if form == "ahead" else None):
                shaded.append(sample(die, engine="numba").shade(flaws=flaw).image)
        np.testing.assert_array_equal(*shaded, err_msg=flaw.name)


def test_a_failing_check_on_tiles_is_the_same_in_both_builds(monkeypatch, kernels_folder):
    """The check's passes shade chosen samples (``at``) on tiles: its verdict, every number
    of it, is the same."""
    from refshade.tools.check import check_image

    die = with_overrides(refshade.builtin_scene("die"), width=320, height=240)
    wrong = np.clip(refshade.render(die) * 1.1, 0, 1)
    verdicts = []
    for form in ("ahead", "jit"):
        with lifecycle.using(form, kernels_folder if form == "ahead" else None):
            verdicts.append(json.dumps(check_image(die, wrong).as_json(), sort_keys=True))
    assert verdicts[0] == verdicts[1]
    assert not json.loads(verdicts[0])["passed"]


def test_an_edited_kernel_source_is_never_run_from_an_older_build(tmp_path, monkeypatch, built):
    """The module's name is the digest of the kernels' sources: edit one, and the old build
    is not found (numba's own build serves until ./setup.sh builds again)."""
    edited = tmp_path / "numba_kernels.py"
    edited.write_bytes(ahead.SOURCES[0].read_bytes())
    monkeypatch.setattr(ahead, "SOURCES", (edited, *ahead.SOURCES[1:]))
    assert ahead.load(built) is not None
    edited.write_bytes(edited.read_bytes() + b"\n# a kernel changed\n")
    assert ahead.load(built) is None
    with pytest.raises(ValueError, match="not built for these sources"):
        lifecycle.use_form("ahead", built)


def test_an_argument_the_wrapper_would_misread_is_a_type_error(built):
    """numba's ahead-of-time wrapper reads any array as declared (a float32 array as float64,
    or past its end): the guard refuses it, naming the argument, before the kernel runs."""
    kernels = ahead.load(built)
    o = np.zeros((4, 3))
    d = np.ones((4, 3))
    expected = refshade.shapes.SHAPES["sphere"].intersect({"radius": 1.0}, o, d)
    for got, oracle in zip(kernels._sphere(o, d, 1.0), expected):
        np.testing.assert_array_equal(got, oracle)
    for bad, which in [((o.astype(np.float32), d, 1.0), "argument 0"),
                       ((o, d[:, :2].copy(order="F")[:, ::-1], 1.0), "argument 1"),
                       ((o, d[None], 1.0), "argument 1"),
                       ((o, d, 1), "argument 2"),
                       ((o, d), "takes 3 arguments")]:
        with pytest.raises(TypeError, match=which):
            kernels._sphere(*bad)
    from refshade.engines.records import MaterialArrays

    table = MaterialArrays(*[np.zeros((1, 4))] * 4, np.zeros(1, dtype=np.float32))
    lights = refshade.engines.numba_engine.light_arrays([])
    with pytest.raises(TypeError, match="argument 4"):
        kernels._points(o, d, np.zeros(4, np.int64), np.zeros(4, bool), table, table, lights,
                        np.zeros(3), True, False, 0.0, 0)


def test_a_fresh_process_renders_and_checks_without_importing_numba():
    """What ./setup.sh builds: a render and a failing check with its whole diagnosis, in a
    fresh process, run the compiled kernels and never import numba."""
    if not ahead.module_path().is_file():
        if ahead.toolchain_missing() is not None:
            pytest.skip(f"not built: {ahead.toolchain_missing()}")
        pytest.fail("the ahead-of-time kernels are not built for these sources: run ./setup.sh")
    code = ("import sys, numpy as np, refshade\n"
            "from refshade.engines import lifecycle\n"
            "from refshade.tools.check import check_image\n"
            "die = refshade.builtin_scene('die')\n"
            "image = refshade.render(die, width=160, height=120)\n"
            "from refshade._pipeline import with_overrides\n"
            "verdict = check_image(with_overrides(die, width=160, height=120), np.clip(image * 1.2, 0, 1))\n"
            "print(lifecycle.form(), 'numba' in sys.modules, verdict.passed)\n")
    env = {k: v for k, v in os.environ.items() if k != lifecycle.VARIABLE}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["ahead", "False", "False"]


def test_a_machine_without_the_toolchain_is_told_what_it_lacks(monkeypatch, capsys):
    """No C compiler: the build says so in one line (exit 1) instead of a compiler's traceback,
    and ./setup.sh goes on with numba's own build."""
    import shutil

    monkeypatch.setattr(shutil, "which", lambda name: None)
    assert "no C compiler" in ahead.toolchain_missing()
    monkeypatch.setattr(ahead, "module_path", lambda directory=ahead.HERE: directory / "absent.so")
    assert ahead.main([]) == 1
    assert "cannot be built here: no C compiler" in capsys.readouterr().err


def test_the_variable_chooses_the_build_and_names_itself_when_wrong(monkeypatch):
    monkeypatch.setattr(lifecycle, "_ahead_built", True)
    monkeypatch.setenv(lifecycle.VARIABLE, "jit")
    assert not lifecycle.ahead_built()
    monkeypatch.setenv(lifecycle.VARIABLE, "ahead")
    assert lifecycle.ahead_built()
    monkeypatch.setenv(lifecycle.VARIABLE, "fast")
    with pytest.raises(refshade.SceneError, match="REFSHADE_KERNELS: must be one of ahead, jit"):
        lifecycle.ahead_built()
    monkeypatch.setattr(lifecycle, "_ahead_built", False)
    monkeypatch.setenv(lifecycle.VARIABLE, "ahead")
    with pytest.raises(refshade.SceneError, match="REFSHADE_KERNELS: the ahead-of-time kernels are not"):
        lifecycle.ahead_built()


def test_a_forked_child_renders_on_its_own_threads(monkeypatch, kernels_folder):
    """A process that rendered (its kernel threads started) and then forked, as
    multiprocessing's default does on Linux: the child's renders split over threads of its
    own, and finish with the parent's image."""
    from refshade.engines import numba_engine

    monkeypatch.setattr(numba_engine, "PART", 64)
    monkeypatch.setenv("REFSHADE_THREADS", "2")
    scene = with_overrides(refshade.builtin_scene("die"), width=96, height=72)
    with lifecycle.using("ahead", kernels_folder):
        parent = refshade.render(scene, engine="numba")
        read, write = os.pipe()
        pid = os.fork()
        if pid == 0:                                      # the child: render, report, leave
            try:
                same = np.array_equal(refshade.render(scene, engine="numba"), parent)
                os.write(write, b"same" if same else b"differs")
            finally:
                os._exit(0)
        os.close(write)
        try:
            import select

            ready, _, _ = select.select([read], [], [], 60)
            answer = os.read(read, 16) if ready else b"hung"
        finally:
            os.close(read)
            if not ready:
                os.kill(pid, 9)
            os.waitpid(pid, 0)
    assert answer == b"same"


def test_a_damaged_module_is_a_warning_and_numba_s_own_build_serves(tmp_path):
    """A file where the module should be that does not load (truncated by a full disk, say):
    one warning naming it, and the kernels come from numba's own build."""
    (tmp_path / ahead.module_path(tmp_path).name).write_bytes(b"\x7fELF not really")
    with pytest.warns(refshade.RefshadeWarning, match="did not load"):
        assert ahead.load(tmp_path) is None
