"""The pipeline on one page: scene -> meshes -> eye space -> fragments -> colours -> image.

    tessellate(scene)              world-space meshes, one per object (refshade._eye_space)
    prepare(scene, meshes)         eye space, materials as arrays, lights in eye space
    rasterize(clip, faces, ...)    the visible fragment of each pixel
    flat / gouraud / phong         a colour per fragment
    box filter                     supersampled pixels averaged
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any, Protocol

import numpy as np

from ._checks import SceneError, checking
from ._exact import trace
from ._eye_space import (
    SceneLike,
    as_scene,
    eye_lights,
    local_viewer,
    prepare,
    projection_of,
    tessellate,
    window_depth,
)
from ._limits import check_memory
from ._progress import part, report
from ._raster import Fragments, Frame, Rules, fixed_point_spans, moved_clip, under_rules
from .colorindex import palette_colors
from .engines import choose_engine, lifecycle, numpy_engine
from .engines.interface import Engine
from .lighting import EyeLight, normalize
from .scene import Scene
from .shading import ShadingInput, interpolate
from .shapes import SHAPES
from .transforms import homogeneous, look_at

WARM_SCENE = {"image": {"width": 8, "height": 6}, "lights": [{}], "shading": {"engine": "numba"},
              "objects": [{"shape": "sphere", "segments": 6, "rings": 3},
                          {"shape": "cube"}, {"shape": "cylinder", "segments": 3},
                          {"shape": "die", "subdivisions": 1},
                          {"shape": "die", "subdivisions": 1, "bevel": 0.0}]}
"""A tiny scene with every shape, rendered to compile (or load) the compiled engine's kernels."""


def compile_engine(methods: tuple[str, ...] = ("exact", "flat", "gouraud", "phong"), *,
                   outputs: bool = True) -> float:
    """Compile numba's just-in-time build of the compiled engine's kernels for ``methods``
    (into numba's on-disk cache, or loaded from it) by rendering a tiny scene with each,
    with and without supersampling, with an equation flaw of the diagnosis, and with
    ``outputs`` also with margins and AOVs: every kernel with the defaults. The seconds it
    took (a few when the cache is warm, about a minute when not)."""
    import time

    from .engines.records import Flaw

    start = time.perf_counter()
    with lifecycle.using("jit"):
        for method in methods:
            for supersample in (1, 2):
                render_detailed(WARM_SCENE, method=method, supersample=supersample, aovs=outputs,
                                margins=outputs)
            if method in ("exact", "phong"):
                sample(WARM_SCENE, method=method).shade(flaws=Flaw.SPECULAR_NOT_GATED)
    return time.perf_counter() - start


lifecycle.warm_with(compile_engine)


OVERRIDES = {"method": "shading", "specular": "shading", "supersample": "shading",
             "flat": "shading", "cull": "shading", "engine": "shading", "precision": "shading",
             "width": "image", "height": "image"}


def with_overrides(scene: Scene, **overrides: Any) -> Scene:
    """The scene with shading or image settings replaced; ``None`` values are ignored.

    Keys: ``method``, ``specular``, ``supersample``, ``flat``, ``cull``, ``engine``, ``width``,
    ``height``,
    checked by the same rules as the scene file's ``[shading]`` and ``[image]`` keys.
    """
    given = {k: v for k, v in overrides.items() if v is not None}
    for key in given:
        if key not in OVERRIDES:
            raise SceneError("<override>", key, f"unknown override (known: {', '.join(OVERRIDES)})")
    if not given:
        return scene
    with checking("<override>"):
        shading = dataclasses.replace(scene.shading, **{k: v for k, v in given.items()
                                                        if OVERRIDES[k] == "shading"})
        image = dataclasses.replace(scene.image, **{k: v for k, v in given.items()
                                                    if OVERRIDES[k] == "image"})
    return dataclasses.replace(scene, shading=shading, image=image)


DEFAULT_RULES = Rules()


