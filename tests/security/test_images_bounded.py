"""Images counted before they are decoded (issue 36, items 2, 3 and 9): a PNG's chunks read
in order with IHDR first and its data inflated no further than IHDR declares, an EXR's every
channel counted, an image's declared size compared with the scene's, and the plugin's stored
references read through the same rules. Each attack runs in a process capped at 1.5 GiB of
address space with a memory limit of 0.5 GiB, and must end in one line within seconds."""

from __future__ import annotations

import os
import resource
import struct
import subprocess
import sys
import zlib
from pathlib import Path

import numpy as np
import pytest

import refshade
from refshade.image import check_png, read_image

from helpers import one_error_line

SCENES = Path(__file__).resolve().parents[2] / "scenes"
DIE = SCENES / "check" / "die.toml"


def _refshade(*args, cwd=None, module="refshade", memory_gb=1.5, limit_gb="0.5", timeout=60):
    cap = int(memory_gb * 2**30)

    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (cap, cap))

    return subprocess.run([sys.executable, "-m", module, *map(str, args)], capture_output=True,
                          text=True, timeout=timeout, preexec_fn=limit, cwd=cwd,
                          env={**os.environ, "REFSHADE_MEMORY_LIMIT_GB": limit_gb})


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def _png(width, height, data: bytes, *, bits=16, before_ihdr: bytes = b"") -> bytes:
    ihdr = struct.pack(">IIBBBBB", width, height, bits, 2, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + before_ihdr + _chunk(b"IHDR", ihdr) + _chunk(b"IDAT", data)
            + _chunk(b"IEND", b""))


def _zeros_compressed(count: int) -> bytes:
    """``count`` zero bytes, deflated piece by piece (never all held)."""
    packer, piece, parts = zlib.compressobj(9), b"\0" * (1 << 20), []
    for _ in range(count >> 20):
        parts.append(packer.compress(piece))
    return b"".join(parts) + packer.flush()


@pytest.fixture(scope="module")
def bomb(tmp_path_factory) -> Path:
    """A 1 x 1 16-bit PNG whose IDAT inflates to 1 GiB (about 1 MB on disk)."""
    path = tmp_path_factory.mktemp("bomb") / "bomb.png"
    path.write_bytes(_png(1, 1, _zeros_compressed(1 << 30)))
    return path


def test_an_idat_bomb_is_refused_while_inflating(bomb):
    with pytest.raises(ValueError, match="inflates past the 1x1 pixels"):
        check_png(bomb)
    done = _refshade("check", DIE, bomb, "--size", "1x1", timeout=30)
    assert done.returncode == 2 and "decompression bomb" in one_error_line(done.stderr)


def test_a_png_whose_ihdr_follows_another_chunk_is_refused(tmp_path):
    path = tmp_path / "late.png"
    rows = zlib.compress(b"\0" + b"\0" * 6)
    path.write_bytes(_png(1, 1, rows, before_ihdr=_chunk(b"tEXt", b"a\0b")))
    with pytest.raises(ValueError, match="first chunk is not IHDR"):
        read_image(path)
    done = _refshade("check", DIE, path, timeout=30)
    assert done.returncode == 2 and "IHDR" in one_error_line(done.stderr)


def test_a_well_formed_png_reads_as_before(tmp_path):
    image = refshade.render(DIE)
    for bits in (8, 16):
        path = refshade.save_image(image, tmp_path / f"die{bits}.png", bits=bits)
        assert check_png(path) == (image.shape[1], image.shape[0])
        values, got = read_image(path)
        assert got == bits and values.shape == image.shape


