"""Command line: render, compare, check, report, sweep, figures (``refshade -h``).

Bad input ends in one line, ``refshade: error: FILE: KEY: reason``, and exit status 2.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from .._checks import SceneError
from ..scene import FLAT_MODES, METHODS, SPECULAR_MODELS


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT such as 640x480, got {text!r}") from None
    if w < 1 or h < 1:
        raise argparse.ArgumentTypeError("width and height must be positive")
    return w, h


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="refshade", description="refshade: the classic lighting "
                                     "and shading equations, a reference implementation")
    sub = parser.add_subparsers(dest="command", required=True)
    r = sub.add_parser("render", help="render a scene file (default: the built-in die) to PNG")
    r.add_argument("scene", nargs="?", help="TOML scene file (default: the built-in die scene)")
    r.add_argument("-o", "--output", help="PNG to write (default: SCENE_NAME.png)")
    r.add_argument("--method", choices=METHODS, help="override shading.method")
    r.add_argument("--specular", choices=SPECULAR_MODELS, help="override shading.specular")
    r.add_argument("--flat", choices=FLAT_MODES, help="override shading.flat")
    r.add_argument("--size", type=_size, metavar="WxH", help="override image width and height")
    r.add_argument("--supersample", type=int, metavar="N", help="override shading.supersample")
    r.add_argument("--allow-outside-paths", action="store_true",
                   help="let mesh paths leave the scene file's folder")
    c = sub.add_parser("compare", help="compare refshade with a peer renderer on a scene")
    c.add_argument("scene", nargs="?", help="TOML scene file (default: the built-in die scene)")
    from ..peers import PEERS

    c.add_argument("--with", dest="peer", choices=(*PEERS, "all"),
                   default="all", help="peer renderer: opengl (Mesa fixed function), pyrender "
                   "(OSMesa), mitsuba (diffuse scenes), povray (exact surfaces) or all")
    w = sub.add_parser("sweep", help="error against run time of every method (CSV and plot)")
    w.add_argument("-o", "--output", default="reports", help="folder for sweep.csv and sweep.png")
    w.add_argument("--repeats", type=int, default=3, help="timed renders per point (median)")
    w.add_argument("--quick", action="store_true", help="fewer levels and cases (a smoke run)")
    w.add_argument("--replot", action="store_true", help="redraw sweep.png from sweep.csv only")
    k = sub.add_parser("check", help="is another renderer's image of a scene right?",
                       description="Compare IMAGE (another renderer's PNG of SCENE) with refshade's "
                                   "render. Exit 0 within tolerance, 1 not, 2 on bad input.")
    k.add_argument("scene", help="TOML scene file")
    k.add_argument("image", help="PNG to check")
    from .check import DEFAULT_SHARE, DEFAULT_TOLERANCE, TOLERANCE_HELP

    k.add_argument("--tolerance", type=int, default=DEFAULT_TOLERANCE, metavar="LEVELS",
                   help=TOLERANCE_HELP)
    k.add_argument("--share", type=float, default=DEFAULT_SHARE, help="share of pixels that must pass")
    k.add_argument("--diff", metavar="OUT.png", help="write the difference image")
    t = sub.add_parser("report", help="the HTML comparison report (needs the validation stack)")
    t.add_argument("scenes", nargs="*", help="scene files (default: the built-in dies)")
    t.add_argument("-o", "--output", default="reports/report", help="report folder")
    t.add_argument("--figures", default=None,
                   help="folder with sweep.png, mach-bands.png, lecture-*.png (default: the "
                        "output's parent)")
    f = sub.add_parser("figures", help="the lecture's figures and the Mach band measurement")
    f.add_argument("-o", "--output", default="reports", help="folder for the PNG sheets")
    return parser


def _check(args) -> int:
    from ..scenefile import load_scene
    from .check import CheckError, check_image, save_difference

    try:
        scene = load_scene(args.scene)
        if args.tolerance < 0 or not 0.0 <= args.share <= 1.0:
            raise CheckError("--tolerance must be >= 0 and --share in [0, 1]")
        verdict = check_image(scene, args.image, args.tolerance, args.share)
    except CheckError as exc:
        print(f"refshade: error: {_one_line(str(exc))}", file=sys.stderr)
        return 2
    print(verdict.report())
    if args.diff:
        print(f"wrote {save_difference(verdict, Path(args.diff))}")
    return 0 if verdict.passed else 1


def _report(args) -> int:
    from .. import builtin_scene_path

    try:
        from .report import build_report
    except ImportError as exc:
        print(f"refshade: error: the validation stack is not installed ({exc}); run ./setup.sh",
              file=sys.stderr)
        return 2
    scenes = [Path(p) for p in args.scenes] or [builtin_scene_path(n) for n in
                                                ("die", "die-colored", "die-matte")]
    from .. import load_scene

    for path in scenes:
        load_scene(path)                       # bad input fails before any work
    index = build_report(scenes, Path(args.output), Path(args.figures) if args.figures else None)
    print(f"wrote {index}")
    return 0


def _figures(args) -> int:
    from . import figures, machbands

    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    for path in figures.write_sheets(out):
        print(f"wrote {path}")
    stats = machbands.write_report(out)
    print(f"wrote {out / 'mach-bands.png'} and {out / 'mach-bands.csv'}")
    print(f"{'method':<8} {'largest jump (levels)':>22} {'largest kink (levels/px)':>26}")
    for s in stats:
        print(f"{s.method:<8} {s.largest_jump:>22.3f} {s.largest_kink:>26.3f}")
    return 0


def _sweep(args) -> int:
    from . import sweep

    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    if args.replot:
        print(f"wrote {sweep.plot(sweep.read_csv(out / 'sweep.csv'), out / 'sweep.png')}")
        return 0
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
    rows = sweep.run_sweep(cases, repeats=args.repeats, peers=peers, **kwargs)
    csv_path = sweep.write_csv(rows, out / "sweep.csv")
    png_path = sweep.plot(rows, out / "sweep.png")
    print(f"wrote {csv_path} ({len(rows)} renders) and {png_path}")
    return 0


def _scene_path(args) -> Path:
    from .. import builtin_scene_path

    return Path(args.scene) if args.scene else builtin_scene_path("die")


def _compare(args) -> int:
    """One table: a row per peer and comparison, "n/a" with the reason where it cannot apply."""
    from .. import load_scene
    from ..peers import PEERS
    from ..peers.compare import compare_all

    scene = load_scene(_scene_path(args))
    failed = False
    for row in compare_all(scene, list(PEERS) if args.peer == "all" else [args.peer]):
        print(row.row())
        failed |= row.verdict == "FAIL"
    print("(opengl flat is refshade's flat = \"provoking\" against GL_FLAT; \"gap\" rows measure "
          "how the lecture's model differs from the peer's and carry no bound)")
    return 1 if failed else 0


def _render(args) -> int:
    from .. import load_scene, render, save_image

    path = _scene_path(args)
    scene = load_scene(path, allow_outside_paths=args.allow_outside_paths)
    width, height = args.size if args.size else (None, None)
    image = render(scene, method=args.method, specular=args.specular, flat=args.flat,
                   supersample=args.supersample, width=width, height=height)
    out = Path(args.output) if args.output else Path(f"{path.stem}.png")
    save_image(image, out)
    print(f"wrote {out} ({image.shape[1]}x{image.shape[0]})")
    return 0


def _one_line(text: str) -> str:
    """Control characters (a key or value from the file may hold newlines) escaped."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        commands = {"render": _render, "compare": _compare, "sweep": _sweep, "figures": _figures,
                    "check": _check, "report": _report}
        return commands[args.command](args)
    except SceneError as exc:
        print(f"refshade: error: {_one_line(str(exc))}", file=sys.stderr)
        return 2
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"refshade: error: {_one_line(where + str(exc.strerror or exc))}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
