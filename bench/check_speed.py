"""`refshade check` against its targets (issue 24), in one run: ratios and times.

    .venv/bin/python bench/check_speed.py         # prints the section; bench/run.py includes it

Warm checks of the 640x480 die (passing, and failing with the full diagnosis and term split),
the same from the command line (cold processes), a manifest of 100 cases (the catalogue at
320x240, a third failing), a fresh process's repeated ``render(scene)``, each with the
kernels built ahead of time (refshade's choice where ./setup.sh built them) and with numba's
own build (``REFSHADE_KERNELS=jit``), and the compiled engine beside a CPU-bound process
on every core. Not a unit test: the numbers are the machine's.
"""

from __future__ import annotations

import contextlib
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import refshade  # noqa: E402
from refshade._pipeline import with_overrides  # noqa: E402
from refshade.engines.lifecycle import start_compiled_engine  # noqa: E402
from refshade.tools.check import check_image  # noqa: E402

CLI = [str(ROOT / ".venv" / "bin" / "refshade")]
if not Path(CLI[0]).exists():
    CLI = [sys.executable, "-m", "refshade"]


def median_of(fn, repeats=5) -> float:
    fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def cold(args, repeats=3, env=None) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        subprocess.run(CLI + args, capture_output=True, env=env)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def wrong(image: np.ndarray) -> np.ndarray:
    """A renderer's mistake: every colour 10 % too bright (the diagnosis runs in full)."""
    return np.clip(image * 1.1, 0.0, 1.0)


def warm_checks(lines, die, tmp):
    import refshade.tools.check as check_module
    from refshade.engines import lifecycle

    start_compiled_engine()
    ours = refshade.render(die)
    passing = median_of(lambda: check_image(die, ours))
    failing = median_of(lambda: check_image(die, wrong(ours)))
    other = "jit" if lifecycle.form() == "ahead" else None
    if other:
        with lifecycle.using(other):
            failing_other = median_of(lambda: check_image(die, wrong(ours)))
    on_tiles = check_module.on_tiles
    check_module.on_tiles = lambda *arguments, **options: None
    try:
        whole = median_of(lambda: check_image(die, wrong(ours)))
    finally:
        check_module.on_tiles = on_tiles
    lines.append(f"  check of the 640x480 die, warm, kernels {lifecycle.form()}: passing "
                 f"{passing:.3f} s, failing with the diagnosis and the term split {failing:.3f} s "
                 f"(target <= 0.5 s; judged whole, without tiles: {whole:.3f} s, "
                 f"{whole / failing:.1f}x)"
                 + (f"; numba's own build, failing: {failing_other:.3f} s" if other else ""))
    refshade.save_image(ours, tmp / "die.png")
    refshade.save_image(wrong(ours), tmp / "wrong.png")
    scene = str(ROOT / "scenes" / "die.toml")
    for form in (None, "jit"):
        env = with_kernels(form)
        render = cold(["render", scene, "-o", str(tmp / "cold.png")], env=env)
        ok = cold(["check", scene, str(tmp / "die.png")], env=env)
        bad = cold(["check", scene, str(tmp / "wrong.png"), "--no-diff"], env=env)
        sheet = cold(["check", scene, str(tmp / "wrong.png"), "--diff", str(tmp / "sheet.png")],
                     env=env)
        name = "refshade's choice" if form is None else f"REFSHADE_KERNELS={form}"
        lines.append(f"  the same from the command line, cold ({name}), against one cold render "
                     f"({render:.2f} s; target <= 0.5 s): passing {ok:.2f} s, {ok / render:.2f}x "
                     f"(target <= 1.5x); failing with the difference sheet {sheet:.2f} s, "
                     f"{sheet / render:.2f}x (target <= 2.5x; {bad:.2f} s without it)")