def test_a_large_png_for_a_small_scene_is_refused_before_decoding(tmp_path):
    """Item 9: 8000 x 8000 16-bit, Paeth-filtered rows of zeros (a few hundred KiB), for a
    240 x 180 scene: refused from IHDR at once, not after a minute of pure-Python decoding."""
    width = height = 8000
    packer, parts = zlib.compressobj(9), []
    row = b"\x04" + b"\0" * (6 * width)            # filter type 4: Paeth
    for _ in range(height):
        parts.append(packer.compress(row))
    path = tmp_path / "huge.png"
    path.write_bytes(_png(width, height, b"".join(parts) + packer.flush()))
    done = _refshade("check", DIE, path, limit_gb="8", memory_gb=2.5, timeout=20)
    assert done.returncode == 2
    assert "8000x8000 pixels, the scene is 240x180" in one_error_line(done.stderr)


def test_an_exr_of_many_channels_counts_every_channel(tmp_path):
    OpenEXR = pytest.importorskip("OpenEXR")
    size = 300
    channels = {f"extra{i:03d}": np.zeros((size, size), np.float32) for i in range(400)}
    channels["RGB"] = np.zeros((size, size, 3), np.float32)
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    path = tmp_path / "many.exr"
    with OpenEXR.File(header, channels) as exr:
        exr.write(str(path))
    del channels
    # 90,000 pixels x (403 channels x 4 bytes + the decoded values) is about 150 MB
    done = _refshade("check", DIE, path, "--size", f"{size}x{size}", limit_gb="0.1", timeout=30)
    assert done.returncode == 2 and "over the memory limit" in one_error_line(done.stderr)


def test_a_stored_reference_is_read_by_the_same_rules(tmp_path, bomb):
    """Item 3: ``--refshade-reference`` with a bomb and with an 8000 x 8000 reference in
    place of the scene's: each test fails in a line, the session does not blow up."""
    scene = tmp_path / "die.toml"
    scene.write_text(DIE.read_text())
    (tmp_path / "test_it.py").write_text(
        "import pytest, refshade\n\n"
        "@pytest.mark.refshade('die.toml')\ndef test_die():\n"
        "    return refshade.render('die.toml')\n")
    generated = _refshade("-p", "no:cacheprovider", "-q", "--refshade-generate", "refs",
                          cwd=tmp_path, module="pytest", limit_gb="4", memory_gb=4, timeout=120)
    assert generated.returncode == 0, generated.stdout + generated.stderr
    [stored] = (tmp_path / "refs").glob("*.png")
    # the bomb declares the scene's own size: only the inflation bound stops it
    idat = bomb.read_bytes()[33 + 8:-12 - 4]
    for name, data in (("bomb", _png(240, 180, idat)),
                       ("huge", _png(8000, 8000, _zeros_compressed(1 << 20)))):
        stored.write_bytes(data)
        done = _refshade("-p", "no:cacheprovider", "-q", "--refshade-reference", "refs",
                         cwd=tmp_path, module="pytest", timeout=60)
        text = done.stdout + done.stderr
        assert done.returncode == 1, (name, text)
        assert "MemoryError" not in text and "INTERNALERROR" not in text, (name, text)
        assert ("decompression bomb" if name == "bomb" else "8000x8000") in text, (name, text)


def test_a_failing_checks_envelope_and_diagnosis_count_against_the_limit(tmp_path):
    """Item 7: a failing 1400 x 1400 check held 1.36 GiB where its render takes 417 MiB.
    Now refused in one line before the envelope runs; the verdict alone still runs."""
    from refshade._pipeline import with_overrides

    scene = with_overrides(refshade.load_scene(DIE), width=1400, height=1400)
    image = tmp_path / "wrong.png"
    refshade.save_image(np.clip(refshade.render(scene) * 1.1, 0, 1), image)
    done = _refshade("check", DIE, image, "--size", "1400x1400", limit_gb="0.9", memory_gb=3,
                     timeout=120)
    assert done.returncode == 2 and "over the memory limit" in one_error_line(done.stderr)
    assert "--strict --no-diagnosis" in done.stderr
    alone = _refshade("check", DIE, image, "--size", "1400x1400", "--strict", "--no-diagnosis",
                      limit_gb="0.9", memory_gb=3, timeout=120)
    assert alone.returncode == 1 and "FAIL" in alone.stdout, alone.stderr
