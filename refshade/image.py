"""Image files: 8- and 16-bit PNG, OpenEXR and NumPy ``.npy``, written so that nothing is half-written.

Values are quantised as OpenGL quantises colour to a fixed-point framebuffer (OpenGL
2.1, section 2.14.9: round to nearest of ``2^b - 1`` levels). A stored image holds
values in its *encoding* (:mod:`refshade.encoding`): linear by default, or sRGB-encoded.
Writing needs only Pillow for 8-bit PNG; 16-bit PNG uses pypng (Pillow reads a 48-bit
PNG as 8-bit) and EXR the OpenEXR project's own bindings (``pip install 'refshade[images]'``).
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from ._files import atomic_save
from ._paths import regular_file_error
from ._version import __version__
from .encoding import encode

FORMATS = (".png", ".exr", ".npy")
"""The image files refshade reads and writes, by suffix."""
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
EIGHT_BIT_MODES = ("1", "L", "LA", "P", "PA", "RGB", "RGBA", "RGBX", "CMYK", "YCbCr", "LAB")
"""Pillow's modes whose channels are 8-bit levels (anything else Pillow would clip)."""


def to_8bit(image: np.ndarray) -> np.ndarray:
    """``round(clip(c, 0, 1) * 255)`` as uint8: OpenGL's conversion of a colour to an
    8-bit fixed-point framebuffer value (OpenGL 2.1, section 2.14.9, round to nearest)."""
    image = np.asarray(image, dtype=np.float64)
    out = np.empty(image.shape, dtype=np.uint8)
    # a block of rows at a time: a 4K image's float temporaries would be gigabytes
    rows = max(1, (1 << 20) // max(1, image[0].size)) if image.ndim > 1 else max(1, len(image))
    for start in range(0, max(len(image), 1) if image.ndim else 1, rows):
        block = image[start:start + rows] if image.ndim else image
        if not np.all(np.isfinite(block)):
            raise ValueError("image holds NaN or infinite values")
        converted = np.rint(np.clip(block, 0.0, 1.0) * 255.0)
        if image.ndim:
            out[start:start + rows] = converted
        else:
            out[...] = converted
    return out


SOFTWARE = "refshade"
"""The PNG ``Software`` text of every image refshade writes: how it recognises its own files."""


def levels(image: np.ndarray) -> np.ndarray:
    """An image as 8-bit levels: a float array is linear colour, rounded by :func:`to_8bit`;
    a uint8 array already holds levels and is taken as it is; any other integer or boolean
    array is refused (TypeError), since its scale is unknown."""
    array = np.asarray(image)
    if array.dtype == np.uint8:
        return array
    if array.dtype.kind in "biu":
        raise TypeError(f"an image of dtype {array.dtype.name}: give floats in [0, 1] (linear) "
                        "or uint8 levels")
    return to_8bit(array)


def quantise(values: np.ndarray, bits: int | None) -> np.ndarray:
    """Values in [0, 1] rounded to ``2^bits - 1`` levels and back (None: kept as floats),
    as OpenGL converts colour to a ``bits``-bit framebuffer (2.1, section 2.14.9)."""
    if bits is None:
        return np.asarray(values, dtype=np.float64)
    top = float((1 << bits) - 1)
    return np.rint(np.clip(values, 0.0, 1.0) * top) / top


def save_image(image: np.ndarray, path: str | os.PathLike[str], *, bits: int = 8,
               encoding: str = "linear") -> Path:
    """Write an (H, W, 3) image (or an (H, W) single channel), atomically, by suffix.

    Parameters
    ----------
    image : floats are linear colour in [0, 1], clipped and rounded as OpenGL rounds
        (a uint8 array is written as the 8-bit levels it holds; other integers are refused)
    path : ``.png`` (``bits`` 8 or 16), ``.exr`` (32-bit float, linear only: OpenEXR
        stores scene-linear values) or ``.npy`` (float64, unclipped range kept as given)
    encoding : ``"linear"`` or ``"srgb"`` (the values stored, :mod:`refshade.encoding`)

    Notes
    -----
    The file is written to a temporary file beside ``path`` and renamed over it, so an
    interrupted or failed write leaves no partial or zero-byte file. PNG and EXR carry
    the text ``Software: refshade`` so that refshade knows it may replace them.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in FORMATS:
        raise ValueError(f"{path}: refshade writes {', '.join(FORMATS)}; not {suffix or 'no suffix'}")
    array = np.asarray(image)
    if not (array.ndim == 2 or (array.ndim == 3 and array.shape[2] == 3)):
        raise ValueError(f"expected an (H, W, 3) or (H, W) image, got shape {array.shape}")
    if array.dtype == np.uint8:
        if suffix != ".png" or bits != 8 or encoding != "linear":
            raise TypeError("a uint8 image holds 8-bit levels; write floats to change format")
        return _save_png(array, path)
    levels(array)                                  # refuses integers, NaN and infinities
    if suffix == ".exr":
        if encoding != "linear":
            raise ValueError(f"{path}: an EXR holds linear values; --encoding srgb is for PNG and .npy")
        return _save_exr(np.ascontiguousarray(array, dtype=np.float32), path)   # OpenEXR reads the raw buffer
    stored = encode(array, encoding)
    if suffix == ".npy":
        return atomic_save(path, lambda f: np.save(f, np.asarray(stored, dtype=np.float64)))
    if bits == 8:
        return _save_png(to_8bit(stored), path)
    if bits != 16:
        raise ValueError(f"a PNG holds 8 or 16 bits per channel, not {bits}")
    return _save_png16(np.rint(np.clip(stored, 0.0, 1.0) * 65535.0).astype(np.uint16), path)


def _software() -> str:
    return f"{SOFTWARE} {__version__}"


def _save_png(pixels: np.ndarray, path: Path) -> Path:
    from PIL import Image, PngImagePlugin

    info = PngImagePlugin.PngInfo()
    info.add_text("Software", _software())
    mode = "RGB" if pixels.ndim == 3 else "L"
    return atomic_save(path, lambda f: Image.fromarray(pixels, mode).save(f, format="PNG",
                                                                         pnginfo=info))


def _save_png16(pixels: np.ndarray, path: Path, texts: dict[str, str] | None = None) -> Path:
    """A 16-bit PNG of (H, W), (H, W, 3) or (H, W, 4) levels, with ``Software`` and the
    ``texts`` as tEXt chunks."""
    import png  # pypng

    h, w = pixels.shape[:2]
    planes = pixels.shape[2] if pixels.ndim == 3 else 1
    writer = png.Writer(w, h, greyscale=planes == 1, alpha=planes == 4, bitdepth=16, compression=6)
    rows = pixels.reshape(h, w * planes)
    entries = {"Software": _software(), **(texts or {})}

    def write(f: Any) -> None:
        # pypng has no text-chunk option: the text chunks go in by hand after IHDR
        chunks = list(png.Reader(bytes=_png_bytes(writer, rows)).chunks())
        text = [(b"tEXt", key.encode("latin-1") + b"\0" + value.encode("latin-1"))
                for key, value in entries.items()]
        png.write_chunks(f, [chunks[0], *text, *chunks[1:]])

    return atomic_save(path, write)


PNG_CHANNELS = {0: 1, 2: 3, 3: 1, 4: 2, 6: 4}
"""Samples per pixel of each PNG colour type (PNG, ISO/IEC 15948, 6.1)."""
ADAM7 = ((0, 0, 8, 8), (4, 0, 8, 8), (0, 4, 4, 8), (2, 0, 4, 4), (0, 2, 2, 4), (1, 0, 2, 2),
         (0, 1, 1, 2))
"""The seven passes of Adam7 interlacing as (x0, y0, dx, dy) (ISO/IEC 15948, 8.2)."""
CHUNK_PIECE = 1 << 20
NOT_IHDR_FIRST = "its first chunk is not IHDR (ISO/IEC 15948, 5.6): not a valid PNG"


def png_inflated_size(width: int, height: int, bit_depth: int, colour_type: int,
                      interlaced: bool) -> int:
    """The bytes a PNG's image data inflates to: each (pass's) row of filtered scanline
    bytes, a filter type byte first (ISO/IEC 15948, 7.2 and 8.2)."""
    bits = PNG_CHANNELS.get(colour_type, 4) * bit_depth
    passes = ADAM7 if interlaced else ((0, 0, 1, 1),)
    total = 0
    for x0, y0, dx, dy in passes:
        w, h = -(-(width - x0) // dx), -(-(height - y0) // dy)
        if w > 0 and h > 0:
            total += h * (1 + -(-w * bits // 8))
    return total


def check_png(path: Path) -> tuple[int, int]:
    """The (width, height) of a PNG, its chunks read in order in bounded memory: IHDR must
    be the first chunk (ISO/IEC 15948, 5.6), and the image data must inflate to no more
    than IHDR declares (inflated piece by piece, the output dropped). ValueError otherwise:
    a decompression bomb is refused before any decoder holds its output."""
    import zlib

    with open(path, "rb", buffering=0) as f:
        if f.read(8) != PNG_SIGNATURE:
            raise ValueError("not a PNG file")
        head = f.read(8)
        if len(head) < 8 or head[4:8] != b"IHDR" or int.from_bytes(head[:4], "big") != 13:
            raise ValueError(NOT_IHDR_FIRST)
        ihdr = f.read(13)
        if len(ihdr) < 13:
            raise ValueError("truncated in its IHDR chunk")
        width, height = int.from_bytes(ihdr[0:4], "big"), int.from_bytes(ihdr[4:8], "big")
        bound = png_inflated_size(width, height, ihdr[8], ihdr[9], ihdr[12] == 1)
        f.seek(4, os.SEEK_CUR)                         # the CRC
        inflater, inflated = zlib.decompressobj(), 0
        while True:
            head = f.read(8)
            if len(head) < 8:
                break
            length, kind = int.from_bytes(head[:4], "big"), head[4:8]
            if kind == b"IEND":
                break
            if kind != b"IDAT":
                f.seek(length + 4, os.SEEK_CUR)
                continue
            left = length
            while left > 0:
                piece = f.read(min(left, CHUNK_PIECE))
                if not piece:
                    raise ValueError("truncated in an IDAT chunk")
                left -= len(piece)
                while piece:
                    try:
                        out = inflater.decompress(piece, bound + 1 - inflated)
                    except zlib.error as exc:
                        raise ValueError(f"its image data is not zlib data ({exc})") from None
                    inflated += len(out)
                    if inflated > bound:
                        raise ValueError(
                            f"its image data inflates past the {width}x{height} pixels its "
                            f"IHDR declares ({bound:,} bytes): a decompression bomb is not read")
                    piece = inflater.unconsumed_tail
                    if inflater.eof:
                        break
            f.seek(4, os.SEEK_CUR)
    return width, height


def read_png16_texts(path: Path) -> tuple[np.ndarray, dict[str, str]]:
    """A 16-bit PNG's levels (H, W, planes) as uint16 and its tEXt entries; its declared
    size within the memory limit and its data within that size (:func:`check_png`) before
    it is decoded."""
    import png  # pypng

    _refuse_over_limit(Path(path), ".png")
    check_png(Path(path))

    texts = {}
    for kind, data in png.Reader(filename=str(path)).chunks():
        if kind == b"tEXt" and b"\0" in data:
            key, value = data.split(b"\0", 1)
            texts[key.decode("latin-1")] = value.decode("latin-1")
    width, height, rows, info = png.Reader(filename=str(path)).asDirect()
    if info["bitdepth"] != 16:
        raise ValueError(f"{path}: a {info['bitdepth']}-bit PNG, not 16-bit")
    pixels = np.vstack([np.asarray(row, dtype=np.uint16) for row in rows]).reshape(
        height, width, info["planes"])
    return pixels, texts


def _png_bytes(writer: Any, rows: np.ndarray) -> bytes:
    import io

    buffer = io.BytesIO()
    writer.write(buffer, rows)
    return buffer.getvalue()


def _save_exr(pixels: np.ndarray, path: Path) -> Path:
    import OpenEXR

    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage,
              "software": _software()}
    channels = {"RGB": pixels} if pixels.ndim == 3 else {"Y": pixels}
    with OpenEXR.File(header, channels) as exr:
        return atomic_save(path, exr.write)


def written_by_refshade(path: str | os.PathLike[str]) -> bool:
    """Whether ``path`` is a PNG or EXR that :func:`save_image` wrote (a ``.npy`` cannot say)."""
    path = Path(path)
    try:
        if path.suffix.lower() == ".exr":
            import OpenEXR

            with OpenEXR.File(str(path)) as exr:
                return str(exr.header().get("software", "")).startswith(SOFTWARE)
        from PIL import Image

        with Image.open(path) as im:
            # text chunks before the image data are in `info` without decoding the pixels
            # (refshade writes its own there); `text` decodes the whole image to find later ones
            software = im.info.get("Software") or getattr(im, "text", {}).get("Software", "")
            return str(software).startswith(SOFTWARE)
    except Exception:  # not an image, unreadable, no OpenEXR: not known to be ours
        return False


def neighbours(image: np.ndarray) -> Iterator[np.ndarray]:
    """The image shifted to each of a pixel's 8 neighbours (edges repeated), as int16."""
    h, w = image.shape[:2]
    padded = np.pad(image.astype(np.int16), ((1, 1), (1, 1), (0, 0)), mode="edge")
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            if dy or dx:
                yield padded[1 + dy:1 + dy + h, 1 + dx:1 + dx + w]


