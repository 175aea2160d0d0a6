"""Rasteriser: exactly-once coverage, perspective-correct interpolation, clipping, depth, facing."""

import numpy as np
import pytest

from refshade import _raster as raster
from refshade.transforms import look_at, perspective


def clip_of(points, view, projection):
    h = np.concatenate([points, np.ones((len(points), 1))], axis=1)
    return h @ (projection @ view).T


def raw_coverage(clip, faces, width, height):
    s = raster.setup_triangles(clip, faces, width, height)
    pixels = [p for p, _ in raster.covered_samples(s, width)]
    return np.concatenate(pixels) if pixels else np.zeros(0, dtype=np.int64)


def ndc_quad_clip(corners_px, width, height):
    """Clip coordinates (w = 1) of points given in image pixel coordinates."""
    x = np.asarray(corners_px, float)
    ndc = np.stack([2 * x[:, 0] / width - 1, 1 - 2 * x[:, 1] / height, np.zeros(len(x)),
                    np.ones(len(x))], axis=1)
    return ndc


@pytest.mark.parametrize("seed", range(20))
def test_shared_edges_cover_each_pixel_exactly_once(seed):
    """A fan of triangles around a centre (random convex polygon) covers each pixel once."""
    g = np.random.default_rng(seed)
    w = h = 48
    angles = (np.arange(9) + g.uniform(-0.4, 0.4, 9)) * (2 * np.pi / 9)   # star-shaped fan
    centre = g.uniform(18, 30, 2)
    ring = centre + g.uniform(8, 22, (9, 1)) * np.stack([np.cos(angles), -np.sin(angles)], 1)
    # snap some vertices to pixel centres and edges so that ties really happen
    ring[::3] = np.floor(ring[::3]) + 0.5
    points = np.concatenate([[centre], ring])
    faces = np.array([[0, 1 + i, 1 + (i + 1) % 9] for i in range(9)])
    pixels = raw_coverage(ndc_quad_clip(points, w, h), faces, w, h)
    assert len(pixels) == len(np.unique(pixels)), "a pixel was produced twice"
    # and no pixel inside the polygon is missed: compare with the union of triangles
    # tested in floating point, away from any edge (ties are the fill rule's business)
    py, px = np.mgrid[0:h, 0:w] + 0.5
    inside_all, near_edge = np.zeros((h, w), bool), np.zeros((h, w), bool)
    for f in faces:
        a, b, c = points[f]
        e = [((q[0] - p[0]) * (py - p[1]) - (q[1] - p[1]) * (px - p[0])) / np.hypot(*(q - p))
             for p, q in ((a, b), (b, c), (c, a))]
        sign = np.sign((b - a)[0] * (c - a)[1] - (b - a)[1] * (c - a)[0])
        # vertices snap to 1/256 pixel, so only points 1/100 pixel inside must be covered
        inside_all |= np.all([sign * ei > 1e-2 for ei in e], axis=0)
        near_edge |= np.any([np.abs(ei) <= 1e-2 for ei in e], axis=0)
    covered = np.zeros(h * w, bool)
    covered[pixels] = True
    covered = covered.reshape(h, w)
    assert np.all(covered[inside_all])
    assert not np.any(covered[~inside_all & ~near_edge])


def test_axis_aligned_edges_through_pixel_centres_follow_the_bottom_left_rule():
    """A square whose edges run exactly through pixel centres: left and bottom edges are in."""
    w = h = 16
    points = np.array([[4.5, 4.5], [10.5, 4.5], [10.5, 10.5], [4.5, 10.5]])
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    pixels = raw_coverage(ndc_quad_clip(points, w, h), faces, w, h)
    assert len(pixels) == len(np.unique(pixels))
    ys, xs = np.divmod(pixels, w)
    assert set(xs) == set(range(4, 10)) and set(ys) == set(range(5, 11))   # 6 x 6, not 7 x 7
    assert len(pixels) == 36


