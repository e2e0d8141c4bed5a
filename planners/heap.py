"""Keeping the C heap's pages between plans, so that a request does not fault them in again.

A plan's arrays (the samples, the checks' grids, the re-simulation, IPOPT's and MUMPS's
work space, the JSON of the answer) are allocated and freed on every request. glibc's
``malloc`` serves a block of more than ``M_MMAP_THRESHOLD`` bytes (128 KiB at start, raised
dynamically up to 32 MiB by the blocks freed so far) with its own ``mmap`` and returns it to
the kernel when it is freed, and it gives the top of the heap back beyond
``M_TRIM_THRESHOLD``. Memory the kernel hands out again costs a page fault per 4 KiB page on
first touch: a time-limited 200-waypoint plan faulted about 15 000 pages (60 MiB) on its
first call in a process, 3 000-7 000 on later ones, and took 0.17-0.21 s where later calls
took 0.13-0.14 s (``bench/README.md``).

:func:`keep_heap` fixes both thresholds (``mallopt(3)``; setting them also turns the dynamic
adjustment off), so that blocks up to ``MMAP_THRESHOLD`` come from the heap and freed pages
stay mapped up to ``TRIM_THRESHOLD`` of free heap, and then touches ``resident_bytes`` of
heap once, so that the first requests find their pages already there. The cost is resident
memory: the process keeps its largest request's heap, and at least ``resident_bytes``,
between requests. Where ``mallopt`` is missing (a C library other than glibc) it does
nothing.
"""

from __future__ import annotations

import ctypes
from functools import cache

#: ``mallopt`` parameters of glibc's ``<malloc.h>``
_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
#: blocks up to this size [bytes] come from the heap, not from their own ``mmap``
#: (glibc's own ceiling for the dynamic threshold on 64-bit systems)
MMAP_THRESHOLD = 32 << 20
#: free memory at the heap's top kept mapped [bytes]
TRIM_THRESHOLD = 256 << 20
#: heap touched once by :func:`keep_heap` by default [bytes]: about what a time-limited
#: 200-waypoint plan faults in on its first call (60 MiB; with 64 MiB touched it still
#: faults 1 000-1 400 pages, with 128 MiB under 110, for 65 MiB more resident)
RESIDENT_BYTES = 64 << 20
#: most heap :func:`keep_heap` touches [bytes]: half the trim threshold, so that the free top
#: it leaves, and what a request frees above it, stay below the threshold
MAX_RESIDENT_BYTES = TRIM_THRESHOLD // 2
#: the blocks the heap is touched in [bytes]: below ``MMAP_THRESHOLD``, so from the heap
_BLOCK = 16 << 20

_done = 0


@cache
def _libc() -> ctypes.CDLL | None:
    """The process's own symbols (its C library among them), if they include ``mallopt``,
    with ``malloc`` and ``free`` typed for pointers."""
    try:
        libc = ctypes.CDLL(None)
    except OSError:
        return None
    if not hasattr(libc, "mallopt"):
        return None
    libc.malloc.restype = ctypes.c_void_p
    libc.malloc.argtypes = [ctypes.c_size_t]
    libc.free.argtypes = [ctypes.c_void_p]
    return libc


def keep_heap(resident_bytes: int = RESIDENT_BYTES) -> int:
    """Fix glibc's mmap and trim thresholds (``MMAP_THRESHOLD``, ``TRIM_THRESHOLD``) and
    touch ``resident_bytes`` (rounded up to 16 MiB blocks, at most ``MAX_RESIDENT_BYTES``)
    of heap once per process. Returns the bytes of heap touched by this call (0 where glibc's
    ``mallopt`` is missing, or when an earlier call already touched as much)."""
    global _done
    libc = _libc()
    if libc is None:
        return 0
    libc.mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD)
    libc.mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD)
    want = min(max(0, resident_bytes), MAX_RESIDENT_BYTES)
    if want <= _done:
        return 0
    blocks: list[int] = []
    try:
        for _ in range(-(-want // _BLOCK)):
            ptr = libc.malloc(_BLOCK)
            if not ptr:
                break
            ctypes.memset(ptr, 1, _BLOCK)
            blocks.append(ptr)
    finally:
        # freed in reverse order: they merge into the heap's free top, which stays mapped
        for ptr in reversed(blocks):
            libc.free(ptr)
    touched = len(blocks) * _BLOCK
    _done = max(_done, touched)
    return touched
