"""Small geometric helpers that several tests use."""

import numpy as np

from refshade.lighting import normalize


def face_normals(mesh) -> np.ndarray:
    """Unit polygon normals of a mesh (right-hand rule on the winding); zero when degenerate."""
    p = mesh.positions[mesh.faces]
    return normalize(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]))
