"""How glibc's malloc keeps the memory that frames free (``mallopt``).

A render allocates and frees large arrays (image, depth, ownership, per-triangle set-up,
NumPy temporaries). glibc hands blocks above its mmap threshold back to the system when
they are freed, and trims the heap's free top, so the next frame's arrays are mapped afresh
and every page faulted in again: measured at about 3.5 us a page in a virtual machine,
2,600 faults (9 ms) of a 20 ms frame at 512^2, and 0.25 s of a million triangles' 0.75 s
set-up (280 MB). Keeping freed blocks in the heap for reuse, as a GPU keeps its
framebuffers, removes that cost.
"""

from __future__ import annotations

import os

HEAP_BLOCKS_UP_TO = 256 << 20
"""Allocations up to this size come from the heap, not fresh mappings (``M_MMAP_THRESHOLD``)."""
HEAP_KEPT = 64 << 20
"""Bytes of the heap's free top kept mapped for the next frame (``M_TOP_PAD``)."""

M_TOP_PAD, M_MMAP_THRESHOLD = -2, -3          # glibc's mallopt parameters (malloc.h)
_kept: bool | None = None


def keep_freed_memory() -> bool:
    """Set :data:`HEAP_BLOCKS_UP_TO` and :data:`HEAP_KEPT` once per process; whether glibc took
    them. ``REFSHADE_KEEP_HEAP=0`` leaves malloc as it is, and where the C library is not
    glibc nothing is done.

    This also undoes, in a Dask worker, the ``MALLOC_TRIM_THRESHOLD_=65536`` that Dask's
    nanny sets before starting it (``distributed.nanny.pre-spawn-environ``): a fixed trim
    threshold switches off glibc's adaptive mmap threshold, which made every render there
    1.65x slower.
    """
    global _kept
    if os.environ.get("REFSHADE_KEEP_HEAP", "1") == "0":
        return False
    if _kept is None:
        try:
            import ctypes

            libc = ctypes.CDLL("libc.so.6")
            _kept = bool(libc.mallopt(M_MMAP_THRESHOLD, HEAP_BLOCKS_UP_TO)) and bool(
                libc.mallopt(M_TOP_PAD, HEAP_KEPT))
        except (OSError, AttributeError):
            _kept = False
    return _kept