def render(scene: SceneLike, *, method: str | None = None, specular: str | None = None,
           supersample: int | None = None, flat: str | None = None, cull: str | None = None,
           width: int | None = None, height: int | None = None,
           engine: str | None = None, precision: str | None = None) -> np.ndarray:
    """Render a scene: (height, width, 3) float64, linear, clamped to [0, 1]; row 0 at the top.

    ``scene`` is a :class:`Scene`, the path of a scene file or a dict of its tables.
    Keyword arguments override the scene's ``[shading]`` and ``[image]`` settings. Under
    colour-index lighting (``shading.color_mode = "index"``) the image is the index image
    seen through ``image.palette`` (:func:`render_color_index` gives the indices).
    """
    scene = as_scene(scene)
    rendered = render_detailed(scene, margins=False, method=method, specular=specular,
                               supersample=supersample, flat=flat, cull=cull, width=width,
                               height=height, engine=engine, precision=precision).image
    if scene.shading.color_mode == "index":
        return palette_colors(rendered[..., 0], palette_of(scene), top_index(scene))
    return rendered


def render_color_index(scene: SceneLike, **overrides: Any) -> np.ndarray:
    """Colour-index lighting (OpenGL 2.1, section 2.14.5; :mod:`refshade.colorindex`):
    (height, width) float64 indices, ``image.background_index`` where nothing is drawn;
    the scene's ``shading.color_mode`` need not say ``"index"``. Keyword arguments as for
    :func:`render`."""
    scene = as_scene(scene)
    scene = dataclasses.replace(scene, shading=dataclasses.replace(scene.shading, color_mode="index"))
    return render_detailed(scene, margins=False, **overrides).image[..., 0]


def empty_value(scene: Scene) -> np.ndarray | float:
    """What a pixel holds where nothing is drawn: glClearColor, clamped to [0, 1] as OpenGL
    clamps it when it is set (OpenGL 2.1, section 4.2.3), or glClearIndex."""
    return scene.image.background_index if scene.shading.color_mode == "index" else \
        np.clip(np.asarray(scene.image.background, dtype=np.float64), 0.0, 1.0)


def palette_of(scene: Scene) -> np.ndarray | None:
    return None if scene.image.palette is None else np.asarray(scene.image.palette)


def top_index(scene: Scene) -> float:
    """The largest s_m of the scene's materials: the top of the default grey ramp."""
    tops = [m.color_indexes[2] for obj in scene.objects
            for m in (*SHAPES[obj.shape].materials(obj), obj.back_material)]
    return max(tops, default=1.0)


@dataclasses.dataclass
class Rendered:
    """A render with what cross-checks need besides the image.

    Attributes
    ----------
    image : (H, W, 3) float64 in [0, 1]
    coverage : (H, W) share of each pixel's samples that an object covers
    edge_margin : (H, W) smallest distance, in pixels, from a sample of the pixel to an
        edge of the triangle that owns it (inf where nothing is drawn, for the exact
        method, and when margins were not asked for)
    """

    image: np.ndarray
    coverage: np.ndarray
    edge_margin: np.ndarray
    depth: np.ndarray | None = None
    normal: np.ndarray | None = None


def render_detailed(scene: SceneLike, *, margins: bool = True, aovs: bool = False,
                    **overrides: Any) -> Rendered:
    """:func:`render`, with coverage and (unless ``margins`` is false: they cost a little)
    edge margins (see :class:`Rendered`).

    With ``aovs``, also the depth buffer (window z in [0, 1], 1 where nothing is drawn) and
    the eye-space unit normal used for lighting (the face's own normal for flat shading,
    the interpolated one for Gouraud and Phong, the true surface's for exact; zero where
    nothing is drawn), each averaged over a pixel's samples as the colour is.
    """
    scene = with_overrides(as_scene(scene), **overrides)
    return Sampled(scene, keep=False).shade(margins=margins, aovs=aovs)


SAMPLES_PER_BAND = 1 << 20
"""The compiled engine renders this many samples at a time (rounded to whole pixel rows):
about 200 MB of fragments and temporaries, whatever the image size."""

RAYS_PER_BAND = 1 << 18
"""The exact method traces this many samples at a time: bounded memory, and progress."""

KEEP_SAMPLES = 1 << 24
""":class:`Sampled` keeps the samples of frames up to this many (256 MB of owners and
coverage; the exact method's hits, about 60 bytes a sample, up to 1 GB); larger frames are
sampled again for each shading pass."""

