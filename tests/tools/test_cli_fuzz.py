"""Fuzzing the command line: every argument vector ends in exit 0, 1 or 2, never a traceback.

Hypothesis draws argument vectors over every subcommand from good and bad scene files,
images, output paths, numbers and stray tokens, and runs them in-process inside a
temporary working folder beside the user's own files. After each: the exit status is
0, 1 or 2; an error is one line; nothing outside the folder changed; no user file
changed; no temporary or partial file was left. The budget is 300 vectors with a fixed
seed (REFSHADE_CLI_FUZZ_EXAMPLES and REFSHADE_CLI_FUZZ_SEED for more or others).
"""

import contextlib
import hashlib
import io
import os
from pathlib import Path

import pytest
from hypothesis import HealthCheck, event, given, seed, settings
from hypothesis import strategies as st

import refshade
from refshade.tools import cli

EXAMPLES = int(os.environ.get("REFSHADE_CLI_FUZZ_EXAMPLES", "300"))
SEED = int(os.environ.get("REFSHADE_CLI_FUZZ_SEED", "20261214"))

GOOD = ('name = "tiny"\n[image]\nwidth = 16\nheight = 12\n[[lights]]\n[[objects]]\n'
        'shape = "sphere"\nsegments = 8\nrings = 4\n[objects.material]\nspecular = [0.5, 0.5, 0.5]\n'
        'shininess = 10.0\n')
EXACT = GOOD.replace("[[lights]]", '[shading]\nmethod = "exact"\n[light_model]\nlocal_viewer = true\n'
                                   "[[lights]]")
BAD = '[image]\nwidth = 0\n'
OUTSIDE_MESH = '[[objects]]\nshape = "mesh"\npath = "../outside/ball.ply"\n'
CSV = ("# date: now\ncase,method,specular,level,triangles,supersample,seconds,rmse,max_abs,"
       "share_over_1_255\nsphere,phong,blinn,1,80,1,0.01,0.02,0.1,0.3\n"
       "sphere,exact,blinn,0,0,1,0.02,0.01,0.05,0.2\n")


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    """A working folder with scenes, images and the user's own files, and a folder outside it."""
    root = tmp_path_factory.mktemp("cli-fuzz")
    work, outside = root / "work", root / "outside"
    work.mkdir()
    outside.mkdir()
    (outside / "precious.txt").write_text("not to be touched\n")
    trimesh = pytest.importorskip("trimesh")
    trimesh.creation.icosphere(subdivisions=1).export(outside / "ball.ply")
    for name, text in (("good.toml", GOOD), ("exact.toml", EXACT), ("bad.toml", BAD),
                       ("outside.toml", OUTSIDE_MESH), ("notes.txt", "the user's notes\n")):
        (work / name).write_text(text)
    (work / "broken.toml").write_bytes(b"\xff\xfe[[[")
    refshade.save_image(refshade.render(refshade.load_scene(work / "good.toml")), work / "theirs.png")
    from PIL import Image

    Image.new("RGB", (16, 12), (1, 2, 3)).save(work / "photo.png")             # the user's PNG
    (work / "folder").mkdir()
    (work / "mine").mkdir()
    (work / "mine" / "diary.txt").write_text("dear diary\n")
    (work / "sweeps").mkdir()
    (work / "sweeps" / "sweep.csv").write_text(CSV)
    (work / "cases.toml").write_text('[[case]]\nscene = "good.toml"\nimage = "theirs.png"\n'
                                     '[[case]]\nscene = "good.toml"\nimage = "photo.png"\n')
    (work / "bad-cases.toml").write_text('[[case]]\nscene = "good.toml"\nimage = "nope.png"\n')
    (work / "mine.json").write_text('{"mine": true}\n')
    return root


