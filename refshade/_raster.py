"""Triangle rasterisation in NumPy: clipping, coverage, depth, perspective-correct weights.

The conventions are OpenGL 2.1's, chapter 3 and section 2.12-2.13:

* Clip space to window: ``x_w = (x/w + 1) W / 2``; refshade's image row 0 is the
  top, so the image y is ``(1 - y/w) H / 2``. Pixel (x, y) is sampled at its
  centre ``(x + 0.5, y + 0.5)``.
* Triangles are clipped (section 2.13) against the near and far planes and a
  guard band around the viewport (the guard band only bounds coordinates; it is
  invisible). Clipped pieces keep the winding and draw order of their triangle
  and carry their vertices as weights of the original three, so attributes are
  interpolated from the original vertices.
* Coverage uses window coordinates snapped to 1/256 pixel and exact integer
  edge functions, with a bottom-left rule for samples exactly on an edge: two
  triangles that share an edge produce each of its pixels exactly once (3.5.1).
* Facing (3.5.1): counter-clockwise in window coordinates (y up) is front.
* Depth: window z interpolated linearly in screen space (3.5.1, eq. 3.9); the
  nearest fragment wins, the first drawn on a tie (GL_LESS).
* Attributes: perspective-correct barycentric weights (3.5.1, eq. 3.8).
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import TYPE_CHECKING

import numpy as np

from ._progress import report
from .engines.records import Fragments, Rules, Setup
from .transforms import apply_linear

if TYPE_CHECKING:
    from .engines.interface import RasterSteps

__all__ = ["Fragments", "Setup", "Rules", "rasterize", "Frame", "fragments_of", "setup_triangles",
           "moved_clip", "under_rules"]

SUBPIXEL_BITS = 8
SUBPIXEL = 1 << SUBPIXEL_BITS
GUARD_BAND = 4.0
CANDIDATES_PER_CHUNK = 1 << 21


def _clip_planes(g: float = GUARD_BAND) -> np.ndarray:
    """Planes ``dot(plane, (x, y, z, w)) >= 0`` of the clip volume (with the guard band ``g``)."""
    return np.array([
        [0, 0, 1, 1],        # near: z >= -w
        [0, 0, -1, 1],       # far: z <= w
        [-1, 0, 0, g], [1, 0, 0, g], [0, -1, 0, g], [0, 1, 0, g],
    ], dtype=np.float64)


def _gather(a: np.ndarray, order: np.ndarray) -> np.ndarray:
    """Rows of ``a`` (T, 3, ...) with the three vertices reordered per row by ``order`` (T, 3)."""
    return np.take_along_axis(a, order.reshape(order.shape + (1,) * (a.ndim - 2)), axis=1)


def clip_triangles(tri: np.ndarray, weights: np.ndarray, origin: np.ndarray,
                   plane: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Clip triangles (T, 3, 4) against one plane, keeping winding, weights and draw order."""
    d = apply_linear(plane[None, :], tri)[..., 0]          # summed left to right, no BLAS
    inside = d >= 0.0
    count = inside.sum(axis=1)
    if np.all(count == 3):
        return tri, weights, origin
    pieces = [(tri[count == 3], weights[count == 3], origin[count == 3])]

    def lerp(a: np.ndarray, b: np.ndarray, da: np.ndarray, db: np.ndarray) -> np.ndarray:
        t = (da / (da - db))[:, None]
        return a + t * (b - a)

    one = count == 1
    if np.any(one):
        first = np.argmax(inside[one], axis=1)
        order = (first[:, None] + np.arange(3)) % 3
        p, w, dd = _gather(tri[one], order), _gather(weights[one], order), np.take_along_axis(
            d[one], order, axis=1)
        a, b, c = (p[:, k] for k in range(3))
        wa, wb, wc = (w[:, k] for k in range(3))
        da, db, dc = (dd[:, k] for k in range(3))
        pieces.append((np.stack([a, lerp(a, b, da, db), lerp(a, c, da, dc)], 1),
                       np.stack([wa, lerp(wa, wb, da, db), lerp(wa, wc, da, dc)], 1),
                       origin[one]))
    two = count == 2
    if np.any(two):
        first = np.argmin(inside[two], axis=1)           # the outside vertex
        order = (first[:, None] + np.arange(3)) % 3
        p, w, dd = _gather(tri[two], order), _gather(weights[two], order), np.take_along_axis(
            d[two], order, axis=1)
        o, a, b = (p[:, k] for k in range(3))
        wo, wa, wb = (w[:, k] for k in range(3))
        do, da, db = (dd[:, k] for k in range(3))
        pbo, poa = lerp(b, o, db, do), lerp(a, o, da, do)
        wbo, woa = lerp(wb, wo, db, do), lerp(wa, wo, da, do)
        pieces.append((np.stack([a, b, pbo], 1), np.stack([wa, wb, wbo], 1), origin[two]))
        pieces.append((np.stack([a, pbo, poa], 1), np.stack([wa, wbo, woa], 1), origin[two]))
    tri, weights, origin = (np.concatenate(x) for x in zip(*pieces))
    order = np.argsort(origin, kind="stable")
    return tri[order], weights[order], origin[order]