Change = Callable[[ShadingInput], ShadingInput]
"""A substitution of the shading's inputs (lights, materials, light model): the diagnosis
shades its mistakes as changes of the reference's inputs over the same samples."""


class TileSet(Protocol):
    """Pixels shaded alone, laid side by side (:class:`refshade.verify.tiles.Tiles`)."""

    @property
    def count(self) -> int: ...

    @property
    def side(self) -> int: ...

    def band_samples(self, rows: range, ss: int, width: int) -> tuple[np.ndarray, np.ndarray]: ...

    def mosaic(self, image: np.ndarray) -> np.ndarray: ...


def _tile_pixels(samples: np.ndarray, blocks: np.ndarray) -> np.ndarray:
    """Each pixel's samples (``blocks``: (k, ss * ss) indices, in row order) summed in row
    order, then divided: the box filter's sum (:func:`_box_filter`), pixel by pixel."""
    total = samples[blocks[:, 0]]
    for j in range(1, blocks.shape[1]):
        total += samples[blocks[:, j]]
    total /= blocks.shape[1]
    return total


@dataclasses.dataclass
class _KeptSamples:
    """A frame's kept samples, per band (by its first row): the owners or ray hits, each
    sample's coverage, each pixel's coverage. Renders of the same samples under another
    interpolation share them (:meth:`Sampled.under`)."""

    found: dict[int, Any] = dataclasses.field(default_factory=dict)
    sample_coverage: dict[int, np.ndarray] = dataclasses.field(default_factory=dict)
    pixel_coverage: dict[int, np.ndarray] = dataclasses.field(default_factory=dict)
    # the exact method's hits of a set of tiles' samples alone, per band and tiles
    tile_hits: dict[tuple[int, object], Any] = dataclasses.field(default_factory=dict)


