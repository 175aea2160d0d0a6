"""refshade against its peers on the same CPU, in one process, warm: medians and ratios.

    .venv/bin/python bench/run.py            # prints the table, writes reports/bench.txt

Scenes: the die (two lights) at 512^2 and 1024^2, the die tessellated to about 2k, 20k
and 200k triangles, a sphere of about 100k triangles; refshade's flat / Gouraud / Phong
against Mesa's fixed function (OSMesa, llvmpipe) and pyrender (OSMesa); refshade's exact
method against Mitsuba on the matte die at equal error; the peak memory of a 1024^2
Phong render and the cold `refshade render` from process start. Not a unit test: the
numbers depend on the machine, so they are printed as ratios measured in the same run.
"""

from __future__ import annotations

import dataclasses
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import refshade  # noqa: E402
from refshade._files import atomic_write, timed  # noqa: E402
from refshade.tools import sweep  # noqa: E402

REPEATS = int(os.environ.get("REFSHADE_BENCH_REPEATS", "5"))
HEAVY = ("refshade.peers.", "refshade.tools.report", "OpenGL", "pyrender", "mitsuba", "drjit",
         "skimage", "colour", "matplotlib", "trimesh", "scipy")


def median_seconds(fn, repeats=REPEATS) -> float:
    fn()                                              # warm: caches, JIT, allocator
    return statistics.median(timed(fn)[1] for _ in range(repeats))


def die(subdivisions: int, size: int) -> refshade.Scene:
    s = refshade.builtin_scene("die")
    obj = dataclasses.replace(s.objects[0], params={**s.objects[0].params,
                                                    "subdivisions": subdivisions})
    return dataclasses.replace(s, objects=(obj,), image=dataclasses.replace(
        s.image, width=size, height=size), shading=dataclasses.replace(s.shading, supersample=1))


def sphere(segments: int, rings: int, size: int) -> refshade.Scene:
    s = sweep.sphere_scene(40.0, "blinn", size, size)
    obj = dataclasses.replace(s.objects[0], params={"segments": segments, "rings": rings})
    return dataclasses.replace(s, objects=(obj,))


def triangles(scene) -> int:
    return sum(len(m.faces) for m in refshade.tessellate(scene))


def peers():
    out = {}
    try:
        from refshade.peers import opengl
        if opengl.unavailable() is None:
            out["mesa"] = lambda scene, method: opengl.Renderer(scene, method)
            out["mesa"].frame = True          # timed as an application draws (Renderer.frame)
    except ImportError:
        pass
    try:
        from refshade.peers import pyrender
        if pyrender.unavailable() is None:
            out["pyrender"] = lambda scene, method: pyrender.Renderer(scene)
    except ImportError:
        pass
    return out


def time_peer(make, scene, method):
    renderer = make(scene, method)
    try:
        return median_seconds(renderer.frame if getattr(make, "frame", False) else renderer.draw)
    finally:
        renderer.close()


ENGINES = ("numpy", "numba")


def rasteriser_table(lines):
    cases = [("die 512^2, 2k tris", die(2, 512)), ("die 1024^2, 2k tris", die(2, 1024)),
             ("die 512^2, 20k tris", die(7, 512)), ("die 512^2, 200k tris", die(22, 512)),
             ("sphere 512^2, 100k tris", sphere(318, 158, 512))]
    available = peers()
    results = {}
    header = f"{'scene':<26}{'tris':>8}{'method':>9}{'numpy s':>10}{'numba s':>10}" + "".join(
        f"{p + ' s':>12}{'ratio':>8}" for p in available)
    lines.append(header)
    for name, scene in cases:
        n = triangles(scene)
        for method in ("flat", "gouraud", "phong"):
            row = f"{name:<26}{n:>8}{method:>9}"
            for engine in ENGINES:
                results[(name, method, engine)] = median_seconds(lambda: refshade.render(
                    scene, method=method, flat="provoking" if method == "flat" else None,
                    engine=engine))
                row += f"{results[(name, method, engine)]:>10.4f}"
            ours = results[(name, method, "numba")]
            results[(name, method)] = ours
            for peer, make in available.items():
                # Mesa draws GL_FLAT and GL_SMOOTH; pyrender always shades per pixel
                gl_method = "flat" if method == "flat" else "gouraud"
                theirs = time_peer(make, scene, gl_method)
                results[(name, method, peer)] = theirs
                row += f"{theirs:>12.4f}{ours / theirs:>8.2f}"
            lines.append(row)
    lines.append("ratio: the numba engine's time over the peer's (Mesa: float32 arrays, clear + "
                 "draw + finish + colour read back)")
    return results


