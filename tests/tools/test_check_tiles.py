"""Issue 38: a clearly failing image is judged on a sample of tiles.

The envelope and the diagnosis are shaded only on the tiles; the verdict must still fail
for certain (pixels found failing on tiles fail in the image), name the same cause as the
whole image's diagnosis, and estimate the whole image's shares within the bound it states.
An image that fails on few pixels is judged whole, as before."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from user_shader import shade_like_a_user, to_levels

import refshade
from refshade._pipeline import with_overrides
from refshade.engines.records import Rules
from refshade.tools import check as check_module
from refshade.tools.check import check_image, sample
from refshade.verify.catalogue import recipes
from refshade.verify.tiles import AT_LEAST, BORDER, FEWEST, PAIRS, TILE, Tiles

SCENES = Path(__file__).resolve().parents[2] / "scenes"


def whole(monkeypatch):
    """Judge every image whole (no tiles), the way the check did before issue 38."""
    monkeypatch.setattr(check_module, "on_tiles", lambda *args, **kwargs: None)


def test_tiles_mirror_each_other_and_are_always_the_same():
    judged = np.zeros((480, 640), dtype=bool)
    judged[100:400, 150:500] = True
    tiles = Tiles.choose(judged)
    again = Tiles.choose(judged)
    assert tiles is not None and np.array_equal(tiles.corners, again.corners)
    top, mirrors = tiles.corners[:tiles.count // 2], tiles.corners[tiles.count // 2:]
    np.testing.assert_array_equal(mirrors[::-1, 0], 480 - TILE - top[:, 0])
    np.testing.assert_array_equal(mirrors[::-1, 1], top[:, 1])
    assert (top[:, 0] + TILE <= 240).all()            # never overlapping their mirrors
    mask = tiles.mask()
    assert mask.sum() == tiles.count * TILE * TILE      # no tile shaded twice
    # a tile's inner pixels are its own, BORDER pixels from every side
    inner = tiles.inner().reshape(tiles.count, TILE, TILE)
    assert inner[0, BORDER:-BORDER, BORDER:-BORDER].all() and inner[0].sum() == (TILE - 2 * BORDER) ** 2
    # a smaller image draws a third of the pairs holding judged pixels (at least FEWEST);
    # one with fewer is judged whole
    middle = np.zeros((240, 320), dtype=bool)
    middle[40:200, 60:260] = True     # 5 rows (y 32 to 96) of 14 tiles (x 48 to 256): 70 pairs
    chosen = Tiles.choose(middle)
    assert chosen.pairs_in_image == 70 and chosen.count == 2 * (70 // AT_LEAST) < 2 * PAIRS
    narrow = np.zeros((240, 320), dtype=bool)
    narrow[40:200, 100:220] = True    # 5 rows of 8 tiles: 40 pairs, a third under FEWEST
    assert 40 // AT_LEAST < FEWEST and Tiles.choose(narrow) is None
    small = np.zeros((48, 64), dtype=bool)
    small[10:40, 10:50] = True
    assert Tiles.choose(small) is None


def test_every_image_step_of_the_catalogue_keeps_the_mosaic():
    """The diagnosis applies the catalogue's image steps (encodings, channels swapped, the
    image upside down) to mosaics: each must give the mosaic of the stepped image."""
    rng = np.random.default_rng(1)
    judged = np.ones((480, 640), dtype=bool)
    tiles = Tiles.choose(judged)
    image = rng.random((480, 640, 3))
    scene = refshade.builtin_scene("die")
    steps = {name: r.image for encoding in ("linear", "srgb")
             for name, r in recipes(scene, encoding).items() if r.image is not None}
    assert {"channels-swapped", "flipped-vertically"} <= set(steps), steps
    for name, step in steps.items():
        np.testing.assert_array_equal(step(tiles.mosaic(image)), tiles.mosaic(step(image)),
                                      err_msg=name)


@pytest.mark.parametrize("engine", ["numpy", "numba"])
@pytest.mark.parametrize("method, supersample", [("phong", 2), ("gouraud", 1), ("flat", 2),
                                                 ("exact", 2)])
def test_a_tile_s_pixels_are_the_whole_render_s(engine, method, supersample):
    """Shading the tiles alone gives, bit for bit, the whole render's pixels there: under
    refshade's rules and under another tie rule and interpolation (an envelope member)."""
    pytest.importorskip(engine)
    scene = with_overrides(refshade.builtin_scene("die"), supersample=supersample,
                           method=method, engine=engine)
    sampled = sample(scene)
    whole_render = sampled.shade()
    tiles = Tiles.choose(whole_render.coverage > 0)
    assert tiles is not None
    np.testing.assert_array_equal(sampled.shade_tiles(tiles), tiles.mosaic(whole_render.image))
    if method != "exact":
        twin = sampled.under(Rules(ties=(-1, 1), screen_linear=True))
        np.testing.assert_array_equal(twin.shade_tiles(tiles), tiles.mosaic(twin.shade().image))