def classify(clip: np.ndarray, faces: np.ndarray, guard: float = GUARD_BAND) -> np.ndarray:
    """Per face: 0 inside every clip plane, 1 crossing one, 2 wholly outside one (a plane
    that all three corners lie outside of, OpenGL 2.1 section 2.13)."""
    planes = _clip_planes(guard)
    distance = apply_linear(planes, clip)                       # (V, planes)
    corner = distance[faces]                                    # (F, 3, planes)
    outside_all = np.any(np.all(corner < 0.0, axis=1), axis=1)
    crossing = np.any(corner < 0.0, axis=(1, 2)) & ~outside_all
    return np.where(outside_all, 2, np.where(crossing, 1, 0)).astype(np.int8)


def clip_to_window(clip: np.ndarray, faces: np.ndarray, code: np.ndarray | None = None,
                   gather: bool = True) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
    """Clip every triangle against the clip volume; only the triangles that cross a plane pay.

    Returns clip coordinates (T, 3, 4), weights of the original vertices (T, 3, 3; None
    when no triangle was clipped: the identity for each) and the original triangle index
    (T,). ``code`` is :func:`classify`'s (an engine's); without ``gather``, when nothing is
    clipped the first array is not built (left empty).
    """
    planes = _clip_planes()
    code = classify(clip, faces) if code is None else code
    outside_all, crossing = code == 2, code == 1
    origin = np.flatnonzero(~outside_all)
    if not np.any(crossing):
        return (clip[faces[origin]] if gather else np.zeros((0, 3, 4))), None, origin
    keep = ~crossing[origin]
    c_origin = origin[~keep]
    c_tri, c_weights = clip[faces[c_origin]], np.broadcast_to(np.eye(3), (len(c_origin), 3, 3))
    for plane in planes:
        c_tri, c_weights, c_origin = clip_triangles(c_tri, c_weights, c_origin, plane)
    kept = origin[keep]
    tri = np.concatenate([clip[faces[kept]], c_tri])
    weights = np.concatenate([np.broadcast_to(np.eye(3), (len(kept), 3, 3)), c_weights])
    origin = np.concatenate([kept, c_origin])
    order = np.argsort(origin, kind="stable")
    return tri[order], weights[order], origin[order]


def moved_clip(clip: np.ndarray, width: int, height: int, rules: Rules) -> np.ndarray:
    """Clip coordinates whose window coordinates are those of ``clip`` under ``rules``
    (:class:`~refshade.engines.records.Rules`): scaled, snapped, and moved against the
    samples' offset, so that every engine's own set-up rasterises them unchanged.

    In GL's window coordinates (y up, OpenGL 2.1 section 2.11.1) ``x_w = (x/w + 1) W / 2``;
    a vertex is moved there and mapped back by ``x = (2 x_w / W - 1) w``. Vertices with
    ``w <= 0`` (behind the eye, clipped away) are left as they are.
    """
    if not rules.moves_geometry:
        return clip
    clip = np.array(clip, dtype=np.float64)
    w = clip[:, 3]
    ahead = w > 0
    wa = w[ahead]
    for axis, size in ((0, width), (1, height)):
        window = (clip[ahead, axis] / wa + 1.0) * (0.5 * size) * rules.scale[axis]
        if rules.snap is not None and rules.truncate:
            # toward the image's top left: GL's y runs up, the image's down
            window = (np.floor(window / rules.snap) * rules.snap if axis == 0 else
                      size - np.floor((size - window) / rules.snap) * rules.snap)
        elif rules.snap is not None:
            window = np.rint(window / rules.snap) * rules.snap
        # a sample moved right (down in the image: -y in GL's window) sees the geometry
        # moved the other way
        window += -rules.offset[0] if axis == 0 else rules.offset[1]
        clip[ahead, axis] = (2.0 * window / size - 1.0) * wa
    return clip


