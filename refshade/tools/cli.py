"""Command line: render, compare, check, report, sweep, figures (``refshade -h``).

Bad input ends in one line, ``refshade: error: FILE: KEY: reason``, and exit status 2.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path
from typing import Any, NoReturn

from .._checks import SceneError
from .._warnings import RefshadeWarning
from ..encoding import ENCODINGS
from ..scene import ENGINES
from .execution import ExecutionError, executing
from .outputs import (
    OutputError,
    OutputFolder,
    building,
    check_output_file,
    check_report_file,
    publish_files,
    write_text_file,
)
from .progress import Progress

RENAMED = {"--shading": "--method", "--shade": "--method", "--model": "--specular",
           "--out": "--output", "--threshold": "--tolerance", "--tol": "--tolerance",
           "--samples": "--supersample", "--ssaa": "--supersample", "--srgb": "--encoding srgb",
           "--width": "--size WxH", "--height": "--size WxH", "--resolution": "--size WxH"}
"""Flags people reach for (other tools' names, shortened forms) and refshade's flag for each."""


class Parser(argparse.ArgumentParser):
    """argparse, with a usage mistake in one line (``refshade: error: ...``, exit 2), no
    abbreviated flags (``--out`` is not ``--output``: a later flag would change what it
    means), options before or after the positionals, and an unknown flag answered with the
    nearest one."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)

    def parse_known_args(self, args: Any = None, namespace: Any = None) -> Any:
        """A command (no sub-commands of its own) takes its options anywhere among its
        positionals (``suite export DIR a.toml --method gouraud b.toml``); unknown flags are
        refused here, where the command's own flags are known."""
        if self._subparsers is not None or getattr(self, "_intermixing", False):
            return super().parse_known_args(args, namespace)
        self._intermixing = True
        try:
            namespace, extra = super().parse_known_intermixed_args(args, namespace)
        finally:
            self._intermixing = False
        if extra:
            self.error(f"unrecognized arguments: {' '.join(extra)}{self._hint(extra)}")
        return namespace, extra

    def _hint(self, extra: list[str]) -> str:
        """``; did you mean --method?`` for the first unknown flag, from :data:`RENAMED` or
        the nearest of this command's flags."""
        import difflib

        for word in extra:
            name = word.split("=", 1)[0]
            if not name.startswith("--"):
                continue
            if name in RENAMED:
                return f"; did you mean {RENAMED[name]}?"
            # compared without the dashes every flag shares (--size is not near --quiet); a
            # misspelt old name leads to its new one
            flags = [o for o in self._option_string_actions if o.startswith("--")]
            close = difflib.get_close_matches(name[2:], [o[2:] for o in (*flags, *RENAMED)],
                                              n=1, cutoff=0.6)
            if close:
                found = f"--{close[0]}"
                return f"; did you mean {RENAMED.get(found, found)}?"
        return ""

    def error(self, message: str) -> NoReturn:
        print(f"refshade: error: {_one_line(message)} (see {self.prog} --help)", file=sys.stderr)
        raise SystemExit(2)


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT such as 640x480, got {text!r}") from None
    return w, h


def _size_or_image(text: str) -> tuple[int, int] | str:
    return "image" if text == "image" else _size(text)


def _positive(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def _scheduler(text: str) -> str:
    from .execution import check_scheduler

    try:
        return check_scheduler(text)
    except ExecutionError as exc:
        raise argparse.ArgumentTypeError(str(exc).removeprefix("--scheduler: ")) from None


AOVS = ("depth", "normal", "terms", "index")
TERMS = ("emission", "ambient", "diffuse", "specular")


def _aovs(text: str) -> tuple[str, ...]:
    names = tuple(dict.fromkeys(n.strip() for n in text.split(",") if n.strip()))
    unknown = [n for n in names if n not in AOVS]
    if unknown or not names:
        raise argparse.ArgumentTypeError(f"expected a comma-separated list of {', '.join(AOVS)}; "
                                         f"got {text!r}")
    return names


FLAGS = {"supersample": "--supersample", "width": "--size", "height": "--size",
         "method": "--method", "specular": "--specular", "flat": "--flat", "cull": "--cull",
         "engine": "--engine"}
"""The flag that sets each override: an override's error names the flag."""
WORKING_DIRECTORY = "relative to the working directory"


def build_parser() -> argparse.ArgumentParser:
    from .. import __version__
    from ..peers import PEERS
    from ..verify.judge import DEFAULT_SHARE, DEFAULT_TOLERANCE
    from .options import ALPHA_CHOICES, RENDER_OVERRIDE_VALUES, TOLERANCE_HELP, flag

    common = Parser(add_help=False)
    common.add_argument("-q", "--quiet", action="store_true",
                        help="print results only: no progress bar, no 'wrote' lines")
    reads = Parser(add_help=False)
    reads.add_argument("--allow-outside-paths", action="store_true",
                       help="let mesh paths leave the scene file's folder")
    folder = Parser(add_help=False)
    folder.add_argument("--force", action="store_true",
                        help="write into a folder that holds files refshade did not write; "
                             "none of them is replaced or deleted")
    runs = Parser(add_help=False)
    where = runs.add_mutually_exclusive_group()
    where.add_argument("--workers", type=_positive, metavar="N",
                       help="run the tasks on N local worker processes (Dask, bound to 127.0.0.1); "
                            "render: the exact method in tiles of rows")
    where.add_argument("--scheduler", metavar="ADDRESS", type=_scheduler,
                       help="run the tasks on the Dask cluster whose scheduler is at ADDRESS "
                            "(tcp://host:8786; see docs/cluster.md)")
    runs.add_argument("--dashboard", action="store_true",
                      help="with --workers: serve Dask's dashboard on 127.0.0.1 (off by default: "
                           "it shows the workers' addresses to anyone on the machine)")
    overrides = Parser(add_help=False)
    for name, values in RENDER_OVERRIDE_VALUES.items():
        if values is None:
            overrides.add_argument(flag(name), type=int, metavar="N", help=f"override shading.{name}")
        else:
            overrides.add_argument(flag(name), choices=values, help=f"override shading.{name}")
    parser = Parser(prog="refshade", description="refshade: the classic lighting and shading "
                    "equations, a reference implementation")
    parser.add_argument("--version", action="version", version=f"refshade {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    r = sub.add_parser("render", parents=[common, reads, runs, overrides],
                       help="render a scene file (default: the built-in die) to PNG")
    r.add_argument("scene", nargs="?", help="TOML scene file (default: the built-in die scene)")
    r.add_argument("-o", "--output", help="image to write: .png, .exr (float, linear) or .npy "
                   f"(float64) (default: SCENE_NAME.png, {WORKING_DIRECTORY}); an existing file is "
                   "replaced only if refshade wrote it")
    r.add_argument("--bits", type=int, choices=(8, 16), default=8,
                   help="bits per channel of a PNG (default: %(default)s)")
    r.add_argument("--encoding", choices=ENCODINGS, default="linear",
                   help="the values written: linear colour as OpenGL's framebuffer holds it, or "
                        "sRGB-encoded (IEC 61966-2-1) as most engines write PNGs (default: %(default)s)")
    r.add_argument("--aov", type=_aovs, default=(), metavar="LIST",
                   help="also write, beside the image, any of: depth (the depth buffer, window z "
                        "in [0, 1]), normal (eye-space unit normal; in a PNG (n + 1) / 2), terms "
                        "(emission, ambient, diffuse, specular each alone), index (under "
                        "colour-index lighting, the indices as float64 in OUTPUT_STEM.index.npy), "
                        "comma-separated; files OUTPUT_STEM.NAME.SUFFIX")
    r.add_argument("--engine", choices=ENGINES,
                   help="override shading.engine: numba (compiled, parallel) or numpy (the oracle); "
                        "both give the same image")
    r.add_argument("--size", type=_size, metavar="WxH", help="override image width and height")
    c = sub.add_parser("compare", parents=[common, reads, overrides],
                       help="compare refshade with a peer renderer on a scene")
    c.add_argument("scene", nargs="?", help="TOML scene file (default: the built-in die scene)")
    c.add_argument("--size", type=_size, metavar="WxH", help="override image width and height")
    c.add_argument("--with", dest="peer", choices=(*PEERS, "all"),
                   default="all", help="peer renderer: opengl (Mesa fixed function), pyrender "
                   "(OSMesa), mitsuba (diffuse scenes), povray (exact surfaces) or all")
    w = sub.add_parser("sweep", parents=[common, folder, runs],
                       help="error against run time of every method (CSV and plot)")
    w.add_argument("-o", "--output", default="reports",
                   help=f"folder for sweep.csv and sweep.png (default: %(default)s, {WORKING_DIRECTORY})")
    w.add_argument("--repeats", type=_positive, default=3,
                   help="timed renders per point (median; fewer once a point's renders take 1 s in all)")
    w.add_argument("--quick", action="store_true", help="fewer levels and cases (a smoke run)")
    w.add_argument("--replot", action="store_true", help="redraw sweep.png from sweep.csv only")
    k = sub.add_parser("check", parents=[common, reads, runs, overrides],
                       help="is another renderer's image of a scene right?",
                       description="Compare IMAGE (another renderer's PNG, EXR or .npy of SCENE) "
                                   "with refshade's render, or every case of a --manifest. Exit 0 "
                                   "within tolerance, 1 not, 2 on bad input.")
    k.add_argument("scene", nargs="?", help="TOML scene file")
    k.add_argument("image", nargs="?", help="image to check: PNG (8 or 16 bits), EXR or .npy")
    k.add_argument("--vertices", metavar="LIT",
                   help="judge a renderer's lit vertex colours (before rasterisation) instead of "
                        "an image: .npy, float32 .bin or CSV, V x 2 x 3 (front, back) or V x 3, in "
                        "the vertex order of `refshade export` (docs/integrate.md)")
    k.add_argument("--manifest", metavar="CASES.toml",
                   help="check every [[case]] (scene, image, optional tolerance, share, encoding, "
                        "size, name) of a TOML manifest; paths relative to it")
    k.add_argument("--tolerance", type=float, default=DEFAULT_TOLERANCE, metavar="LEVELS",
                   help=TOLERANCE_HELP)
    k.add_argument("--share", type=float, default=DEFAULT_SHARE, help="share of pixels that must pass")
    k.add_argument("--encoding", choices=ENCODINGS, default="linear",
                   help="how the image stores colour: linear (as OpenGL's framebuffer) or srgb "
                        "(IEC 61966-2-1, as most engines write PNGs); refshade's render is encoded "
                        "the same way and compared in the image's own precision (default: %(default)s)")
    k.add_argument("--size", type=_size_or_image, metavar="WxH|image",
                   help="render the scene at this size, or at the image's ('image'), instead of "
                        "the scene file's")
    k.add_argument("--diff", metavar="OUT.png", help="write the difference sheet there (nothing "
                   "is written unless asked)")
    k.add_argument("--no-diff", action="store_true", help="write no difference sheet (the "
                   "default; kept for scripts that pass it)")
    k.add_argument("--json", metavar="OUT.json", help="the verdict (or the manifest's results) as "
                   "JSON ('-': standard output, instead of the text); the schema is in docs/check.md")
    k.add_argument("--junit", metavar="OUT.xml", help="with --manifest: JUnit XML, a testcase per case")
    k.add_argument("--results", metavar="DIR", help="with --manifest: a folder per case with "
                   "reference.png, actual.png, difference.png and verdict.json")
    k.add_argument("--no-diagnosis", action="store_true",
                   help="skip explaining failures (faster for large batches)")
    k.add_argument("--alpha", choices=ALPHA_CHOICES, default="composite",
                   help="an image with transparency: composite it over the scene's clear colour "
                        "(default, with a note), ignore its alpha, or refuse it")
    k.add_argument("--strict", action="store_true",
                   help="compare with refshade's one render, not with the envelope of every "
                        "image OpenGL 2.1 allows (sub-pixel precision, tie rule, interpolation, "
                        "sample pattern: docs/check.md)")
    k.add_argument("--ignore-background", action="store_true",
                   help="judge the object's pixels only (the background is still reported)")
    m = sub.add_parser("matrices", parents=[common, reads],
                       help="the view, projection, model and normal matrices and eye-space lights "
                            "of a scene, as JSON (to set up your own engine identically)")
    m.add_argument("scene", nargs="?", help="TOML scene file (default: the built-in die scene)")
    m.add_argument("-o", "--output", metavar="OUT.json",
                   help="write the JSON here instead of standard output")
    x = sub.add_parser("export", parents=[common, reads, folder, overrides],
                       help="everything another renderer needs to draw the scene exactly as "
                            "refshade does: GL state, meshes (raw and glTF), the reference image, "
                            "the lit vertices (docs/integrate.md)")
    x.add_argument("scene", nargs="?", help="TOML scene file (default: the built-in die scene)")
    x.add_argument("-o", "--output", required=True, metavar="DIR",
                   help="the folder to write (new, empty, or one refshade wrote)")
    x.add_argument("--size", type=_size, metavar="WxH", help="override image width and height")
    u = sub.add_parser("suite", help="a conformance suite for your renderer (docs/integrate.md)")
    suite = u.add_subparsers(dest="suite_command", required=True, parser_class=Parser)
    ue = suite.add_parser("export", parents=[common, reads, folder, overrides],
                          help="export the catalogue's scenes (or the ones given) with a cases.toml "
                               "manifest whose images are DIR/renders/NAME.png")
    ue.add_argument("output", metavar="DIR", help="the suite's folder (new, empty, or refshade's)")
    ue.add_argument("scenes", nargs="*", help="scene files (default: the catalogue: scenes/check, "
                                              "scenes/opengl, scenes/stiff)")
    ue.add_argument("--fixed-function", action="store_true",
                    help="draw each scene as fixed-function OpenGL can (Gouraud for per-pixel "
                         "methods, GL_FLAT, Blinn's highlight); the overrides go into cases.toml")
    t = sub.add_parser("report", parents=[common, reads, folder, runs, overrides],
                       help="the HTML comparison report (needs the validation stack)")
    t.add_argument("scenes", nargs="*", help="scene files (default: the built-in dies)")
    t.add_argument("-o", "--output", default="reports/report",
                   help=f"report folder (default: %(default)s, {WORKING_DIRECTORY})")
    t.add_argument("--images", metavar="DIR",
                   help="your renderer's images, one per scene named after the scene file "
                        "(die.toml: die.png, die.exr or die.npy), checked and shown beside refshade's")
    t.add_argument("--encoding", choices=ENCODINGS, default="linear",
                   help="how the --images store colour (default: %(default)s)")
    t.add_argument("--no-peers", action="store_true",
                   help="leave the peer renderers out (a report of your images only)")
    t.add_argument("--size", type=_size, metavar="WxH",
                   help="override every scene's image width and height")
    t.add_argument("--max-width", type=_positive, metavar="PIXELS",
                   help="shrink wider scenes to this width (default: every scene at its own size; "
                        "a scene with your image stays at your image's size)")
    t.add_argument("--figures", default=None,
                   help="folder with sweep.png, mach-bands.png, lecture-*.png (default: the "
                        "output's parent)")
    f = sub.add_parser("figures", parents=[common, folder],
                       help="the lecture's figures and the Mach band measurement")
    f.add_argument("-o", "--output", default="reports",
                   help=f"folder for the PNG sheets (default: %(default)s, {WORKING_DIRECTORY})")
    return parser


def _say(args: argparse.Namespace, text: str) -> None:
    """A progress line ("wrote ..."): on standard error when standard output carries JSON
    (``--json -``), so that a script reads nothing but the JSON there."""
    if not args.quiet:
        print(text, file=sys.stderr if getattr(args, "json", None) == "-" else sys.stdout)


def _json_file(args: argparse.Namespace) -> Path | None:
    """The file ``--json`` names (checked before any work), or None for none or standard output."""
    return check_report_file(Path(args.json), "--json") if args.json and args.json != "-" else None


def _check(args: argparse.Namespace) -> int:
    from .._pipeline import with_overrides
    from ..scenefile import load_scene
    from .check import CheckError, check_image, write_json
    from .options import CHECK_OPTIONS
    from .sheet import save_difference

    # the manifest's checks: a finite number in range (nan and inf are refused)
    args.tolerance = CHECK_OPTIONS["tolerance"](args.tolerance, "--tolerance", "<flag>")
    args.share = CHECK_OPTIONS["share"](args.share, "--share", "<flag>")
    if args.manifest:
        if args.scene or args.image:
            raise CheckError("--manifest: give either a manifest or SCENE IMAGE, not both")
        return _check_manifest(args)
    if args.vertices:
        return _check_vertices(args)
    if not (args.scene and args.image):
        raise CheckError("check: give SCENE and IMAGE, or --manifest CASES.toml")
    for flag in ("junit", "results", "workers", "scheduler"):
        if getattr(args, flag):
            raise CheckError(f"--{flag}: only with --manifest")
    diff = check_output_file(Path(args.diff), "--diff") if args.diff and not args.no_diff else None
    json_out = _json_file(args)
    scene = with_overrides(load_scene(args.scene, allow_outside_paths=args.allow_outside_paths),
                           **_overrides(args, size=False))
    with Progress("check", enabled=False if args.quiet else None):
        verdict = check_image(scene, args.image, args.tolerance, args.share,
                              ignore_background=args.ignore_background, encoding=args.encoding,
                              size=args.size, diagnose=not args.no_diagnosis,
                              strict=args.strict, alpha=args.alpha)
    if args.json == "-":
        write_json(verdict, None)
    else:
        print(verdict.report())
        if json_out is not None:
            write_json(verdict, json_out)
            _say(args, f"wrote {json_out}")
    if diff is None and not verdict.passed and not args.no_diff:
        _say(args, "the difference sheet: add --diff OUT.png (refshade writes no file unasked)")
    if diff is not None:
        [written] = publish_files({diff: lambda staged: save_difference(verdict, staged)},
                                  flags={diff: "--diff"})
        _say(args, f"wrote {written}")
    return 0 if verdict.passed else 1


def _check_vertices(args: argparse.Namespace) -> int:
    from .._pipeline import with_overrides
    from ..scenefile import load_scene
    from .check import CheckError
    from .outputs import json_text
    from .vertices import check_vertices

    if not args.scene or args.image:
        raise CheckError("--vertices: give SCENE and --vertices LIT, no image")
    for flag in ("manifest", "junit", "results", "workers", "scheduler", "diff"):
        if getattr(args, flag):
            raise CheckError(f"--{flag}: not with --vertices")
    json_out = _json_file(args)
    scene = with_overrides(load_scene(args.scene, allow_outside_paths=args.allow_outside_paths),
                           **_overrides(args, size=False))
    verdict = check_vertices(scene, Path(args.vertices), args.tolerance, args.share,
                             diagnose=not args.no_diagnosis)
    if args.json == "-":
        print(json_text(verdict.as_json()), end="")
    else:
        print(verdict.report())
        if json_out is not None:
            write_text_file(json_out, json_text(verdict.as_json()), "--json")
            _say(args, f"wrote {json_out}")
    return 0 if verdict.passed else 1


def _check_manifest(args: argparse.Namespace) -> int:
    from . import batch as batches
    from .check import CheckError
    from .options import CHECK_OPTIONS
    from .outputs import json_text

    if args.diff:
        raise CheckError("--diff: with --manifest, use --results DIR (a folder per case)")
    junit = check_report_file(Path(args.junit), "--junit") if args.junit else None
    json_out = _json_file(args)
    results = Path(args.results) if args.results else None
    if results is not None:
        OutputFolder(results).check()
    defaults = {name: getattr(args, name) for name in CHECK_OPTIONS}
    if args.size is not None:
        defaults["size"] = args.size
    defaults.update(_overrides(args, size=False))
    batch = batches.read_manifest(Path(args.manifest), defaults,
                                  allow_outside_paths=args.allow_outside_paths)
    width = min(40, max(len(c.name) for c in batch.cases))
    to_stdout = args.json != "-"

    def finished(case: batches.Case) -> None:
        if to_stdout:
            print(batches.case_line(case, width), flush=True)

    with Progress("check", enabled=False if args.quiet or to_stdout else None), \
            executing(args.workers, args.scheduler, dashboard=args.dashboard) as execution:
        batches.run_batch(batch, diagnose=not args.no_diagnosis, on_case=finished,
                          execution=execution)
    if to_stdout:
        print(batch.total())
    else:
        print(json_text(batches.as_json(batch)), end="")
    if results is not None:                 # first: its sheets compute FLIP for the JSON
        index = batches.write_results_folder(batch, results)
        _say(args, f"wrote {results}/ (a folder per case" + (f", {index.name})" if index else ")"))
    for path in batches.write_reports(batch, junit, json_out):
        _say(args, f"wrote {path}")
    if batch.count("ERROR"):
        return 2
    return 1 if batch.count("FAIL") else 0


def _report(args: argparse.Namespace) -> int:
    from .. import builtin_scene_path, load_scene

    try:
        from .report import build_report
    except ImportError as exc:
        raise OutputError(f"the report needs the validation stack ({exc}); run ./setup.sh") from None
    scenes = [Path(p) for p in args.scenes] or [builtin_scene_path(n) for n in
                                                ("die", "die-colored", "die-matte")]
    for path in scenes:
        load_scene(path, allow_outside_paths=args.allow_outside_paths)   # bad input fails first
    images = Path(args.images) if args.images else None
    if images is not None and not images.is_dir():
        raise OutputError(f"--images: {images}: no such folder")
    with executing(args.workers, args.scheduler, dashboard=args.dashboard) as execution:
        index = build_report(scenes, Path(args.output),
                             Path(args.figures) if args.figures else None,
                             progress=not args.quiet, force=args.force,
                             allow_outside_paths=args.allow_outside_paths, images=images,
                             encoding=args.encoding, peers=not args.no_peers,
                             max_width=args.max_width, execution=execution,
                             overrides=_overrides(args))
    _say(args, f"wrote {index}")
    return 0


def _figures(args: argparse.Namespace) -> int:
    from . import figures, machbands

    out = Path(args.output)
    with building(out, "figures", force=args.force) as tmp:
        names = [p.name for p in figures.write_sheets(tmp)]
        stats = machbands.write_report(tmp)
    for name in [*names, "mach-bands.png", "mach-bands.csv"]:
        _say(args, f"wrote {out / name}")
    print(f"{'method':<8} {'largest jump (levels)':>22} {'largest kink (levels/px)':>26}")
    for s in stats:
        print(f"{s.method:<8} {s.largest_jump:>22.3f} {s.largest_kink:>26.3f}")
    return 0


def _sweep(args: argparse.Namespace) -> int:
    from . import sweep

    out = Path(args.output)
    if args.replot:
        rows = sweep.read_csv(out / "sweep.csv")
        with building(out, "sweep", force=args.force) as tmp:
            sweep.plot(rows, tmp / "sweep.png")
        _say(args, f"wrote {out / 'sweep.png'}")
        return 0
    OutputFolder(out, force=args.force).check(["sweep.csv", "sweep.png"])   # before the work
    cases = sweep.default_cases()
    kwargs: dict[str, Any] = {}
    if args.quick:
        cases, kwargs = cases[:2], {"levels": (1, 4), "supersamples": (1, 2),
                                    "reference_supersample": 4}
    from ..peers import get_peer

    peers: dict[str, Any] = {}
    mitsuba = get_peer("mitsuba")
    if mitsuba.unavailable() is None:
        def draw(s, spp):
            image = mitsuba.render(s, "exact", spp=spp)
            return image.image, image.seconds

        peers["mitsuba"] = (lambda s: mitsuba.can_render(s, "exact") is None,
                            (1, 4, 16, 64, 256, 1024), draw)
    with executing(args.workers, args.scheduler, dashboard=args.dashboard) as execution:
        rows = sweep.run_sweep(cases, repeats=args.repeats, peers=peers, progress=not args.quiet,
                               execution=execution, **kwargs)
    with building(out, "sweep", force=args.force) as tmp:
        sweep.write_csv(rows, tmp / "sweep.csv")
        sweep.plot(rows, tmp / "sweep.png")
    _say(args, f"wrote {out / 'sweep.csv'} ({len(rows)} renders) and {out / 'sweep.png'}")
    return 0


def _scene_path(args: argparse.Namespace) -> Path:
    from .. import builtin_scene_path

    return Path(args.scene) if args.scene else builtin_scene_path("die")


def _compare(args: argparse.Namespace) -> int:
    """One table: a row per peer and comparison, "n/a" with the reason where it cannot apply."""
    from .. import load_scene
    from .._pipeline import with_overrides
    from ..peers import PEERS
    from ..peers.compare import compare_all

    scene = with_overrides(load_scene(_scene_path(args), allow_outside_paths=args.allow_outside_paths),
                           **_overrides(args))
    with Progress("compare", enabled=False if args.quiet else None):
        rows = compare_all(scene, list(PEERS) if args.peer == "all" else [args.peer])
    for row in rows:
        print(row.row())
    print("(opengl flat is refshade's flat = \"provoking\" against GL_FLAT; \"gap\" rows measure "
          "how the lecture's model differs from the peer's and carry no bound)")
    return 1 if any(row.verdict == "FAIL" for row in rows) else 0


def _render(args: argparse.Namespace) -> int:
    from .. import load_scene, save_image
    from .._pipeline import render_detailed, with_overrides
    from ..engines.lifecycle import auto_start

    path = _scene_path(args)
    out = Path(args.output) if args.output else Path(f"{path.stem}.png")
    suffix = out.suffix.lower()
    if args.bits != 8 and suffix != ".png":
        raise OutputError(f"--bits: applies to PNG output, not {suffix or 'no suffix'}")
    if args.encoding != "linear" and suffix == ".exr":
        raise OutputError("--encoding: an EXR holds linear values; srgb is for .png and .npy")
    outputs = {"image": out}
    for name in args.aov:
        for part in TERMS if name == "terms" else (name,):
            outputs[part] = out.with_name(f"{out.stem}.{part}{'.npy' if part == 'index' else out.suffix}")
    for target in outputs.values():
        check_output_file(target, "-o" if args.output else "")
    scene = load_scene(path, allow_outside_paths=args.allow_outside_paths)
    auto_start(False)              # one render: nothing later would use a compiled engine
    width, height = args.size if args.size else (None, None)
    scene = with_overrides(scene, method=args.method, specular=args.specular, flat=args.flat,
                           supersample=args.supersample, width=width, height=height,
                           engine=args.engine)
    geometry = "depth" in args.aov or "normal" in args.aov
    index_mode = scene.shading.color_mode == "index"
    if "index" in args.aov and not index_mode:
        raise OutputError("--aov index: the scene does not use colour-index lighting "
                          "(shading.color_mode = \"index\")")
    if "terms" in args.aov and index_mode:
        raise OutputError("--aov terms: colour-index lighting has no separate colour terms")
    with Progress("render", enabled=False if args.quiet else None):
        if args.workers or args.scheduler:
            from .execution import render_tiled

            with executing(args.workers, args.scheduler, dashboard=args.dashboard) as execution:
                rendered = render_tiled(scene, execution, aovs=geometry)
        else:
            rendered = render_detailed(scene, margins=False, aovs=geometry)
        images = {"image": rendered.image}
        if index_mode:
            from .._pipeline import palette_of, top_index
            from ..colorindex import palette_colors

            indices = rendered.image[..., 0]
            images = {"image": palette_colors(indices, palette_of(scene), top_index(scene))}
            if "index" in args.aov:
                images["index"] = indices
        if "terms" in args.aov:
            from .._pipeline import sample
            from ..verify.terms import MATERIAL_TERMS

            sampled = sample(scene)
            images |= {term: sampled.shade(change).image for term, change in MATERIAL_TERMS.items()}
    pixel_format = {"bits": args.bits if suffix == ".png" else 8}
    writers: dict[Path, Any] = {}
    for name, image in images.items():
        options = {} if name == "index" else {"encoding": args.encoding, **pixel_format}
        writers[outputs[name]] = lambda staged, image=image, options=options: save_image(
            image, staged, **options)
    if rendered.depth is not None and "depth" in args.aov:
        writers[outputs["depth"]] = lambda staged: save_image(rendered.depth, staged,
                                                              bits=16 if suffix == ".png" else 8)
    if rendered.normal is not None and "normal" in args.aov:
        normal = (rendered.normal + 1.0) / 2.0 if suffix == ".png" else rendered.normal
        writers[outputs["normal"]] = lambda staged: save_image(normal, staged,
                                                               bits=16 if suffix == ".png" else 8)
    publish_files(writers, flags=dict.fromkeys(writers, "-o" if args.output else ""))
    h, w = rendered.image.shape[:2]
    for name, target in outputs.items():
        _say(args, f"wrote {target}" + (f" ({w}x{h})" if name == "image" else f" ({name})"))
    _no_lights_note(scene, args)               # after the work: an error stays one line
    return 0


def _matrices(args: argparse.Namespace) -> int:
    from .. import load_scene, matrices
    from .outputs import json_text

    out = check_report_file(Path(args.output), "--output") if args.output else None
    data = matrices(load_scene(_scene_path(args), allow_outside_paths=args.allow_outside_paths))
    if out is None:
        print(json_text(data), end="")
        return 0
    write_text_file(out, json_text({"written_by": "refshade", **data}), "--output")
    _say(args, f"wrote {out}")
    return 0


def _overrides(args: argparse.Namespace, *, size: bool = True) -> dict[str, Any]:
    """The render overrides given on the command line (``--method`` ... , and ``--size WxH``
    unless ``size`` is false: ``check`` sizes its render by its own rule)."""
    from .options import RENDER_OVERRIDES

    given = {k: getattr(args, k, None) for k in RENDER_OVERRIDES}
    if size and isinstance(getattr(args, "size", None), tuple):
        given["width"], given["height"] = args.size
    return {k: v for k, v in given.items() if v is not None}


def _export(args: argparse.Namespace) -> int:
    from .. import load_scene
    from .export import export

    path = _scene_path(args)
    scene = load_scene(path, allow_outside_paths=args.allow_outside_paths)
    export(scene, Path(args.output), force=args.force, source=str(path), **_overrides(args))
    _say(args, f"wrote {args.output}")
    return 0


def _suite(args: argparse.Namespace) -> int:
    from .export import export_suite

    manifest = export_suite(Path(args.output), [Path(p) for p in args.scenes],
                            fixed=args.fixed_function, force=args.force,
                            allow_outside_paths=args.allow_outside_paths, **_overrides(args))
    _say(args, f"wrote {manifest}; draw each case into {manifest.parent / 'renders'}")
    return 0


def _samples_from(args: argparse.Namespace) -> str:
    """Where a render's size and samples per pixel came from, for the memory limit's message."""
    size = "--size" if isinstance(getattr(args, "size", None), tuple) else "the scene's [image]"
    samples = ("--supersample" if getattr(args, "supersample", None) is not None
               else "the scene's shading.supersample")
    return f"the size from {size}, the samples from {samples}"


def _no_lights_note(scene: Any, args: argparse.Namespace) -> None:
    if not scene.lights and not args.quiet:
        print("refshade: note: no lights: only emission and global ambient light the scene",
              file=sys.stderr)


def _one_line(text: str) -> str:
    """Control characters (a key or value from the file may hold newlines) escaped."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def _error(text: str) -> int:
    print(f"refshade: error: {_one_line(text)}", file=sys.stderr)
    return 2


def main(argv: list[str] | None = None) -> int:
    with warnings.catch_warnings():
        python_shows = warnings.showwarning

        def show(message: Warning | str, category: type[Warning], filename: str, lineno: int,
                 file: Any = None, line: str | None = None) -> None:
            """Warnings about the user's files as one line each; others as Python shows them."""
            if issubclass(category, RefshadeWarning):
                print(f"refshade: warning: {_one_line(str(message))}", file=sys.stderr)
            else:
                python_shows(message, category, filename, lineno, file, line)

        warnings.showwarning = show
        return _main(argv)




def _main(argv: list[str] | None) -> int:
    from .options import CheckError

    args = build_parser().parse_args(argv)
    commands = {"render": _render, "compare": _compare, "sweep": _sweep, "figures": _figures,
                "check": _check, "report": _report, "matrices": _matrices, "export": _export,
                "suite": _suite}
    try:
        return commands[args.command](args)
    except SceneError as exc:
        if exc.source == "<override>" and exc.key in FLAGS:
            return _error(f"{FLAGS[exc.key]}: {exc.reason}")
        if exc.source == "<flag>":
            return _error(f"{exc.key}: {exc.reason}")
        if exc.key == "image" and "over the limit" in exc.reason:
            return _error(f"{exc}; {_samples_from(args)}")
        return _error(str(exc))
    except (OutputError, CheckError, ExecutionError) as exc:
        return _error(str(exc))
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        return _error(where + str(exc.strerror or exc))
    except ImportError as exc:                 # an optional extra that is not installed
        return _error(f"{args.command} needs {exc.name or exc} (run ./setup.sh, or pip install "
                      "'refshade[reports,validation]')")
    except KeyboardInterrupt:
        return _error("interrupted; nothing was left half-written")


if __name__ == "__main__":
    sys.exit(main())