def test_a_clearly_failing_die_is_judged_on_tiles_within_its_bound(monkeypatch):
    die = refshade.builtin_scene("die")
    bright = np.clip(refshade.render(die) * 1.1, 0.0, 1.0)
    tiled = check_image(die, bright)
    whole(monkeypatch)
    full = check_image(die, bright)
    assert not tiled.passed and not full.passed
    assert tiled.estimated is not None and full.estimated is None
    e = tiled.estimated
    assert e.tiles == 2 * PAIRS and 0 < e.judged < e.of == full.smooth_pixels
    # the within share to the bound it states (1.96 standard errors: a 95 % bound; this
    # image's draw is fixed, so the test is deterministic)
    assert abs(tiled.share_within - full.share_within) <= e.bound, (tiled.share_within,
                                                                     full.share_within, e)
    # the bias: refshade's render's (exact), moved by the envelope's part estimated on the
    # tiles; that part is a fraction of a level (the envelope's renders differ from
    # refshade's by a level or two where they differ), so the estimate is within a third
    # of the bias bound (0.75 levels) of the whole image's
    np.testing.assert_allclose(tiled.bias, full.bias, atol=0.25)
    assert [type(f) for f in tiled.failures] == [type(f) for f in full.failures]
    assert tiled.as_json()["estimated"]["tiles"] == 2 * PAIRS and full.as_json()["estimated"] is None
    assert f"fails for certain on {2 * PAIRS} tiles" in tiled.report()


@pytest.mark.parametrize("path, mistake", [("check/die.toml", "ambient-missing"),
                                           ("check/die.toml", "viewer-reversed"),
                                           ("check/spot-card.toml", "spot-ignored"),
                                           ("check/die.toml", "flipped-vertically")])
def test_a_mistake_judged_on_tiles_is_named_as_the_whole_image_names_it(monkeypatch, path,
                                                                         mistake):
    # at 640 x 480: the catalogue's own size has too few tiles for a sample to pay
    scene = with_overrides(refshade.load_scene(SCENES / path), width=640, height=480)
    image = to_levels(shade_like_a_user(scene, mistake))
    tiled = check_image(scene, image)
    whole(monkeypatch)
    full = check_image(scene, image)
    assert tiled.estimated is not None, tiled.report()
    assert full.causes and full.causes[0].id == mistake, full.report()
    assert tiled.causes and tiled.causes[0].id == mistake, tiled.report()


def test_an_image_failing_on_few_pixels_is_judged_whole():
    """A blob of wrong pixels (a bug however small) fails on a small share: the tiles may
    miss it, so the image is judged whole and its region found exactly."""
    die = refshade.builtin_scene("die")
    image = refshade.render(die)
    image[240:250, 300:310] = np.clip(image[240:250, 300:310] + 0.2, 0.0, 1.0)
    verdict = check_image(die, image)
    assert not verdict.passed and verdict.estimated is None
    assert verdict.regions and verdict.regions[0].eroded
