"""OBJ reading against trimesh (issue 28): load time and peak memory, in one run.

    .venv/bin/python bench/mesh_speed.py               # prints a Markdown table
    .venv/bin/python bench/mesh_speed.py MODEL.obj ...  # and rows for the files given

Generated models of about 10k, 100k and 1M triangles, written as a scanned model is (bare
``v`` and ``f`` lines, no normals, no smoothing groups) and as an exporter writes one
(``vn`` lines and ``f v//vn`` corners); the same sphere with a thousand materials in an MTL
library (a ``usemtl`` and an ``s 1`` every hundred faces), and as a GLB with normals
(written by trimesh). refshade's reader (:func:`refshade.meshfiles.
read_mesh_file`: the arrays a render uses, warnings included) against ``trimesh.load``
(``process=False``: its own parse, without merging). Times are the best of three; the peak
is the largest allocation NumPy and Python made during one load (tracemalloc). Not a unit
test: the numbers are the machine's.
"""

from __future__ import annotations

import sys
import tempfile
import time
import tracemalloc
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from refshade.meshfiles import read_mesh_file  # noqa: E402


def grid_sphere(triangles: int) -> tuple[np.ndarray, np.ndarray]:
    """A UV sphere of about ``triangles`` triangles: positions and faces (zero-based)."""
    rings = max(int(np.sqrt(triangles / 4)), 2)
    segments = 2 * rings
    theta = np.linspace(0, np.pi, rings + 1)
    phi = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    positions = np.stack([np.sin(t) * np.cos(p), np.cos(t), np.sin(t) * np.sin(p)], -1).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(rings), np.arange(segments), indexing="ij")
    a = i * segments + j
    b = i * segments + (j + 1) % segments
    c, d = a + segments, b + segments
    faces = np.concatenate([np.stack([a, c, b], -1).reshape(-1, 3), np.stack([b, c, d], -1).reshape(-1, 3)])
    return positions, faces


def write_obj(path: Path, positions: np.ndarray, faces: np.ndarray, normals: bool) -> Path:
    with open(path, "w") as f:
        np.savetxt(f, positions, fmt="v %.6f %.6f %.6f")
        if normals:
            np.savetxt(f, positions, fmt="vn %.6f %.6f %.6f")
            corners = np.repeat(faces + 1, 2, axis=1)
            np.savetxt(f, corners, fmt="f %d//%d %d//%d %d//%d")
        else:
            np.savetxt(f, faces + 1, fmt="f %d %d %d")
    return path


def write_obj_with_materials(folder: Path, positions: np.ndarray, faces: np.ndarray,
                              count: int = 1000) -> Path:
    with open(folder / "many.mtl", "w") as f:
        for i in range(count):
            f.write(f"newmtl m{i}\nKa 0.1 0.1 0.1\nKd {i / count:.3f} 0.5 0.5\nKs 0.3 0.3 0.3\n"
                    "Ns 30\nillum 2\n")
    path = folder / "many.obj"
    with open(path, "w") as f:
        f.write("mtllib many.mtl\n")
        np.savetxt(f, positions, fmt="v %.6f %.6f %.6f")
        for i, chunk in enumerate(np.array_split(faces + 1, count)):
            f.write(f"usemtl m{i}\ns 1\n")
            np.savetxt(f, chunk, fmt="f %d %d %d")
    return path


def write_glb(path: Path, positions: np.ndarray, faces: np.ndarray) -> Path:
    import trimesh

    trimesh.Trimesh(positions, faces, process=False).export(path, include_normals=True)
    return path


def measure(load, path: Path) -> tuple[float, float]:
    best = float("inf")
    for _ in range(3):
        start = time.perf_counter()
        load(path)
        best = min(best, time.perf_counter() - start)
    tracemalloc.start()
    load(path)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return best, peak / 2**20


def main() -> None:
    import trimesh

    def refshade_load(path: Path) -> None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            read_mesh_file(path)

    def trimesh_load(path: Path) -> None:
        trimesh.load(path, process=False, force="mesh")

    print("| model | triangles | refshade (s) | trimesh (s) | ratio | refshade peak (MiB) | "
          "trimesh peak (MiB) |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        models = []
        for size in (10_000, 100_000, 1_000_000):
            positions, faces = grid_sphere(size)
            models += [("bare v, f", len(faces), write_obj(folder / f"b{size}.obj", positions, faces, False)),
                       ("v//vn", len(faces), write_obj(folder / f"n{size}.obj", positions, faces, True))]
            if size == 100_000:
                models.append(("1000 materials (MTL), s 1", len(faces),
                               write_obj_with_materials(folder, positions, faces)))
            if size >= 100_000:
                models.append(("GLB with normals", len(faces), write_glb(folder / f"g{size}.glb",
                                                                          positions, faces)))
        for name in sys.argv[1:]:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                models.append((Path(name).name, len(read_mesh_file(Path(name)).faces), Path(name)))
        for kind, triangles, path in models:
            ours, our_peak = measure(refshade_load, path)
            theirs, their_peak = measure(trimesh_load, path)
            print(f"| {kind} | {triangles:,} | {ours:.3f} | {theirs:.3f} | {ours / theirs:.2f}x "
                  f"| {our_peak:.0f} | {their_peak:.0f} |")


if __name__ == "__main__":
    main()