def _tilted_plane():
    """A quad in the plane z = -2 - 0.8 x (world), viewed in perspective."""
    xs = np.array([-1.5, 1.5, 1.5, -1.5])
    ys = np.array([-1.0, -1.0, 1.0, 1.0])
    points = np.stack([xs, ys, -2.0 - 0.8 * xs], 1)
    return points, np.array([[0, 1, 2], [0, 2, 3]])


def _unproject_rays(pixel, width, height, fovy, aspect):
    """Eye-space directions through pixel centres (camera at the origin, looking down -z)."""
    y, x = np.divmod(pixel, width)
    t = np.tan(np.radians(fovy) / 2)
    ndc_x = 2 * (x + 0.5) / width - 1
    ndc_y = 1 - 2 * (y + 0.5) / height
    return np.stack([ndc_x * t * aspect, ndc_y * t, -np.ones_like(ndc_x, dtype=float)], 1)


def test_perspective_correct_interpolation_matches_the_plane():
    points, faces = _tilted_plane()
    width, height, fovy = 80, 60, 70.0
    view, proj = np.eye(4), perspective(fovy, width / height, 0.1, 20.0)
    f = raster.rasterize(clip_of(points, view, proj), faces, width, height)
    assert len(f.pixel) > 1000
    interpolated = np.einsum("ki,kij->kj", f.weights, points[faces[f.face]])
    # the analytic point: the pixel's ray meets the plane z = -2 - 0.8 x
    d = _unproject_rays(f.pixel, width, height, fovy, width / height)
    t = -2.0 / (d[:, 2] + 0.8 * d[:, 0])
    np.testing.assert_allclose(interpolated, t[:, None] * d, rtol=0, atol=1e-12)


def test_interpolation_is_right_on_back_faces_too():
    """Clockwise triangles are re-ordered for coverage; their weights must follow."""
    points, faces = _tilted_plane()
    width, height, fovy = 80, 60, 70.0
    proj = perspective(fovy, width / height, 0.1, 20.0)
    f = raster.rasterize(clip_of(points, np.eye(4), proj), faces[:, ::-1], width, height)
    assert not f.front.any() and len(f.pixel) > 1000
    interpolated = np.einsum("ki,kij->kj", f.weights, points[faces[:, ::-1][f.face]])
    d = _unproject_rays(f.pixel, width, height, fovy, width / height)
    t = -2.0 / (d[:, 2] + 0.8 * d[:, 0])
    np.testing.assert_allclose(interpolated, t[:, None] * d, rtol=0, atol=1e-12)


def test_a_plane_through_the_near_plane_is_clipped_not_dropped():
    """A floor from behind the camera to far in front: clipped, interpolated exactly."""
    width, height, fovy = 64, 48, 60.0
    points = np.array([[-5, -1, 5], [5, -1, 5], [5, -1, -30], [-5, -1, -30]], float)
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    proj = perspective(fovy, width / height, 0.5, 50.0)
    f = raster.rasterize(clip_of(points, np.eye(4), proj), faces, width, height)
    y = f.pixel // width
    assert y.min() > height // 2 - 1 and y.max() == height - 1     # the floor fills the lower half
    assert np.all(np.isfinite(f.weights))
    interpolated = np.einsum("ki,kij->kj", f.weights, points[faces[f.face]])
    d = _unproject_rays(f.pixel, width, height, fovy, width / height)
    np.testing.assert_allclose(interpolated, (-1.0 / d[:, 1])[:, None] * d, atol=1e-9)


def test_the_nearer_surface_wins_whatever_the_order():
    width = height = 16
    near = np.array([[-1, -1, -2], [1, -1, -2], [0, 1, -2]], float)
    far = near + [0, 0, -1]
    proj = perspective(60, 1, 0.1, 10)
    for order in ([near, far], [far, near]):
        points = np.concatenate(order)
        f = raster.rasterize(clip_of(points, np.eye(4), proj), np.array([[0, 1, 2], [3, 4, 5]]),
                             width, height)
        winner = points[[0, 3][np.argmax([o is near for o in order])]][2]
        assert np.all(points[np.array([[0, 1, 2], [3, 4, 5]])[f.face, 0], 2] == winner)


