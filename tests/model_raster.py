"""An independent model rasteriser for the conformance tests: not refshade's.

It draws a scene's triangles one at a time with floating-point edge functions, the way a
small software OpenGL does, with each choice OpenGL 2.1 leaves open made either way:
window coordinates exact or snapped to ``1 / 2**bits`` of a pixel (rounded or truncated),
the tie rule for samples on an edge (the sample nudged right and down, or left and up),
attributes interpolated perspective-correctly (eq. 3.8) or linearly in the window (eq.
3.9), and a supersampled scene's samples on any pattern. Only the colours come from
refshade (its lighting is not what is tested here): the lit vertices, the face colours and
the per-pixel equation of :mod:`refshade.shading`, fed with this rasteriser's fragments.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from refshade import shading
from refshade._eye_space import prepare, projection_of, tessellate
from refshade._pipeline import empty_value
from refshade._raster import Fragments
from refshade.scene import Scene
from refshade.transforms import homogeneous, look_at

REGULAR = "regular"
ROTATED = ((0.375, 0.125), (0.875, 0.375), (0.125, 0.625), (0.625, 0.875))
"""A 2 x 2 rotated-grid pattern (positions inside the pixel), as multisampling hardware uses."""


def _snap(v: np.ndarray, bits: int | None, rounding: str) -> np.ndarray:
    if bits is None:
        return v
    grid = float(1 << bits)
    return (np.floor(v * grid) if rounding == "floor" else np.floor(v * grid + 0.5)) / grid


def model_render(scene: Scene, *, bits: int | None = None, rounding: str = "nearest",
                 tie: str = "right-down", linear: bool = False,
                 pattern: str | tuple[tuple[float, float], ...] = REGULAR,
                 change=None, flaws: int = 0,
                 viewport: tuple[float, float] = (1.0, 1.0), depth_bits: int | None = None,
                 span_bits: int | None = None) -> np.ndarray:
    """(H, W, 3) linear colours of ``scene`` drawn by the model, one sample per pixel at its
    centre (or ``pattern``'s samples, averaged, for a supersampled scene); ``viewport``
    scales GL's window coordinates (origin bottom left), as a wrong viewport transform
    would; ``bits = 0`` snaps to whole pixels. ``depth_bits``: a depth buffer of that many
    bits (window z rounded to ``2^m - 1`` steps, GL_LESS); ``span_bits``: a Gouraud colour
    stepped along each triangle's row span from its left end in fixed point, the step the
    exact gradient truncated to ``2^-span_bits`` of a level, the written level the integer
    part (TinyGL's 8.8 colours at 8)."""
    width, height, ss = scene.image.width, scene.image.height, scene.shading.supersample
    linear = linear or span_bits is not None         # a constant step is linear in the window
    if pattern == REGULAR:
        offsets = tuple(((i + 0.5) / ss, (j + 0.5) / ss) for j in range(ss) for i in range(ss))
    else:
        offsets = pattern
    cam = scene.camera
    data = prepare(scene, tessellate(scene), look_at(cam.eye, cam.target, cam.up),
                   scene.shading.specular)
    if change is not None:
        data = change(data)
    clip = homogeneous(projection_of(scene), data.positions)
    w = clip[:, 3]
    assert np.all(w > 0), "the model draws scenes wholly in front of the eye"
    # GL's window coordinates x = (x_ndc + 1) W / 2, y = (y_ndc + 1) H / 2, then the image's
    # y down
    x = _snap((clip[:, 0] / w + 1.0) * 0.5 * width * viewport[0], bits, rounding)
    y = _snap(height - (clip[:, 1] / w + 1.0) * 0.5 * height * viewport[1], bits, rounding)
    z = 0.5 * (clip[:, 2] / w + 1.0)
    total = np.zeros((height * width, 3))
    for ox, oy in offsets:
        total += _draw(scene, data, x, y, z, w, width, height, ox, oy, tie, linear, flaws,
                       depth_bits, span_bits)
    return (total / len(offsets)).reshape(height, width, 3)


def _draw(scene: Scene, data, x, y, z, w, width, height, ox, oy, tie, linear, flaws,
          depth_bits=None, span_bits=None):
    depth = np.full(height * width, np.inf)
    span_start = np.zeros(height * width, dtype=np.int64)   # the triangle's row span's left end
    span_step = np.zeros((height * width, 3))                # its weights' change per pixel
    face = np.full(height * width, -1)
    weights = np.zeros((height * width, 3))
    front = np.zeros(height * width, dtype=bool)
    nudge = (1.0, 1e-3) if tie == "right-down" else (-1.0, -1e-3)
    cull = scene.shading.cull
    for f, (a, b, c) in enumerate(data.faces):
        xs, ys = x[[a, b, c]], y[[a, b, c]]
        area = (xs[1] - xs[0]) * (ys[2] - ys[0]) - (xs[2] - xs[0]) * (ys[1] - ys[0])
        if area == 0:
            continue
        is_front = area < 0              # counter-clockwise with y up is clockwise with y down
        if (cull == "back" and not is_front) or (cull == "front" and is_front):
            continue
        x0 = max(0, math.floor(xs.min() - ox) - 1)
        x1 = min(width - 1, math.ceil(xs.max() - ox) + 1)
        y0 = max(0, math.floor(ys.min() - oy) - 1)
        y1 = min(height - 1, math.ceil(ys.max() - oy) + 1)
        if x0 > x1 or y0 > y1:
            continue
        ix, iy = np.meshgrid(np.arange(x0, x1 + 1), np.arange(y0, y1 + 1))
        ix, iy = ix.ravel(), iy.ravel()
        px, py = ix + ox, iy + oy
        lam = []
        inside = np.ones(len(px), dtype=bool)
        corners = (a, b, c)
        for k in range(3):          # edge opposite vertex k, as a function positive inside
            i, j = (k + 1) % 3, (k + 2) % 3
            # the shared edge of two triangles is evaluated from the same end in both (the
            # lower vertex index), so that a sample exactly on it is a tie in both, not a
            # hole left by rounding
            s, t, sign = (i, j, 1.0) if corners[i] < corners[j] else (j, i, -1.0)
            edge = sign * ((xs[t] - xs[s]) * (py - ys[s]) - (ys[t] - ys[s]) * (px - xs[s]))
            ex, ey = xs[j] - xs[i], ys[j] - ys[i]
            e = edge / area      # barycentric of k
            de_dx, de_dy = -ey / area, ex / area
            tie_in = (de_dx * nudge[0] + de_dy * nudge[1]) > 0
            inside &= (e > 0) | ((e == 0) & tie_in)
            lam.append(e)
        if not inside.any():
            continue
        lam = np.stack(lam, axis=1)[inside]
        pixel = iy[inside] * width + ix[inside]
        zf = lam @ z[[a, b, c]]
        if depth_bits is not None:
            zf = np.floor(zf * (2.0 ** depth_bits - 1.0) + 0.5)
        rows_in = iy[inside]
        starts = np.full(height, width)
        np.minimum.at(starts, rows_in, ix[inside])
        d_lam = np.array([-(ys[(k + 2) % 3] - ys[(k + 1) % 3]) / area for k in range(3)])
        nearer = zf < depth[pixel]
        pixel, zf, lam = pixel[nearer], zf[nearer], lam[nearer]
        span_start[pixel] = starts[rows_in[nearer]]
        span_step[pixel] = d_lam
        if linear:
            bary = lam
        else:
            q = lam / w[[a, b, c]]
            bary = q / q.sum(axis=1, keepdims=True)
        depth[pixel], face[pixel], weights[pixel], front[pixel] = zf, f, bary, is_front
    covered = np.flatnonzero(face >= 0)
    image = np.empty((height * width, 3))
    image[:] = empty_value(scene)
    fragments = Fragments(covered, face[covered], weights[covered], front[covered], width, height)
    if len(covered):
        method = scene.shading.method
        if method == "flat":
            colour = shading.flat_shading(data, fragments, mode=scene.shading.flat, flaws=flaws)
        elif method == "gouraud" and span_bits is not None:
            colour = _stepped(data, fragments, span_start[covered], span_step[covered], flaws,
                              span_bits)
        elif method == "gouraud":
            colour = shading.gouraud_shading(data, fragments, flaws=flaws)
        else:
            colour = shading.phong_shading(data, fragments, flaws=flaws)
        image[covered] = colour
    return image


def _stepped(data, fragments: Fragments, start, step, flaws, bits):
    """Gouraud colours as a span walker in fixed point writes them: from the colour at the
    span's left end (the window weights moved back ``x - start`` pixels), ``x - start``
    increments of the colour's exact change per pixel, each truncated toward zero to
    ``2^-bits`` of a level; the level written is the integer part."""
    x = fragments.pixel % fragments.width
    back = (x - start)[:, None]
    at_start = dataclasses.replace(fragments, weights=fragments.weights - back * step)
    one_on = dataclasses.replace(at_start, weights=at_start.weights + step)
    c0 = shading.gouraud_shading(data, at_start, flaws=flaws)
    increment = shading.gouraud_shading(data, one_on, flaws=flaws) - c0
    unit = 255.0 * 2.0 ** bits
    value = np.floor(c0 * unit) + back * np.trunc(increment * unit)
    return np.clip(np.floor(value / 2.0 ** bits), 0.0, 255.0) / 255.0
