"""Small geometric helpers that several tests use."""

import importlib.util

import numpy as np
import pytest

from refshade.lighting import normalize


def face_normals(mesh) -> np.ndarray:
    """Unit polygon normals of a mesh (right-hand rule on the winding); zero when degenerate."""
    p = mesh.positions[mesh.faces]
    return normalize(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]))


def mesh_of(obj, **scene):
    """The world-space mesh of one object in an otherwise default scene."""
    import refshade

    return refshade.tessellate(refshade.scene_from_dict({"objects": [obj], **scene}))[0]


def components(faces) -> int:
    """Connected components of triangles sharing a vertex (union-find on vertices)."""
    parent = {}

    def find(a):
        while parent.setdefault(a, a) != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for a, b, c in faces:
        for u, v in ((a, b), (b, c)):
            parent[find(u)] = find(v)
    return len({find(a) for a, _, _ in faces})


def needs(*modules: str) -> pytest.MarkDecorator:
    """Skip unless the optional extras providing ``modules`` are installed (REFSHADE_MINIMAL)."""
    missing = [m for m in modules if importlib.util.find_spec(m) is None]
    return pytest.mark.skipif(bool(missing), reason=f"needs {', '.join(missing)} "
                                                    "(an optional extra: images, reports or validation)")


SMALL = ('name = "small"\n[image]\nwidth = 32\nheight = 24\n[[lights]]\n[[objects]]\n'
         'shape = "sphere"\nsegments = 12\nrings = 6\n')
"""A scene file small enough for command-line tests: a 32 x 24 sphere."""


def small_scene(folder):
    path = folder / "small.toml"
    path.write_text(SMALL)
    return path


def run(capsys, *args):
    """``refshade ARGS`` in this process: (exit status, stdout, stderr)."""
    from refshade.tools import cli

    rc = cli.main([str(a) for a in args])
    out, err = capsys.readouterr()
    return rc, out, err


def one_error_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("refshade: error: "), err
    return lines[0]
