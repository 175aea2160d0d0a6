"""4x4 matrices of the OpenGL 2.1 / GLU pipeline (column vectors, ``M @ [x, y, z, 1]``)."""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np
from numpy.typing import ArrayLike


def look_at(eye: ArrayLike, target: ArrayLike, up: ArrayLike) -> np.ndarray:
    """``gluLookAt``: world to eye coordinates, the eye at the origin looking down -z.

    GLU 1.3 specification, section 4.1: f = normalize(target - eye),
    s = normalize(f x up), u = s x f; rows s, u, -f, then a translation by -eye.
    """
    e, t, u_ = (np.asarray(v, dtype=np.float64) for v in (eye, target, up))
    f = t - e
    f = f / np.linalg.norm(f)
    s = np.cross(f, u_)
    s = s / np.linalg.norm(s)
    u = np.cross(s, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = s, u, -f
    m[:3, 3] = -m[:3, :3] @ e
    return m


def perspective(fovy: float, aspect: float, near: float, far: float) -> np.ndarray:
    """``gluPerspective`` (GLU 1.3, section 4.1): eye to clip coordinates.

    f = cot(fovy / 2); diag(f / aspect, f, (far + near) / (near - far), 0) with
    m[2, 3] = 2 far near / (near - far) and m[3, 2] = -1.
    """
    f = 1.0 / np.tan(np.radians(fovy) / 2.0)
    m = np.zeros((4, 4))
    m[0, 0] = f / aspect
    m[1, 1] = f
    m[2, 2] = (far + near) / (near - far)
    m[2, 3] = 2.0 * far * near / (near - far)
    m[3, 2] = -1.0
    return m


def ortho(left: float, right: float, bottom: float, top: float, near: float,
          far: float) -> np.ndarray:
    """``glOrtho`` (OpenGL 2.1, section 2.11.1): eye to clip coordinates, w stays 1.

    diag(2 / (r - l), 2 / (t - b), -2 / (f - n), 1) with the translation
    -((r + l) / (r - l), (t + b) / (t - b), (f + n) / (f - n)) in the last column.
    """
    m = np.eye(4)
    m[0, 0] = 2.0 / (right - left)
    m[1, 1] = 2.0 / (top - bottom)
    m[2, 2] = -2.0 / (far - near)
    m[:3, 3] = [-(right + left) / (right - left), -(top + bottom) / (top - bottom),
                -(far + near) / (far - near)]
    return m


def translation(t: ArrayLike) -> np.ndarray:
    """``glTranslate`` (OpenGL 2.1, section 2.11.2)."""
    m = np.eye(4)
    m[:3, 3] = t
    return m


def rotation(angle_degrees: float, axis: ArrayLike) -> np.ndarray:
    """``glRotate(angle, x, y, z)`` (OpenGL 2.1, section 2.11.2): right-handed about the unit axis."""
    x, y, z = np.asarray(axis, dtype=np.float64) / np.linalg.norm(axis)
    c, s = np.cos(np.radians(angle_degrees)), np.sin(np.radians(angle_degrees))
    r = np.array([
        [x * x * (1 - c) + c, x * y * (1 - c) - z * s, x * z * (1 - c) + y * s],
        [y * x * (1 - c) + z * s, y * y * (1 - c) + c, y * z * (1 - c) - x * s],
        [z * x * (1 - c) - y * s, z * y * (1 - c) + x * s, z * z * (1 - c) + c],
    ])
    m = np.eye(4)
    m[:3, :3] = r
    return m


def scaling(s: Sequence[float]) -> np.ndarray:
    """``glScale`` (OpenGL 2.1, section 2.11.2)."""
    return np.diag([*s, 1.0])


def model_matrix(translate: ArrayLike, rotate: Iterable[Sequence[float]],
                 scale: Sequence[float]) -> np.ndarray:
    """glTranslate, then each glRotate in order, then glScale: ``M = T R_1 ... R_k S``."""
    m = translation(translate)
    for angle, *axis in rotate:
        m = m @ rotation(angle, axis)
    return m @ scaling(scale)


def normal_matrix(m: np.ndarray) -> np.ndarray:
    """Inverse transpose of the upper 3x3 (OpenGL 2.1, section 2.11.3, normal transformation)."""
    return np.linalg.inv(m[:3, :3]).T


def apply_linear(m: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``M v`` for a matrix ``M`` (R, C) and vectors ``v`` (..., C): (..., R), each row summed
    left to right.

    Not ``v @ M.T``: BLAS orders (or fuses) the terms by the CPU, so the last bits would
    depend on the machine (see :func:`refshade.lighting.dot`), and a threaded BLAS leaves its
    threads spinning after a large product, which halves the speed of the compiled
    engine's kernels that run next on the same cores (measured: a 108k-triangle frame's
    set-up 28 ms against 12 ms with one BLAS thread).
    """
    m, v = np.asarray(m, dtype=np.float64), np.asarray(v)
    out = np.empty(v.shape[:-1] + (m.shape[0],), dtype=np.result_type(v, np.float64))
    for i in range(m.shape[0]):
        row = m[i, 0] * v[..., 0]
        for k in range(1, m.shape[1]):
            row = row + m[i, k] * v[..., k]
        out[..., i] = row
    return out


def apply_point(m: np.ndarray, p: np.ndarray) -> np.ndarray:
    """``(M @ [p, 1])[:3]`` for an affine ``M`` (4 x 4 or 3 x 4) and points (..., 3), by
    :func:`apply_linear` and then the translation."""
    m = np.asarray(m, dtype=np.float64)
    return apply_linear(m[:3, :3], p) + m[:3, 3]


def homogeneous(m: np.ndarray, p: np.ndarray) -> np.ndarray:
    """``M @ [p, 1]`` for a 4 x 4 ``M`` (a projection: clip coordinates) and points
    (..., 3): (..., 4), by :func:`apply_linear` and then the last column."""
    m = np.asarray(m, dtype=np.float64)
    return apply_linear(m[:, :3], p) + m[:, 3]