class Sampled:
    """A scene's samples found once, shaded any number of times.

    The engine is chosen here, and only here, for every render, check, tile and tool's
    rasterisation (:func:`refshade.engines.choose_engine`), and passed down.
    Rasterising methods tessellate, set up the triangles and run the depth test (each
    sample's owner) a band of rows at a time; the exact method casts its rays. With
    ``keep``, the bands' owners (or hits) are kept, so that :meth:`shade` with other inputs
    (the diagnosis's mistakes, the terms alone) or another shading method over the same
    rasterisation only shades; without it, one :meth:`shade` streams band by band in
    bounded memory.

    ``rows`` (the exact method): only those sample rows, a tile of the image
    (:func:`refshade.tools.execution.render_tiled`), with a tile's memory.
    ``samples`` (width, height): the scene rasterised at that many samples whatever its
    method, for a tool's or a peer's own use of the fragments (:func:`rasterize_scene`).
    Neither counts as a library user's render (:func:`~refshade.engines.lifecycle.count_render`).
    """

    def __init__(self, scene: Scene, *, keep: bool = True, rules: Rules = DEFAULT_RULES,
                 rows: range | None = None, samples: tuple[int, int] | None = None,
                 _like: Sampled | None = None, _frame: Frame | None = None,
                 _kept: _KeptSamples | None = None):
        self.scene, self.rules = scene, rules
        if _like is None and rows is None and samples is None:
            lifecycle.count_render(_left_to_refshade(scene))
        # a scene's samples under other rules are drawn by the engine that drew its own
        self.engine: Engine = choose_engine(scene) if _like is None else _like.engine
        sh = scene.shading
        self.exact = sh.method == "exact" and samples is None
        self.ss = ss = sh.supersample
        self.width, self.height = (scene.image.width * ss, scene.image.height * ss) \
            if samples is None else samples
        self.rows = range(self.height) if rows is None else rows
        self._tile, self._samples_asked = rows, samples          # a twin is asked the same
        if rows is not None and not self.exact:
            raise ValueError("only the exact method renders in tiles of rows")
        # kept samples cost 16 bytes each (owner and coverage) beyond the render's bands:
        # past KEEP_SAMPLES every shading pass finds them again instead (bounded memory)
        self.keep = keep and self.width * self.height <= KEEP_SAMPLES
        compiled = self.engine is not numpy_engine
        at_once = len(self.rows) * self.width if rows is not None \
            else SAMPLES_PER_BAND if compiled and not self.exact else None
        check_memory(scene, samples_at_once=at_once)
        self.engine.start_render()
        self.clear = np.ascontiguousarray(np.broadcast_to(empty_value(scene), 3), dtype=np.float64)
        self.data: ShadingInput | None = None
        self.frame: Frame | None = None
        if self.exact:
            band = max(1, RAYS_PER_BAND // self.width)
            self.lights = eye_lights(scene, look_at(scene.camera.eye, scene.camera.target,
                                                    scene.camera.up))
        else:
            self.data, self.frame = (_like.data, _frame) if _frame is not None and _like is not None \
                else frame_of(scene, self.width, self.height, self.engine, rules,
                              None if _like is None else _like.data)
            # the compiled engine in bands of whole pixel rows: memory bounded by a band
            band = max(ss, (SAMPLES_PER_BAND // self.width) // ss * ss) if compiled else self.height
        self.bands = [range(start, min(start + band, self.rows.stop))
                      for start in range(self.rows.start, self.rows.stop, band)]
        self._store = _KeptSamples() if _kept is None else _kept
        self._kept = self._store.found
        self._sample_coverage = self._store.sample_coverage
        self._pixel_coverage = self._store.pixel_coverage

    def under(self, rules: Rules) -> Sampled:
        """The same scene sampled under other rasterisation ``rules`` (the conformance
        envelope's renders, the rasterisation mistakes): the eye-space inputs are shared, and
        so are the kept owners when only the interpolation differs."""
        if rules == self.rules:
            return self
        if self.exact:
            if rules.snap is not None or rules.ties != DEFAULT_RULES.ties or rules.screen_linear \
                    or rules.depth_bits is not None:
                raise ValueError("a ray-cast scene has no vertices to snap or interpolate, "
                                 "nor a depth buffer")
        elif rules.same_coverage_as == self.rules.same_coverage_as and self.keep:
            assert self.frame is not None
            self._fill()
            frame = Frame(under_rules(self.frame.setup, rules), self.width, self.height,
                          self.engine, rules.depth_levels)
            return Sampled(self.scene, keep=self.keep, rules=rules, rows=self._tile,
                           samples=self._samples_asked, _like=self,
                           _frame=frame, _kept=self._store)
        return Sampled(self.scene, keep=self.keep, rules=rules, rows=self._tile,
                       samples=self._samples_asked, _like=self)

    def same_owners(self, other: Sampled) -> bool:
        """Whether ``other`` (the same scene under other rules) gives every sample the same
        owner: its renders are this one's then, unless only its interpolation differs."""
        if self.exact or other.exact or self.bands != other.bands:
            return False
        return all(np.array_equal(self._samples_of(rows), other._samples_of(rows))
                   for rows in self.bands)

    def _fill(self) -> None:
        """Find and keep every band's owners now (twins share them)."""
        for rows in self.bands:
            self._coverage_of(rows, self._samples_of(rows))

    def _samples_of(self, rows: range) -> Any:
        """A band's owners (rasterised) or ray hits (exact), kept with ``keep``."""
        found = self._kept.get(rows.start)
        if found is None:
            if self.exact:
                found = trace(self.scene, self.width, self.height, rows, self.engine,
                              self.rules)
            else:
                assert self.frame is not None
                found = self.frame.owners(rows)
            if self.keep:
                self._kept[rows.start] = found
        return found

    def _coverage_of(self, rows: range, owner: np.ndarray) -> np.ndarray:
        """Per sample of a band, 1 where an object covers it (kept with ``keep``)."""
        found = self._sample_coverage.get(rows.start)
        if found is None:
            found = (owner >= 0).astype(np.float64)
            if self.keep:
                self._sample_coverage[rows.start] = found
        return found

    def shade(self, change: Change | None = None, *, method: str | None = None,
              flat: str | None = None, flaws: int = 0, margins: bool = False,
              aovs: bool = False) -> Rendered:
        """The render of the samples: shaded by the scene's method (or ``method``, a
        rasterising one, with the constant shading's ``flat`` mode), with the inputs the
        scene gives (changed by ``change``) and the equation's
        :class:`~refshade.engines.records.Flaw` switches ``flaws``."""
        if self.exact:
            return self._shade_exact(change, flaws, aovs)
        assert self.data is not None and self.frame is not None
        sh = self.scene.shading
        method = method or sh.method
        flat = flat or sh.flat
        data = self.data if change is None else change(self.data)
        width, ss = self.width, self.ss
        img = self.scene.image
        whole: Rendered | None = None
        for rows in self.bands:
            with part(rows.start / self.height, rows.stop / self.height):
                owner = self._samples_of(rows)
                coverage = self._coverage_of(rows, owner)
                samples = self.engine.shade_band(data, self.frame.setup, owner, rows, width,
                                                 method, flat, self.clear, flaws)
                if self.rules.span_bits is not None:
                    samples = fixed_point_spans(samples, owner, width, self.rules.span_bits)
                margin = geometry = None
                if margins or aovs:
                    fragments = self.frame.fragments(rows, margins=margins, owner=owner)
                    if margins:
                        margin = np.full(len(owner), np.inf)
                        margin[fragments.pixel - rows.start * width] = fragments.edge_margin
                    if aovs:
                        geometry = _fragment_geometry(self.scene, method, data, fragments,
                                                      len(owner), rows.start * width)
                piece = _box_filter(samples, coverage, margin, ss, width, len(rows), geometry,
                                    self.engine, self._pixel_coverage.get(rows.start))
                if self.keep:
                    self._pixel_coverage[rows.start] = piece.coverage
            report(rows.stop / self.height)                # progress on long renders: a band done
            if len(self.bands) == 1:
                return piece
            if whole is None:                 # the finished image, filled band by band
                h, w = img.height, img.width
                whole = Rendered(np.empty((h, w, piece.image.shape[-1])), np.empty((h, w)),
                                 np.empty((h, w)) if margins else np.broadcast_to(np.inf, (h, w)),
                                 np.empty((h, w)) if aovs else None,
                                 np.empty((h, w, 3)) if aovs else None)
            for name in (f.name for f in dataclasses.fields(Rendered)):
                target = getattr(whole, name)
                if target is not None and target.flags.writeable:    # not the margins' constant
                    target[rows.start // ss:rows.stop // ss] = getattr(piece, name)
        assert whole is not None
        return whole

    def image(self, change: Change | None = None, *, method: str | None = None,
              flat: str | None = None, flaws: int = 0, tiles: TileSet | None = None
              ) -> np.ndarray:
        """The image :meth:`shade` makes, or with ``tiles`` their mosaic (:meth:`shade_tiles`)."""
        if tiles is None:
            return self.shade(change, method=method, flat=flat, flaws=flaws).image
        return self.shade_tiles(tiles, change, method=method, flat=flat, flaws=flaws)

    def shade_tiles(self, tiles: TileSet, change: Change | None = None, *,
                    method: str | None = None, flat: str | None = None,
                    flaws: int = 0) -> np.ndarray:
        """:meth:`shade`'s image on ``tiles`` alone, as their mosaic (``tiles.mosaic``): only
        the tiles' samples are shaded (``shade_band``'s ``at``), each pixel
        box-filtered as :meth:`shade` filters it, so that a tile's pixels are the whole
        render's. Colour stepped along spans (``rules.span_bits``) depends on where each
        run starts, which may lie outside a tile: that render is shaded whole."""
        if self.rules.span_bits is not None:
            return tiles.mosaic(self.shade(change, method=method, flat=flat, flaws=flaws).image)
        ss, width = self.ss, self.width
        out = np.empty((tiles.count * tiles.side * tiles.side, 3))
        if self.exact:
            everything = range(self.height)
            blocks, at = tiles.band_samples(everything, ss, width)
            only = np.zeros(width * self.height, dtype=bool)
            only[blocks.ravel()] = True
            wanted = np.flatnonzero(only)

            def traced(rays: range) -> Any:
                """The band's hits: kept ones, or the tiles' rays alone (kept per tiles)."""
                if rays.start in self._kept:
                    return self._kept[rays.start]
                key = (rays.start, tiles)
                if key not in self._store.tile_hits:
                    lo, hi = np.searchsorted(wanted, (rays.start * width, rays.stop * width))
                    self._store.tile_hits[key] = trace(
                        self.scene, width, self.height, rays, self.engine, self.rules,
                        only=wanted[lo:hi] - rays.start * width)
                return self._store.tile_hits[key]

            image, _, _, _ = render_exact(
                self.scene, width, self.height, self.engine, change=change, flaws=flaws,
                traced=traced, lights=self.lights, only=only)
            out[at] = _tile_pixels(image, blocks)
            return out.reshape(-1, tiles.side, 3)
        assert self.data is not None and self.frame is not None
        sh = self.scene.shading
        data = self.data if change is None else change(self.data)
        for rows in self.bands:
            blocks, at = tiles.band_samples(rows, ss, width)
            if not len(at):
                continue
            samples = self.engine.shade_band(data, self.frame.setup, self._samples_of(rows), rows,
                                             width, method or sh.method, flat or sh.flat,
                                             self.clear, flaws, at=blocks.ravel())
            out[at] = _tile_pixels(samples, np.arange(blocks.size).reshape(blocks.shape))
        return out.reshape(-1, tiles.side, 3)

    def _shade_exact(self, change: Change | None, flaws: int, aovs: bool) -> Rendered:
        image, coverage, margin, geometry = render_exact(
            self.scene, self.width, self.height, self.engine, aovs=aovs, rows=self.rows,
            change=change, flaws=flaws, traced=self._samples_of, lights=self.lights)
        return _box_filter(image, coverage, margin, self.ss, self.width, len(self.rows), geometry,
                           self.engine)


def _left_to_refshade(scene: Scene) -> bool:
    """The scene leaves the engine to refshade (``auto``, float64)."""
    return scene.shading.engine == "auto" and scene.shading.precision == "float64"


def sample(scene: SceneLike, **overrides: Any) -> Sampled:
    """``scene``'s samples, kept to be shaded many times (:class:`Sampled`)."""
    return Sampled(with_overrides(as_scene(scene), **overrides), keep=True)


def _fragment_geometry(scene: Scene, method: str, data: ShadingInput, fragments: Fragments,
                       samples: int, offset: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Per sample, the window depth and the eye-space normal of its fragment (see
    :func:`render_detailed`); 1 and 0 where there is none."""
    depth, normal = np.ones(samples), np.zeros((samples, 3))
    if len(fragments.pixel):
        p, n = interpolate(data, fragments)
        if method == "flat":
            corners = data.positions[data.faces[fragments.face]]
            n = normalize(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]))
        depth[fragments.pixel - offset] = window_depth(p[:, 2], projection_of(scene))
        normal[fragments.pixel - offset] = n
    return depth, normal


def frame_of(scene: Scene, width: int, height: int, engine: Engine,
             rules: Rules = DEFAULT_RULES,
             data: ShadingInput | None = None) -> tuple[ShadingInput, Frame]:
    """Tessellate, move to eye space, clip and set up the triangles of a ``width`` x
    ``height``-sample frame (rasterised a band at a time by :meth:`Frame.owners`), with
    ``engine`` (the scene's, :func:`refshade.engines.choose_engine`) under the
    rasterisation ``rules`` (:class:`~refshade.engines.records.Rules`); ``data``: the
    scene's eye-space inputs, when already at hand."""
    if data is None:
        cam = scene.camera
        view = look_at(cam.eye, cam.target, cam.up)
        data = prepare(scene, tessellate(scene), view, scene.shading.specular)
    clip = moved_clip(homogeneous(projection_of(scene), data.positions), width, height, rules)
    setup = engine.setup_triangles(clip, data.faces, width, height, scene.shading.cull)
    return data, Frame(under_rules(setup, rules), width, height, engine, rules.depth_levels)


def rasterize_scene(scene: Scene, width: int, height: int,
                    margins: bool = False) -> tuple[ShadingInput, Fragments]:
    """Tessellate, move to eye space and rasterise at ``width`` x ``height`` samples (by
    the scene's engine, whatever its method): the fragments a tool or a peer reads."""
    sampled = Sampled(scene, keep=False, samples=(width, height))
    assert sampled.data is not None and sampled.frame is not None
    return sampled.data, sampled.frame.fragments(range(height), margins=margins)


def render_exact(scene: Scene, width: int, height: int, engine: Engine, *, aovs: bool = False,
                 rows: range | None = None,
                 change: Change | None = None, flaws: int = 0,
                 traced: Callable[[range], Any] | None = None,
                 lights: list[EyeLight] | None = None,
                 only: np.ndarray | None = None) -> tuple[
        np.ndarray, np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray] | None]:
    """Method 0 at ``width`` x ``height`` samples: flat sample arrays (image, coverage,
    margin) and, with ``aovs``, (depth, normal) as :func:`render_detailed` describes;
    with ``rows``, only those sample rows (a tile of the image). ``change`` and ``flaws``
    as :meth:`Sampled.shade` takes them; ``traced`` gives a band's hits (kept ones);
    ``only`` (per sample of ``rows``): shade those samples alone, the others left clear.

    Rays are traced in bands of rows; every band is lit by the same equation, so the
    result does not depend on the band size, nor a tile on the others."""
    if lights is None:
        lights = eye_lights(scene, look_at(scene.camera.eye, scene.camera.target, scene.camera.up))
    rows = range(height) if rows is None else rows
    count = width * len(rows)
    image = np.empty((count, 3))
    image[:] = empty_value(scene)
    coverage = np.zeros(count)
    geometry = (np.ones(count), np.zeros((count, 3))) if aovs else None
    band = max(1, RAYS_PER_BAND // width)
    precision = np.float32 if scene.shading.precision == "float32" else np.float64
    for start in range(rows.start, rows.stop, band):
        rays = range(start, min(start + band, rows.stop))
        hit, p, n, front, material, (front_table, back_table) = (
            traced(rays) if traced is not None else trace(scene, width, height, rays, engine))
        offset = (start - rows.start) * width
        samples = np.flatnonzero(hit) + offset
        if only is not None:
            chosen = only[samples]
            samples, p, n, front, material = (samples[chosen], p[chosen], n[chosen],
                                              front[chosen], material[chosen])
        data = ShadingInput(
            positions=p, normals=n, faces=np.zeros((0, 3), np.int64), material_ids=material,
            vertex_material=material, front=front_table, back=back_table, lights=lights,
            global_ambient=np.asarray(scene.light_model.ambient[:3]),
            local_viewer=local_viewer(scene), two_side=scene.light_model.two_side,
            specular_model=scene.shading.specular,
            color_index=scene.shading.color_mode == "index").in_precision(precision)
        if change is not None:
            data = change(data)
        image[samples] = engine.shade_points(data, front, flaws)
        coverage[samples] = 1.0
        if geometry is not None:
            geometry[0][samples] = window_depth(p[:, 2], projection_of(scene))
            geometry[1][samples] = n
        report((rays.stop - rows.start) / len(rows))
    return image, coverage, np.full(count, np.inf), geometry


def _box_filter(image: np.ndarray, coverage: np.ndarray, margin: np.ndarray | None, ss: int, width: int,
                height: int, geometry: tuple[np.ndarray, np.ndarray] | None = None,
                engine: Engine = numpy_engine,
                pixel_coverage: np.ndarray | None = None) -> Rendered:
    """Average ``ss`` x ``ss`` samples per pixel (a box filter, ``engine.box_mean``); margins
    take the minimum; every sample is already in [0, 1] (lit colours are clamped when lit,
    the clear colour by :func:`empty_value`), and so is their mean. Both engines' sums are
    the same, in the same order. ``pixel_coverage``: the coverage's mean, when already at
    hand (a kept band shaded again)."""
    h, w = height // ss, width // ss

    def mean(samples: np.ndarray) -> np.ndarray:
        if ss == 1:
            return samples.reshape(h, w, *samples.shape[1:])
        return engine.box_mean(samples, ss, width, height)

    depth, normal = (None, None) if geometry is None else (mean(geometry[0]), mean(geometry[1]))
    edge = (np.broadcast_to(np.inf, (h, w)) if margin is None
            else margin.reshape(h, ss, w, ss).min(axis=(1, 3)))
    return Rendered(mean(image), mean(coverage) if pixel_coverage is None else pixel_coverage,
                    edge, depth, normal)