def manifest(lines, tmp):
    """The catalogue at 320x240, cycled to 100 cases; every third image 10 % too bright."""
    scenes = sorted(p for p in (ROOT / "scenes").rglob("*.toml") if "models" not in p.parts)
    cases = []
    for i in range(100):
        path = scenes[i % len(scenes)]
        scene = with_overrides(refshade.load_scene(path), width=320, height=240)
        image = refshade.render(scene)
        name = f"case-{i:03d}"
        refshade.save_image(wrong(image) if i % 3 == 2 else image, tmp / f"{name}.png")
        cases.append(f'[[case]]\nname = "{name}"\nscene = "{path}"\nimage = "{name}.png"\n'
                     f"size = [320, 240]\n")
    (tmp / "cases.toml").write_text("".join(cases))
    seconds = cold(["check", "--manifest", str(tmp / "cases.toml")], repeats=1)
    lines.append(f"  check --manifest of 100 cases (the catalogue at 320x240, 33 failing): "
                 f"{seconds:.1f} s (target <= 10 s)")


REPEATED = """
import time, refshade, dataclasses
s = refshade.builtin_scene("die")
s = dataclasses.replace(s, image=dataclasses.replace(s.image, width=512, height=512),
                        shading=dataclasses.replace(s.shading, supersample=1, method="phong"))
times = []
for _ in range(20):
    t = time.perf_counter(); refshade.render(s); times.append(time.perf_counter() - t)
from refshade.engines import lifecycle
print(lifecycle.form(), " ".join(f"{x:.4f}" for x in times))
"""


def with_kernels(form: str | None) -> dict[str, str]:
    """The environment of a fresh process running ``form``'s build (None: refshade's choice,
    the ahead-of-time build where ./setup.sh built it)."""
    env = {k: v for k, v in os.environ.items() if k != "REFSHADE_KERNELS"}
    return env if form is None else {**env, "REFSHADE_KERNELS": form}


def repeated_renders(lines):
    """A library user's loop over ``render(scene)`` in a fresh process, with each build of
    the compiled kernels: the ahead-of-time one from the first call, numba's own started by
    the second (the first in NumPy)."""
    for form in (None, "jit"):
        out = subprocess.run([sys.executable, "-c", REPEATED], capture_output=True, text=True,
                             check=True, env=with_kernels(form)).stdout.split()
        started, times = out[0], [float(x) for x in out[1:]]
        lines.append(f"  a fresh process's first 20 render(scene), Phong die 512^2, kernels "
                     f"{started}: slowest {max(times):.3f} s (call {times.index(max(times)) + 1}; "
                     f"target <= 0.3 s), all 20 {sum(times):.2f} s (target <= 1.5 s); first "
                     f"{times[0]:.3f} s, then median {statistics.median(times[2:]):.4f} s")


@contextlib.contextmanager
def busy_neighbour():
    """A CPU-bound process on every core, spinning, for the duration of the block."""
    spinners = [subprocess.Popen([sys.executable, "-c", "while True: pass"])
                for _ in range(os.cpu_count() or 1)]
    time.sleep(0.5)
    try:
        yield
    finally:
        for p in spinners:
            p.kill()
            p.wait()


def contention(lines):
    s = refshade.builtin_scene("die")
    s = with_overrides(s, width=512, height=512, supersample=1, method="phong")
    quiet = {e: median_of(lambda e=e: refshade.render(s, engine=e)) for e in ("numpy", "numba")}
    with busy_neighbour():
        busy = {e: median_of(lambda e=e: refshade.render(s, engine=e)) for e in ("numpy", "numba")}
    lines.append(f"  Phong die 512^2 with a CPU-bound process on every core: numba {busy['numba']:.4f} s, "
                 f"numpy {busy['numpy']:.4f} s: {busy['numpy'] / busy['numba']:.1f}x (target >= 2x; "
                 f"quiet: numba {quiet['numba']:.4f} s, numpy {quiet['numpy']:.4f} s)")


def check_section(lines):
    lines.append("")
    lines.append("targets of issues 24 and 38 (a failing check in half a second), measured in this run:")
    die = refshade.builtin_scene("die")
    with tempfile.TemporaryDirectory(prefix="refshade-bench-") as folder:
        tmp = Path(folder)
        warm_checks(lines, die, tmp)
        manifest(lines, tmp)
    repeated_renders(lines)
    contention(lines)


def main() -> int:
    lines: list[str] = []
    check_section(lines)
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