DEFAULT_TIES = Rules().ties


def fixed_point_spans(samples: np.ndarray, owner: np.ndarray, width: int,
                      bits: int) -> np.ndarray:
    """The band's shaded ``samples`` ((n, 3), linear in [0, 1]) as a rasteriser that steps
    colour along spans in fixed point writes them: per row, each run of samples one triangle
    owns (``owner``, flat rows of ``width``) starts from its first sample's colour, truncated
    to ``bits`` fraction bits below a level of 255, and adds the same increment at every
    sample, the exact step truncated toward zero to whole units (a C cast to int); the
    written level is the integer part (the high bits, not rounded).

    This is the 8.8 colour of TinyGL's ``zbuffer.h`` (``ZB_POINT_RED_MAX`` 0xff00: 8
    fraction bits) with the integer increments of its ``ztriangle.h``. The exact step is the
    run's own (its colours are affine along a row when interpolated in the window, eq. 3.9,
    so the ends give it); a run starts again where another triangle hides part of it, and
    the value a real rasteriser carries down the triangle's left edge (stepped the same
    way) is taken exact: the error modelled is the one along the span, ``k`` steps of up to
    ``2^-bits`` of a level each, and the truncation of the written value."""
    unit = 255.0 * 2.0 ** bits
    level = 2.0 ** bits
    n = len(owner)
    x = np.arange(n) % width
    starts = (owner >= 0) & ((x == 0) | (owner != np.roll(owner, 1)))
    covered = np.flatnonzero(owner >= 0)
    if not len(covered):
        return samples
    run = np.cumsum(starts)[covered] - 1                    # each covered sample's run
    first = np.flatnonzero(starts)
    ends = (owner >= 0) & ((x == width - 1) | (owner != np.roll(owner, -1)))
    last = np.flatnonzero(ends)
    length = (last - first)[:, None]
    c0 = samples[first] * unit
    step = np.where(length > 0, (samples[last] * unit - c0) / np.maximum(length, 1), 0.0)
    k = (covered - first[run])[:, None]
    value = np.floor(c0)[run] + k * np.trunc(step)[run]
    out = samples.copy()
    out[covered] = np.clip(np.floor(value / level), 0.0, 255.0) / 255.0
    return out


def under_rules(setup: Setup, rules: Rules) -> Setup:
    """``setup`` (from :func:`moved_clip`'s coordinates) with the tie rule and the
    interpolation of ``rules``.

    Ties: an edge function counts ``E = 0`` where the rule ``(s_a, s_b)`` gives the edge its
    samples instead of where refshade's ``(1, -1)`` does (its constant moves by one unit:
    ``E >= 0`` holds at ``E = 0`` exactly when ``c`` carries no ``-1``). Screen-linear
    interpolation: clip w taken as 1 for every vertex, so that :func:`weight_planes`'s
    ``l_i / w_i`` are the window barycentrics themselves (OpenGL 2.1, eq. 3.9 in place of
    eq. 3.8); depth is interpolated so either way.
    """
    edges, w = setup.edges, setup.w
    if rules.ties != DEFAULT_TIES:
        a, b, c = setup.edges
        s_a, s_b = rules.ties
        own = (a > 0) | ((a == 0) & (b < 0))               # a = -dy, b = dx
        owns = (s_a * a > 0) | ((a == 0) & (s_b * b > 0))
        edges = np.stack([a, b, c + np.where(own & ~owns, -1, 0) + np.where(owns & ~own, 1, 0)])
    if rules.screen_linear:
        w = np.ones_like(setup.w)
    if edges is setup.edges and w is setup.w:
        return setup
    return Setup(x=setup.x, y=setup.y, z=setup.z, w=w, weights=setup.weights,
                 origin=setup.origin, front=setup.front, edges=edges, box=setup.box)