def digest_tree(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


USER_FILES = ["notes.txt", "photo.png", "theirs.png", "good.toml", "exact.toml", "bad.toml",
              "broken.toml", "outside.toml", "mine/diary.txt", "sweeps/sweep.csv", "cases.toml",
              "bad-cases.toml", "mine.json"]

scenes = st.sampled_from(["good.toml", "good.toml", "exact.toml", "exact.toml", "bad.toml",
                          "broken.toml", "outside.toml", "missing.toml", "folder", "notes.txt", "",
                          "-", "gööd .toml"])
images = st.sampled_from(["theirs.png", "photo.png", "notes.txt", "missing.png", "folder",
                          "good.toml", ""])
files_out = st.sampled_from(["out.png", "out.png", "out2.png", "out2.png", "missing/x.png", "folder/",
                             "x.jpg", "x", "notes.txt", "photo.png", "folder", "", "über.png",
                             "/proc/x.png", "out.exr", "out.npy"])
reports_out = st.sampled_from(["v.json", "v.json", "mine.json", "notes.txt", "-", "folder", "r.xml",
                               "missing/r.xml", ""])
folders_out = st.sampled_from(["new", "mine", "folder", ".", "notes.txt", "missing/deep", "sweeps",
                               "new2"])
numbers = st.one_of(st.integers(-3, 40).map(str), st.integers(1, 3).map(str),
                    st.sampled_from(["1e3", "nan", "", "x", "2.5"]))
sizes = st.one_of(st.tuples(st.integers(-2, 40), st.integers(-2, 40)).map(lambda t: f"{t[0]}x{t[1]}"),
                  st.sampled_from(["20000x20000", "axb", "16", "16x12x3", "0x0"]))
junk = st.sampled_from(["--bogus", "-z", "--method", "--method=toon", "--", "--with", "--help"])


def option(name, values):
    return st.tuples(st.just(name), values).map(list)


def command(name, positional, options):
    return st.tuples(st.just([name]), positional,
                     st.lists(st.one_of(*options), max_size=4).map(lambda xs: sum(xs, [])),
                     st.one_of(st.just([]), st.just([]), st.just([]),
                               junk.map(lambda j: [j]))).map(lambda t: t[0] + t[1] + t[2] + t[3])


QUIET = st.just(["-q"])
argument_vectors = st.one_of(
    command("render", st.lists(scenes, max_size=1),
            [option("-o", files_out), option("--size", sizes), option("--supersample", numbers),
             option("--method", st.sampled_from(["flat", "gouraud", "phong", "exact", "toon"])),
             option("--specular", st.sampled_from(["blinn", "phong", "cook"])),
             option("--bits", st.sampled_from(["8", "16", "12", "x"])),
             option("--encoding", st.sampled_from(["linear", "srgb", "gamma"])),
             option("--aov", st.sampled_from(["depth", "depth,normal,terms", "terms", "foo", ","])),
             st.just(["--allow-outside-paths"]), QUIET]),
    command("check", st.tuples(scenes, images).map(list),
            [option("--tolerance", numbers), option("--share", numbers), option("--diff", files_out),
             option("--encoding", st.sampled_from(["linear", "srgb", "gamma"])),
             option("--size", st.one_of(sizes, st.just("image"))), option("--json", reports_out),
             st.just(["--no-diagnosis"]), st.just(["--allow-outside-paths"]), QUIET]),
    command("check", st.just([]),
            [option("--manifest", st.sampled_from(["cases.toml", "bad-cases.toml", "missing.toml",
                                                   "notes.txt", "good.toml"])),
             option("--junit", reports_out), option("--json", reports_out),
             option("--results", folders_out), st.just(["--no-diagnosis"]), QUIET]),
    command("matrices", st.lists(scenes, max_size=1), [option("-o", reports_out), QUIET]),
    command("compare", st.lists(scenes, max_size=1),
            [option("--with", st.sampled_from(["povray", "opengl", "nobody"])), QUIET]),
    command("report", st.lists(st.sampled_from(["good.toml", "bad.toml", "missing.toml"]),
                               min_size=1, max_size=2),
            [option("-o", folders_out), st.just(["--force"]), QUIET]),
    command("sweep", st.just(["--replot"]),
            [option("-o", folders_out), option("--repeats", numbers), st.just(["--force"]), QUIET]),
    command("figures", st.just([]), [option("-o", st.sampled_from(["mine", "notes.txt",
                                                                   "missing/deep", "."]))]),
    st.lists(st.one_of(scenes, junk, numbers), max_size=3),
)


@seed(SEED)
@settings(max_examples=EXAMPLES, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(argv=argument_vectors)
def test_any_argument_vector_ends_in_0_1_or_2_and_touches_nothing_of_the_users(argv, world,
                                                                                 monkeypatch):
    work, outside = world / "work", world / "outside"
    outside_before = digest_tree(outside)
    users_before = {name: hashlib.sha256((work / name).read_bytes()).hexdigest()
                    for name in USER_FILES}
    monkeypatch.chdir(work)
    monkeypatch.setenv("REFSHADE_MEMORY_LIMIT_GB", "0.25")
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = cli.main(argv)
        except SystemExit as exc:                 # argparse: --help, --version, usage errors
            rc = exc.code if isinstance(exc.code, int) else 2
    event(f"{argv[0] if argv else '(none)'} -> {rc}")
    assert rc in (0, 1, 2), (argv, err.getvalue())
    assert "Traceback" not in err.getvalue(), (argv, err.getvalue())
    if rc == 2 and "--help" not in argv:
        lines = err.getvalue().strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("refshade: error: "), (argv, err.getvalue())
    assert digest_tree(outside) == outside_before, argv
    for name, digest in users_before.items():
        assert hashlib.sha256((work / name).read_bytes()).hexdigest() == digest, (argv, name)
    leftovers = [p for p in work.rglob("*") if p.name.endswith(".tmp") or "refshade-build" in p.name]
    assert leftovers == [], (argv, leftovers)
    for image in work.rglob("*.png"):                    # every PNG is whole
        if image.name not in ("photo.png",):
            assert refshade.load_image(image).ndim == 3, (argv, image)