def exact_against_mitsuba(lines):
    try:
        from refshade.peers import mitsuba
    except ImportError:
        return
    if mitsuba.unavailable():
        return
    scene = refshade.builtin_scene("die-matte")
    reference = refshade.render(scene, method="exact", supersample=8)
    ours = []
    for ss in (1, 2, 4):
        image = refshade.render(scene, method="exact", supersample=ss)
        seconds = median_seconds(lambda: refshade.render(scene, method="exact", supersample=ss), 3)
        ours.append((ss, seconds, sweep.image_error(image, reference)[0]))
    theirs = []
    mitsuba.render(scene, spp=4)
    for spp in (1, 4, 16, 64, 256, 1024):
        runs = [mitsuba.render(scene, spp=spp) for _ in range(3)]
        theirs.append((spp, statistics.median(r[1] for r in runs),
                       sweep.image_error(np.clip(runs[-1][0], 0, 1), reference)[0]))
    lines.append("")
    lines.append(f"exact vs Mitsuba ({mitsuba.variant()}), matte die {scene.image.width}x"
                 f"{scene.image.height}, RMSE against exact 8x8; Mitsuba's time at the same "
                 "error is interpolated log-log between its spp")
    lines.append(f"{'refshade ss':>12}{'seconds':>10}{'rmse':>10}{'mitsuba s':>11}{'ratio':>8}")
    errors = np.log([e for _, _, e in theirs])
    times = np.log([t for _, t, _ in theirs])
    for ss, seconds, error in ours:
        order = np.argsort(errors)
        at = np.exp(np.interp(np.log(error), errors[order], times[order]))
        lines.append(f"{ss:>12}{seconds:>10.4f}{error:>10.5f}{at:>11.4f}{seconds / at:>8.2f}")
    lines.append("mitsuba spp:  " + "  ".join(f"{spp}: {t:.3f}s rmse {e:.4f}" for spp, t, e in theirs))


def cold_and_memory(lines):
    with tempfile.TemporaryDirectory() as tmp:
        cli = [str(ROOT / ".venv" / "bin" / "refshade"), "render", "-o", f"{tmp}/die.png"]
        if not Path(cli[0]).exists():
            cli = [sys.executable, "-m", "refshade", "render", "-o", f"{tmp}/die.png"]
        cold = []
        for _ in range(3):
            cold.append(timed(lambda: subprocess.run(cli, check=True, capture_output=True))[1])
        probe = ("import sys, resource, refshade\n"
                 "from refshade.tools.cli import main\n"
                 f"main(['render', '-o', '{tmp}/die.png'])\n"
                 f"print(sorted(m for m in sys.modules if m.split('.')[0] in {HEAVY!r} "
                 f"or m.startswith({HEAVY!r})))\n")
        heavy = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                               check=True).stdout.strip().splitlines()[-1]
        memory = ("import resource, tracemalloc, refshade\n"
                  "s = refshade.builtin_scene()\n"
                  "tracemalloc.start()\n"
                  "refshade.render(s, width=1024, height=1024, supersample=1, method='phong')\n"
                  "traced = tracemalloc.get_traced_memory()[1] / 2**20\n"
                  "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, traced)\n")
        peak, traced = map(float, subprocess.run([sys.executable, "-c", memory], capture_output=True,
                                                 text=True, check=True).stdout.split())
        baseline = ("import resource, refshade\n"
                    "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)\n")
        base = float(subprocess.run([sys.executable, "-c", baseline], capture_output=True,
                                    text=True, check=True).stdout.strip())
    lines.append("")
    lines.append(f"cold `refshade render` (default die, 640x480, 2x2 supersampled): median "
                 f"{statistics.median(cold):.2f} s of 3; heavy modules imported: {heavy}")
    lines.append(f"peak memory, 1024^2 Phong die: {peak:.0f} MB resident (an idle `import "
                 f"refshade` is {base:.0f} MB); peak of the render's own allocations "
                 f"(tracemalloc) {traced:.0f} MB")