def setup_triangles(clip: np.ndarray, faces: np.ndarray, width: int, height: int,
                    cull: str = "none") -> Setup:
    """Clip, project to the window, cull, snap to the sub-pixel grid, set up edge functions."""
    clip, faces = np.asarray(clip, np.float64), np.asarray(faces)
    tri, given, origin = clip_to_window(clip, faces)
    weights = np.broadcast_to(np.eye(3), (len(origin), 3, 3)) if given is None else given
    w = tri[..., 3]
    x = (tri[..., 0] / w + 1.0) * (0.5 * width)
    y = (1.0 - tri[..., 1] / w) * (0.5 * height)
    z = 0.5 * (tri[..., 2] / w + 1.0)

    fx = np.rint(x * SUBPIXEL).astype(np.int64)
    fy = np.rint(y * SUBPIXEL).astype(np.int64)
    area = (fx[:, 1] - fx[:, 0]) * (fy[:, 2] - fy[:, 0]) - (fy[:, 1] - fy[:, 0]) * (fx[:, 2] - fx[:, 0])
    front = area < 0                   # y points down in the image: counter-clockwise in the window
    keep = area != 0
    if cull == "back":
        keep &= front
    elif cull == "front":
        keep &= ~front
    if not np.all(keep):
        tri, weights, origin, front = tri[keep], weights[keep], origin[keep], front[keep]
        x, y, z, w, fx, fy, area = x[keep], y[keep], z[keep], w[keep], fx[keep], fy[keep], area[keep]
    # positive orientation for coverage: swap vertices 1 and 2 of the others
    swap = np.where((area < 0)[:, None], [0, 2, 1], [0, 1, 2])
    x, y, z, w, fx, fy = (np.take_along_axis(a, swap, axis=1) for a in (x, y, z, w, fx, fy))
    weights = _gather(weights, swap)

    # edge k is opposite vertex k, from vertex k+1 to vertex k+2; E >= 0 means covered,
    # and the -1 on edges that are neither bottom nor left makes E = 0 count only on those.
    # Positive area in y-down image coordinates runs clockwise on the screen: left edges
    # go up (dy < 0), bottom edges go left (dy = 0, dx < 0).
    a_idx, b_idx = np.array([1, 2, 0]), np.array([2, 0, 1])
    dx = fx[:, b_idx] - fx[:, a_idx]
    dy = fy[:, b_idx] - fy[:, a_idx]
    bottom_left = (dy < 0) | ((dy == 0) & (dx < 0))
    edges = np.stack([-dy, dx, dy * fx[:, a_idx] - dx * fy[:, a_idx] + bottom_left - 1])

    half = SUBPIXEL // 2
    x0 = np.clip(-((half - fx.min(axis=1)) // SUBPIXEL), 0, width)
    x1 = np.clip((fx.max(axis=1) - half) // SUBPIXEL, -1, width - 1)
    y0 = np.clip(-((half - fy.min(axis=1)) // SUBPIXEL), 0, height)
    y1 = np.clip((fy.max(axis=1) - half) // SUBPIXEL, -1, height - 1)
    box = np.stack([x0, y0, np.maximum(x1 - x0 + 1, 0), np.maximum(y1 - y0 + 1, 0)])
    return Setup(x=x, y=y, z=z, w=w, weights=weights, origin=origin, front=front,
                 edges=edges, box=box)


def _row_spans(setup: Setup) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Every (triangle, row) pair of the bounding boxes and the covered run of pixels on it.

    On a row, each edge function is affine in the column: E = A px + B with
    A = 256 a, B = 128 a + b sy + c (exact integers), so E >= 0 is a half-line of
    columns whose end is an exact floor division. Intersecting the three half-lines
    and the box gives the run: no pixel outside the triangle is ever generated.
    Returns (triangle, row, first column, count), in drawing order.
    """
    x0, y0, nx, ny = setup.box
    tri = np.repeat(np.arange(len(nx)), ny)
    first_row = np.cumsum(ny) - ny
    row = y0[tri] + (np.arange(len(tri)) - first_row[tri])
    sy = row * SUBPIXEL + SUBPIXEL // 2
    lo = x0[tri].copy()
    hi = x0[tri] + nx[tri] - 1
    a, b, c = setup.edges
    for e in range(3):
        ae = a[tri, e]
        big_a = ae * SUBPIXEL
        big_b = ae * (SUBPIXEL // 2) + b[tri, e] * sy + c[tri, e]
        rising, falling = ae > 0, ae < 0
        safe = np.where(ae == 0, 1, big_a)
        lo = np.where(rising, np.maximum(lo, -(big_b // safe)), lo)
        hi = np.where(falling, np.minimum(hi, big_b // -safe), hi)
        hi = np.where((ae == 0) & (big_b < 0), lo - 1, hi)
    count = np.maximum(hi - lo + 1, 0)
    keep = count > 0
    return tri[keep], row[keep], lo[keep], count[keep]


def covered_runs(setup: Setup) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Yield (triangle, px, py) arrays of every covered sample, chunk by chunk, in draw order.

    Runs of covered pixels per (triangle, row) come from :func:`_row_spans` for all
    triangles at once (no loop over triangles); a chunk holds at most
    ``CANDIDATES_PER_CHUNK`` samples, but never splits a run.
    """
    tri, row, first, count = _row_spans(setup)
    end = np.cumsum(count)
    start = 0
    while start < len(count):
        base = end[start - 1] if start else 0
        stop = max(int(np.searchsorted(end, base + CANDIDATES_PER_CHUNK, side="right")), start + 1)
        n = count[start:stop]
        offsets = np.arange(int(end[stop - 1] - base)) - np.repeat(end[start:stop] - n - base, n)
        yield (np.repeat(tri[start:stop], n), np.repeat(first[start:stop], n) + offsets,
               np.repeat(row[start:stop], n))
        report(float(end[stop - 1]) / float(end[-1]))
        start = stop


def covered_samples(setup: Setup, width: int) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """Yield (pixel, triangle) pairs of every covered sample (see :func:`covered_runs`)."""
    for t, px, py in covered_runs(setup):
        yield py * width + px, t


def depth_planes(setup: Setup) -> np.ndarray:
    """Per triangle (z0, dz/dx, dz/dy) with z = z0 + dz/dx px + dz/dy py (window depth is
    affine in window coordinates, OpenGL 2.1 eq. 3.9)."""
    x, y, z = setup.x, setup.y, setup.z
    ex1, ey1, ez1 = x[:, 1] - x[:, 0], y[:, 1] - y[:, 0], z[:, 1] - z[:, 0]
    ex2, ey2, ez2 = x[:, 2] - x[:, 0], y[:, 2] - y[:, 0], z[:, 2] - z[:, 0]
    area = ex1 * ey2 - ey1 * ex2
    area = np.where(area == 0, 1.0, area)
    dzdx = (ez1 * ey2 - ey1 * ez2) / area
    dzdy = (ex1 * ez2 - ez1 * ex2) / area
    return np.stack([z[:, 0] - dzdx * x[:, 0] - dzdy * y[:, 0], dzdx, dzdy], axis=1)


def rasterize(clip: np.ndarray, faces: np.ndarray, width: int, height: int,
              cull: str = "none", margins: bool = False) -> Fragments:
    """Visible fragments of triangles given by clip-space vertices (this module's NumPy
    steps; an engine's: ``Frame(engine.setup_triangles(...), width, height, engine)``).

    Parameters
    ----------
    clip : (V, 4) float
        Clip coordinates ``P V M [x, y, z, 1]`` of the vertices.
    faces : (F, 3) int
        Triangles in drawing order.
    cull : ``"none"``, ``"back"`` or ``"front"`` (glCullFace with GL_CULL_FACE)
    margins : also compute :attr:`Fragments.edge_margin` (for cross-checks)
    """
    frame = Frame(setup_triangles(clip, faces, width, height, cull), width, height, NUMPY_STEPS)
    return frame.fragments(range(height), margins=margins)


class Frame:
    """Set-up triangles of one frame, rasterised a band of rows at a time by ``engine`` (a
    module of :mod:`refshade.engines`): a band's fragments are exactly the rows' share of
    the whole frame's (each pixel's winner is decided by the triangles covering it alone)."""

    def __init__(self, setup: Setup, width: int, height: int, engine: RasterSteps,
                 depth_levels: float = 0.0):
        self.setup, self.width, self.height, self.engine = setup, width, height, engine
        self.planes = engine.depth_planes(setup)
        self.depth_levels = depth_levels

    def owners(self, rows: range) -> np.ndarray:
        """The set-up triangle owning each pixel of ``rows`` (-1: none): the depth test
        (window z kept to ``depth_levels``, :attr:`~refshade.engines.records.Rules.depth_levels`)."""
        return self.engine.owners(self.setup, self.planes, self.width, self.height, rows,
                                  self.depth_levels)

    def fragments(self, rows: range, *, margins: bool = False,
                  owner: np.ndarray | None = None) -> Fragments:
        """The visible fragment of every covered pixel of ``rows`` (``owner``: the rows'
        :meth:`owners`, when already at hand)."""
        owner = self.owners(rows) if owner is None else owner
        return fragments_of(self.setup, owner, rows, self.width, self.engine, margins=margins,
                            height=self.height)


def fragments_of(setup: Setup, owner: np.ndarray, rows: range, width: int, engine: RasterSteps, *,
                 margins: bool = False, height: int | None = None) -> Fragments:
    """The fragments of the pixels of ``rows`` that ``owner`` gives a triangle: the face,
    the facing and the perspective-correct weights of the original vertices (``engine``'s
    ``weight_planes`` and ``weights``), and with ``margins`` the distance to the edges."""
    s = setup
    height = rows.stop if height is None else height
    covered = np.flatnonzero(owner >= 0)
    pixel, t = covered + rows.start * width, owner[covered]
    if not len(pixel):
        empty = np.zeros(0, dtype=np.int64)
        return Fragments(empty, empty, np.zeros((0, 3)), np.zeros(0, bool), width, height,
                         np.zeros(0))
    # planes only for the triangles that own a pixel (a mask, not a sort)
    owns = np.zeros(len(s.origin), dtype=bool)
    owns[t] = True
    owning = np.flatnonzero(owns)
    slot = np.empty(len(s.origin), dtype=np.int64)
    slot[owning] = np.arange(len(owning))
    original = engine.weights(pixel, engine.weight_planes(s, owning), slot[t], width)
    return Fragments(pixel=pixel, face=s.origin[t], weights=original, front=s.front[t],
                     width=width, height=height,
                     edge_margin=_edge_margin(s, t, pixel, width) if margins else None)


def visible(s: Setup, planes: np.ndarray, width: int, height: int,
            depth_levels: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Every covered pixel (increasing) and the set-up triangle that owns it: the nearest
    fragment, and on a depth tie the first drawn (GL_LESS); with ``depth_levels`` > 0 the
    depths compared are ``rint(z_w levels)``, a fixed-point depth buffer (OpenGL 2.1
    section 2.11.1)."""
    zbuffer = np.full(width * height, np.inf)
    pixels, depths, tris = [], [], []
    for t, px, py in covered_runs(s):
        pixel = py * width + px
        plane = planes[t]
        depth = plane[:, 0] + plane[:, 1] * (px + 0.5) + plane[:, 2] * (py + 0.5)
        if depth_levels:
            depth = np.floor(depth * depth_levels + 0.5)
        np.minimum.at(zbuffer, pixel, depth)
        pixels.append(pixel)
        depths.append(depth)
        tris.append(t)
    if not pixels:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty
    pixel, depth, t = np.concatenate(pixels), np.concatenate(depths), np.concatenate(tris)
    nearest = np.flatnonzero(depth == zbuffer[pixel])
    first = np.full(width * height, len(pixel))
    np.minimum.at(first, pixel[nearest], nearest)
    winner = first[first < len(pixel)]
    return pixel[winner], t[winner]


def owners(setup: Setup, planes: np.ndarray, width: int, height: int, rows: range,
           depth_levels: float = 0.0) -> np.ndarray:
    """The set-up triangle owning each pixel of ``rows`` (-1: none), flat from ``rows.start``:
    the nearest fragment, the first drawn on a tie (:func:`visible`)."""
    pixel, t = visible(setup, planes, width, height, depth_levels)
    owner = np.full(len(rows) * width, -1, dtype=np.int64)
    inside = (pixel >= rows.start * width) & (pixel < rows.stop * width)
    owner[pixel[inside] - rows.start * width] = t[inside]
    return owner


def weights(pixel: np.ndarray, planes: np.ndarray, slot: np.ndarray, width: int) -> np.ndarray:
    """The weights of the original vertices at each pixel's centre: the planes
    ``r_j = a_j + b_j px + c_j py`` of :func:`weight_planes` (triangle ``slot`` of each
    pixel), normalised."""
    r = planes[slot]
    px, py = (pixel % width + 0.5)[:, None], (pixel // width + 0.5)[:, None]
    original = r[:, :, 0] + r[:, :, 1] * px + r[:, :, 2] * py
    original /= np.sum(original, axis=1, keepdims=True)
    return original


def weight_planes(setup: Setup, triangles: np.ndarray) -> np.ndarray:
    """Per triangle, three planes r_j = a + b px + c py whose ratios r_j / sum(r) are the
    perspective-correct weights of the ORIGINAL vertices (OpenGL 2.1, 3.5.1, eq. 3.8).

    Screen barycentrics l_i are affine in (px, py), so are l_i / w_i, and so is
    r_j = sum_i (l_i / w_i) W_ij, with W the clipped pieces' weights of the original
    vertices (which also undoes the orientation swap); sum_j r_j = sum_i l_i / w_i since
    each row of W sums to 1. (len(triangles), 3, 3): [triangle, original vertex, (a, b, c)].
    """
    s = setup
    x, y, w, weights = s.x[triangles], s.y[triangles], s.w[triangles], s.weights[triangles]
    area = (x[:, 1] - x[:, 0]) * (y[:, 2] - y[:, 0]) - (y[:, 1] - y[:, 0]) * (x[:, 2] - x[:, 0])
    area = np.where(area == 0, 1.0, area)
    b1, c1 = (y[:, 2] - y[:, 0]) / area, -(x[:, 2] - x[:, 0]) / area
    b2, c2 = -(y[:, 1] - y[:, 0]) / area, (x[:, 1] - x[:, 0]) / area
    a1 = -(b1 * x[:, 0] + c1 * y[:, 0])
    a2 = -(b2 * x[:, 0] + c2 * y[:, 0])
    barycentric = np.stack([np.stack([1 - a1 - a2, -b1 - b2, -c1 - c2], 1),
                            np.stack([a1, b1, c1], 1), np.stack([a2, b2, c2], 1)], 1)
    q = barycentric / w[:, :, None]                         # [t, i, (a, b, c)]
    # sum over i left to right on every machine (see refshade.lighting.dot)
    return (q[:, 0, None, :] * weights[:, 0, :, None] + q[:, 1, None, :] * weights[:, 1, :, None]
            + q[:, 2, None, :] * weights[:, 2, :, None])


def _edge_margin(s: Setup, t: np.ndarray, pixel: np.ndarray, width: int) -> np.ndarray:
    """Pixels from each sample to the nearest edge of its (snapped) triangle."""
    a, b, c = (e[t].astype(np.float64) for e in s.edges)
    sx = (pixel % width) * SUBPIXEL + SUBPIXEL // 2
    sy = (pixel // width) * SUBPIXEL + SUBPIXEL // 2
    distance = (a * sx[:, None] + b * sy[:, None] + c) / np.hypot(a, b)
    return distance.min(axis=1) / SUBPIXEL


class _NumPySteps:
    """This module's depth test and weights as :class:`~refshade.engines.interface.RasterSteps`
    (the NumPy engine's, :mod:`refshade.engines.numpy_engine`)."""

    depth_planes = staticmethod(depth_planes)
    owners = staticmethod(owners)
    weight_planes = staticmethod(weight_planes)
    weights = staticmethod(weights)


NUMPY_STEPS: RasterSteps = _NumPySteps()
"""The NumPy steps a :class:`Frame` takes where no engine is chosen (:func:`rasterize`)."""