def level_difference(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per pixel, the largest channel difference of two 8-bit images (H, W, C), in levels."""
    return channel_max(np.abs(np.asarray(a).astype(np.int16) - np.asarray(b).astype(np.int16)))


def channel_max(values: np.ndarray) -> np.ndarray:
    """The largest of the last axis's values: (H, W, C) -> (H, W), a channel at a time (a
    reduction over an axis of 3 walks the image 3 values at a time, several times slower)."""
    out = values[..., 0].copy()
    for c in range(1, values.shape[-1]):
        np.maximum(out, values[..., c], out=out)
    return out


def load_image(path: str | os.PathLike[str]) -> np.ndarray:
    """An image file's values as (H, W, 3) float64 (see :func:`read_image`)."""
    return read_image(path)[0]


def read_image(path: str | os.PathLike[str]) -> tuple[np.ndarray, int | None]:
    """Read a PNG (8 or 16 bits, grey or colour, any alpha dropped), an EXR or a ``.npy``.

    Returns
    -------
    values : (H, W, 3) float64, as stored (an integer PNG's levels divided by 2^bits - 1;
        grey repeated on the three channels)
    bits : 8 or 16 for a PNG, None for floats (EXR, ``.npy``): the precision the image
        was stored in, which comparisons keep

    Raises FileNotFoundError, or ValueError with the reason for anything else.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    error = regular_file_error(path)
    if error == "no such file":
        raise FileNotFoundError(path)
    if error:
        raise ValueError(error)
    _refuse_over_limit(path, suffix)
    if suffix == ".npy":
        values, bits = _read_npy(path), None
    elif suffix == ".exr":
        values, bits = _read_exr(path), None
    else:
        with open(path, "rb") as f:
            head = f.read(26)
        if head[:8] == PNG_SIGNATURE and len(head) == 26 and head[24] == 16:
            values, bits = _read_png16(path), 16
        else:
            if head[:8] == PNG_SIGNATURE:
                check_png(path)
            from PIL import Image

            with Image.open(path) as im:
                if im.mode not in EIGHT_BIT_MODES:      # 16-bit TIFF, 32-bit integers, floats
                    raise ValueError(f"{im.format} in mode {im.mode} is not read as 8-bit levels: "
                                     "write a 16-bit PNG, an EXR or a .npy instead")
                values, bits = np.asarray(im.convert("RGB"), dtype=np.float64) / 255.0, 8
    if values.ndim == 2:
        values = np.repeat(values[..., None], 3, axis=2)
    return values, bits


def read_alpha(path: str | os.PathLike[str]) -> np.ndarray | None:
    """A PNG's alpha (H, W) in [0, 1] (an alpha channel, or a palette's or colour key's
    transparency), or None for an image without one (and for EXR and ``.npy``)."""
    path = Path(path)
    if path.suffix.lower() in (".npy", ".exr"):
        return None
    with open(path, "rb") as f:
        head = f.read(26)
    if head[:8] == PNG_SIGNATURE and head[24] == 16:
        import png  # pypng

        width, height, rows, info = png.Reader(filename=str(path)).asDirect()
        if not info.get("alpha"):
            return None
        planes = info["planes"]
        pixels = np.vstack([np.asarray(row, dtype=np.uint16) for row in rows]).reshape(
            height, width, planes)
        return pixels[..., -1].astype(np.float64) / 65535.0
    from PIL import Image

    with Image.open(path) as im:
        if im.mode not in ("RGBA", "LA", "PA") and "transparency" not in im.info:
            return None
        return np.asarray(im.convert("RGBA"), dtype=np.float64)[..., 3] / 255.0


BYTES_PER_DECODED_PIXEL = 64
"""Decoding an image holds its stored samples and the (H, W, 3) float64 values twice (the
read, the conversion): 48 bytes a pixel, and the stored samples, rounded up."""


def declared_size(path: Path, suffix: str) -> tuple[int, int] | None:
    """(width, height) an image file declares in its header, without decoding the pixels
    (PNG's IHDR, an EXR's data window, a .npy's header); None when the header is unreadable
    (the decoder then says why)."""
    try:
        if suffix == ".npy":
            array = np.load(path, mmap_mode="r", allow_pickle=False)
            return (int(array.shape[1]), int(array.shape[0])) if array.ndim >= 2 else None
        if suffix == ".exr":
            import OpenEXR

            with OpenEXR.File(str(path), header_only=True) as exr:
                (x0, y0), (x1, y1) = exr.header()["dataWindow"]
            return int(x1) - int(x0) + 1, int(y1) - int(y0) + 1
        with open(path, "rb") as f:
            head = f.read(24)
    except Exception:  # noqa: BLE001 - any unreadable header: the decoder reports it
        return None
    if head[:8] == PNG_SIGNATURE:
        if head[12:16] != b"IHDR":
            raise ValueError(NOT_IHDR_FIRST)    # a size hidden past other chunks: refused
        return int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")
    try:
        from PIL import Image

        with Image.open(path) as im:            # Pillow reads the header only here
            return im.size
    except Exception:  # noqa: BLE001 - any unreadable header: the decoder reports it
        return None


def exr_channel_count(path: Path) -> int:
    """The channels an EXR's header lists (its reader holds every one as float32 pixels)."""
    try:
        import OpenEXR

        with OpenEXR.File(str(path), header_only=True) as exr:
            return len(exr.header()["channels"])
    except Exception:  # noqa: BLE001 - an unreadable header: the decoder reports it
        return 0


def _refuse_over_limit(path: Path, suffix: str) -> None:
    """ValueError before decoding an image whose declared size would not fit the memory
    limit (a 12000^2 16-bit PNG of 840 KB decodes to 5 GB; an EXR's every channel is read,
    4 bytes a pixel each, so 400 extra channels count)."""
    from ._memory import human_bytes, memory_limit_bytes

    size = declared_size(path, suffix)
    if size is None:
        return
    per_pixel = BYTES_PER_DECODED_PIXEL + (4 * exr_channel_count(path) if suffix == ".exr" else 0)
    need = per_pixel * size[0] * size[1]
    limit = memory_limit_bytes()
    if need > limit:
        raise ValueError(f"declares {size[0]}x{size[1]} pixels, which would need about "
                         f"{human_bytes(need)} to decode, over the memory limit of "
                         f"{human_bytes(limit)} (set REFSHADE_MEMORY_LIMIT_GB to change it)")


def _read_npy(path: Path) -> np.ndarray:
    array = np.load(path, allow_pickle=False)
    if array.dtype.kind not in "fu" or not (array.ndim == 2 or (array.ndim == 3 and
                                                                array.shape[2] in (3, 4))):
        raise ValueError(f"a .npy image is (H, W, 3) floats, got {array.dtype.name} {array.shape}")
    if array.dtype.kind == "u":
        raise ValueError(f"a .npy image holds floats in [0, 1], got {array.dtype.name} levels")
    values = np.asarray(array[..., :3] if array.ndim == 3 else array, dtype=np.float64)
    if not np.all(np.isfinite(values)):
        raise ValueError("the array holds NaN or infinite values")
    return values


def _read_exr(path: Path) -> np.ndarray:
    import OpenEXR

    if not path.is_file():
        raise FileNotFoundError(path)
    try:
        exr = OpenEXR.File(str(path))
    except RuntimeError:
        raise ValueError("not an OpenEXR file") from None
    with exr:                       # the channels' pixels live as long as the file is open
        channels = exr.channels()
        for name in ("RGB", "RGBA", "Y"):
            if name in channels:
                pixels = np.array(channels[name].pixels, dtype=np.float64)
                if not np.all(np.isfinite(pixels)):
                    raise ValueError("the EXR holds NaN or infinite values")
                return pixels[..., :3] if pixels.ndim == 3 else pixels
        names = ", ".join(sorted(channels))
    raise ValueError(f"no RGB or Y channels (it has {names})")


def _read_png16(path: Path) -> np.ndarray:
    import png  # pypng

    check_png(path)             # before pypng, which inflates every IDAT byte it is given

    width, height, rows, info = png.Reader(filename=str(path)).asDirect()
    planes = info["planes"]
    pixels = np.vstack([np.asarray(row, dtype=np.uint16) for row in rows]).reshape(
        height, width, planes)
    colour = pixels[..., :3] if planes >= 3 else pixels[..., 0]
    return colour.astype(np.float64) / 65535.0


def interior_mask(*coverages: np.ndarray, border: int = 2) -> np.ndarray:
    """Pixels fully covered in every coverage map and ``border`` pixels away from any
    pixel that is not: renderers sample silhouettes differently, interiors alike."""
    inside = np.ones_like(np.asarray(coverages[0]), dtype=bool)
    for c in coverages:
        inside &= np.asarray(c) >= 1.0
    for _ in range(border):
        inside = _erode(inside)
    return inside


def _erode(mask: np.ndarray) -> np.ndarray:
    """One step of 4-neighbour erosion; the image border counts as outside."""
    out = mask.copy()
    out[1:] &= mask[:-1]
    out[:-1] &= mask[1:]
    out[:, 1:] &= mask[:, :-1]
    out[:, :-1] &= mask[:, 1:]
    out[0, :] = out[-1, :] = out[:, 0] = out[:, -1] = False
    return out


def silhouette_band(coverage: np.ndarray, width: int = 1) -> np.ndarray:
    """Pixels within ``width`` pixels of an outline: where coverage is partial or changes
    between 4-neighbours."""
    c = np.asarray(coverage)
    band = (c > 0) & (c < 1)
    edge = np.zeros_like(band)
    edge[1:] |= c[1:] != c[:-1]
    edge[:-1] |= c[1:] != c[:-1]
    edge[:, 1:] |= c[:, 1:] != c[:, :-1]
    edge[:, :-1] |= c[:, 1:] != c[:, :-1]
    band |= edge
    for _ in range(width - 1):
        band = ~_erode(~band)
    return band


def erode_square(mask: np.ndarray) -> np.ndarray:
    """Binary erosion by a 3 x 3 square: a pixel stays when it and its 8 neighbours are set;
    outside the image counts as unset (``scipy.ndimage.binary_erosion``'s border)."""
    h, w = mask.shape
    padded = np.zeros((h + 2, w + 2), dtype=bool)
    padded[1:-1, 1:-1] = mask
    rows = padded[:-2] & padded[1:-1] & padded[2:]
    return rows[:, :-2] & rows[:, 1:-1] & rows[:, 2:]


def dilate_square(mask: np.ndarray) -> np.ndarray:
    """Binary dilation by a 3 x 3 square: a pixel is set when it or a neighbour is."""
    h, w = mask.shape
    padded = np.zeros((h + 2, w + 2), dtype=bool)
    padded[1:-1, 1:-1] = mask
    rows = padded[:-2] | padded[1:-1] | padded[2:]
    return rows[:, :-2] | rows[:, 1:-1] | rows[:, 2:]


def connected_regions(mask: np.ndarray, counted: np.ndarray | None = None) -> list[tuple[int, ...]]:
    """The 8-connected regions of ``mask``, in raster order of their first pixel (the order
    of ``scipy.ndimage.label``): ``(x0, y0, x1, y1, pixels, counted)`` each, the bounding box
    inclusive and ``counted`` the region's pixels that are also set in ``counted``.

    Found on runs, not pixels: each row's runs of set pixels, the runs of consecutive rows
    that touch (8-neighbours: overlapping once widened by one pixel), then those pairs
    merged by a union-find that hooks every root to its smallest neighbour and compresses
    the paths, all in array operations (a few rounds, however the regions wind).
    """
    h, w = mask.shape
    padded = np.zeros((h, w + 2), dtype=np.int8)
    padded[:, 1:-1] = mask
    change = np.diff(padded, axis=1)                  # +1 at a run's start, -1 after its end
    start_row, start = np.nonzero(change == 1)
    _, end = np.nonzero(change == -1)                 # the same order: row by row, left to right
    runs = len(start)
    if not runs:
        return []
    stride = w + 2
    key_start = start_row * stride + start
    key_end = start_row * stride + end
    # runs of the next row touching run i: end_j >= start_i and start_j <= end_i (widened by one)
    first = np.searchsorted(key_end, (start_row + 1) * stride + start, side="left")
    last = np.searchsorted(key_start, (start_row + 1) * stride + end, side="right")
    pairs = np.maximum(last - first, 0)
    a = np.repeat(np.arange(runs), pairs)
    b = np.arange(pairs.sum()) - np.repeat(np.cumsum(pairs) - pairs, pairs) + np.repeat(first, pairs)
    parent = np.arange(runs)
    while len(a):
        ra, rb = parent[a], parent[b]
        apart = ra != rb
        if not apart.any():
            break
        np.minimum.at(parent, np.maximum(ra, rb)[apart], np.minimum(ra, rb)[apart])
        while True:
            jumped = parent[parent]
            if np.array_equal(jumped, parent):
                break
            parent = jumped
    roots, region = np.unique(parent, return_inverse=True)
    count = len(roots)
    length = end - start
    pixels = np.bincount(region, weights=length, minlength=count).astype(np.int64)
    x0 = np.full(count, w)
    np.minimum.at(x0, region, start)
    x1 = np.full(count, -1)
    np.maximum.at(x1, region, end - 1)
    y0 = np.full(count, h)
    np.minimum.at(y0, region, start_row)
    y1 = np.full(count, -1)
    np.maximum.at(y1, region, start_row)
    inside = np.zeros(count, dtype=np.int64)
    if counted is not None and counted.any():
        cy, cx = np.nonzero(counted & mask)
        run = np.searchsorted(key_start, cy * stride + cx + 1, side="right") - 1
        inside = np.bincount(region[run], minlength=count)
    return [tuple(int(v) for v in values) for values in zip(x0, y0, x1, y1, pixels, inside)]
