"""Memory limits: refuse a render before allocating it, with the estimate in the message.

The estimate is measured, not guessed: peak traced memory (tracemalloc) of
refshade renders is about 200 bytes per sample (pixels times supersample^2:
candidate pixels, fragments, per-pixel lighting temporaries) and about 640 bytes
per triangle (tessellation, eye-space copies, clipping and set-up arrays). The
constants below round those up.
"""

from __future__ import annotations

from ._checks import SceneError
from ._memory import LIMIT_VARIABLE, human_bytes, memory_limit_bytes
from .scene import Scene, SceneObject
from .shapes import SHAPES

BYTES_PER_SAMPLE = 256
BYTES_PER_TRIANGLE = 700
BYTES_PER_PIXEL = 48
"""The finished image when it is assembled band by band: colour, coverage and margin
(float64), and the 8-bit copy written out."""
def triangle_count(obj: SceneObject) -> int:
    """Triangles an object will tessellate into, from its parameters (or its file's header)."""
    return SHAPES[obj.shape].triangle_count(obj.params)


def check_memory(scene: Scene, *, image: bool = True, samples_at_once: int | None = None) -> None:
    """Raise :class:`SceneError` if the render (or, without ``image``, the tessellation)
    would need more than the limit. ``samples_at_once``: the render holds only that many
    samples' fragments at a time (the compiled engine's bands), and the image."""
    limit = memory_limit_bytes()
    samples = scene.image.width * scene.image.height * scene.shading.supersample**2 if image else 0
    counts = [triangle_count(o) for o in scene.objects]
    reading = [SHAPES[o.shape].reading_bytes(o.params) for o in scene.objects]
    if samples_at_once is not None and image:
        pixels = scene.image.width * scene.image.height
        in_flight = min(samples, samples_at_once + scene.image.width * scene.shading.supersample**2)
        samples_cost = BYTES_PER_SAMPLE * in_flight + BYTES_PER_PIXEL * pixels
    else:
        samples_cost = BYTES_PER_SAMPLE * samples
    # a file's reader is done (and its memory freed but for the mesh) before the render
    # allocates its samples, so the peak is the larger of the two stages
    geometry = BYTES_PER_TRIANGLE * sum(counts)
    estimate = max(samples_cost + geometry, max(reading, default=0) + geometry)
    if estimate <= limit:
        return
    if samples_cost >= max(reading, default=0) and samples_cost >= geometry:
        key = "image"
        what = (f"{scene.image.width}x{scene.image.height} pixels x {scene.shading.supersample}^2 "
                "samples")
    else:
        i = max(range(len(counts)), key=lambda j: BYTES_PER_TRIANGLE * counts[j] + reading[j])
        key, what = f"objects[{i}]", f"about {counts[i]:,} triangles"
        if reading[i]:
            key, what = f"{key}.path", f"{what} (reading the file {scene.objects[i].params['path']})"
    raise SceneError(scene.source, key,
                     f"{what} would need about {human_bytes(estimate)}, over the limit of "
                     f"{human_bytes(limit)} (set {LIMIT_VARIABLE} to change it)")