def test_a_depth_tie_goes_to_the_first_drawn():
    width = height = 8
    tri = np.array([[-1, -1, -2], [1, -1, -2], [0, 1, -2]], float)
    f = raster.rasterize(clip_of(np.concatenate([tri, tri]), np.eye(4), perspective(60, 1, 0.1, 10)),
                         np.array([[0, 1, 2], [3, 4, 5]]), width, height)
    assert np.all(f.face == 0)


def test_facing_and_culling():
    width = height = 8
    ccw = np.array([[-1, -1, -2], [1, -1, -2], [0, 1, -2]], float)
    clip = clip_of(ccw, np.eye(4), perspective(60, 1, 0.1, 10))
    front = raster.rasterize(clip, np.array([[0, 1, 2]]), width, height)
    back = raster.rasterize(clip, np.array([[0, 2, 1]]), width, height)
    assert front.front.all() and not back.front.any()
    assert len(front.pixel) == len(back.pixel) > 0
    assert len(raster.rasterize(clip, np.array([[0, 2, 1]]), width, height, cull="back").pixel) == 0
    assert len(raster.rasterize(clip, np.array([[0, 1, 2]]), width, height, cull="front").pixel) == 0


def test_degenerate_triangles_produce_nothing():
    width = height = 8
    points = np.array([[-1, -1, -2], [1, 1, -2], [0, 0, -2], [0.3, 0.3, -2]], float)
    clip = clip_of(points, np.eye(4), perspective(60, 1, 0.1, 10))
    f = raster.rasterize(clip, np.array([[0, 1, 2], [3, 3, 3]]), width, height)
    assert len(f.pixel) == 0


def test_triangle_entirely_behind_the_camera_is_dropped():
    points = np.array([[-1, -1, 2], [1, -1, 2], [0, 1, 2]], float)
    clip = clip_of(points, np.eye(4), perspective(60, 1, 0.1, 10))
    assert len(raster.rasterize(clip, np.array([[0, 1, 2]]), 8, 8).pixel) == 0


def test_look_at_is_glu():
    view = look_at([1, 2, 3], [1, 2, 0], [0, 1, 0])
    np.testing.assert_allclose(view @ [1, 2, 3, 1], [0, 0, 0, 1])
    np.testing.assert_allclose(view @ [1, 2, 0, 1], [0, 0, -3, 1])


@pytest.mark.parametrize("shape", [{"shape": "die", "bevel": 0.2, "subdivisions": 3},
                                   {"shape": "cube", "subdivisions": 5},
                                   {"shape": "sphere", "segments": 40, "rings": 20}])
def test_front_faces_of_a_closed_convex_mesh_cover_each_pixel_once(shape):
    """No cracks, no double hits: the front of a convex closed mesh is one layer."""
    import refshade
    from refshade._eye_space import prepare

    scene = refshade.scene_from_dict({"image": {"width": 96, "height": 72},
                                      "camera": {"eye": [2.5, 2.0, 4.0]},
                                      "objects": [{**shape, "rotate": [[17.0, 1, 2, 3]]}]})
    view = look_at(scene.camera.eye, scene.camera.target, scene.camera.up)
    data = prepare(scene, refshade.tessellate(scene), view, "blinn")
    clip = clip_of(data.positions, np.eye(4), perspective(40.0, 96 / 72, 0.1, 100.0))
    s = raster.setup_triangles(clip, data.faces, 96, 72, cull="back")
    pixels = np.concatenate([p for p, _ in raster.covered_samples(s, 96)])
    assert len(pixels) == len(np.unique(pixels)) > 1000
    # and the silhouette has no holes: every row of it is one run of pixels
    mask = np.zeros(96 * 72, bool)
    mask[pixels] = True
    for row in mask.reshape(72, 96):
        if row.any():
            run = np.flatnonzero(row)
            assert run[-1] - run[0] + 1 == len(run)