def scaling_and_big(lines):
    """Two cores against one, the 1 M-triangle sphere, the 4K supersampled die's peak memory
    and the first compile of the kernels (in child processes where it matters)."""
    import numba

    scene = die(2, 1024)
    times = {}
    for threads in (1, numba.config.NUMBA_NUM_THREADS):
        os.environ["REFSHADE_THREADS"] = str(threads)        # each render sets its threads
        times[threads] = median_seconds(lambda: refshade.render(scene, method="phong", engine="numba"))
    del os.environ["REFSHADE_THREADS"]
    lines.append(f"  Phong die 1024^2, {numba.config.NUMBA_NUM_THREADS} threads against 1: "
                 f"{times[1] / times[numba.config.NUMBA_NUM_THREADS]:.2f}x (target >= 1.6x)")
    ball = sphere(1000, 500, 1024)
    seconds = median_seconds(lambda: refshade.render(ball, method="phong", engine="numba"), 3)
    lines.append(f"  sphere of {triangles(ball):,} triangles at 1024^2, Phong: {seconds:.2f} s "
                 "(target <= 0.5 s)")
    with tempfile.TemporaryDirectory() as tmp:
        probe = ("import resource, refshade\n"
                 "s = refshade.builtin_scene()\n"
                 f"refshade.save_image(refshade.render(s, width=4096, height=4096, supersample=2, "
                 f"engine='numba'), '{tmp}/big.png')\n"
                 "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)\n")
        run = timed(lambda: subprocess.run([sys.executable, "-c", probe], capture_output=True,
                                           text=True, check=True))
        peak = float(run[0].stdout.split()[-1])
        lines.append(f"  die 4096^2 with 2x2 supersampling, written as PNG: {peak:.0f} MB peak "
                     f"resident, {run[1]:.1f} s (target <= 1.5 GB)")
        compile_probe = "from refshade._pipeline import compile_engine; print(compile_engine())"
        first = subprocess.run([sys.executable, "-c", compile_probe], capture_output=True, text=True,
                               check=True, env={**os.environ, "NUMBA_CACHE_DIR": tmp})
        seconds = float(first.stdout.split()[-1])
        lines.append(f"  first compile of every kernel (empty cache): {seconds:.1f} s; ./setup.sh "
                     "does it once")


def main() -> int:
    info = sweep.machine_description()
    lines = [f"# {k}: {v}" for k, v in info.items()]
    lines.append(f"# repeats: median of {REPEATS} warm runs")
    # first, while this process is small: a child's peak RSS starts at its parent's
    tail = []
    cold_and_memory(tail)
    results = rasteriser_table(lines)
    lines.append("")
    die = "die 512^2, 2k tris"

    def ratio(a, b):
        return f"{results[a] / results[b]:.2f}x"

    lines.append("targets of issue 15 (numba engine), measured in this run:")
    if (die, "phong", "pyrender") in results:
        lines.append(f"  Phong die 512^2 / pyrender: {ratio((die, 'phong'), (die, 'phong', 'pyrender'))}"
                     " (target <= 0.25x)")
    if (die, "gouraud", "mesa") in results:
        lines.append(f"  Phong die 512^2 / Mesa Gouraud: {ratio((die, 'phong'), (die, 'gouraud', 'mesa'))}"
                     " (target <= 1.5x; issue 24: <= 2.0x)")
        lines.append(f"  Gouraud die 512^2 / Mesa Gouraud: "
                     f"{ratio((die, 'gouraud'), (die, 'gouraud', 'mesa'))} (target <= 1.0x)")
    for method in ("gouraud", "phong"):
        lines.append(f"  {method}: 1024^2 / 512^2 = {ratio(('die 1024^2, 2k tris', method), (die, method))}"
                     f" (target <= 4.5x); numpy / numba = "
                     f"{ratio((die, method, 'numpy'), (die, method, 'numba'))}")
    scaling_and_big(lines)
    exact_against_mitsuba(lines)
    from check_speed import check_section

    check_section(lines)
    lines += tail
    text = "\n".join(lines) + "\n"
    print(text)
    with atomic_write(ROOT / "reports" / "bench.txt", "w") as f:
        f.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
