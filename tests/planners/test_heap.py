"""planners.heap: after keep_heap, freed heap pages stay mapped, so a block allocated again
costs no page faults, and the touched heap serves the first blocks without any; with glibc's
defaults every larger block gets its own mapping and faults every page in.

Each case runs in a fresh interpreter: the thresholds are process-wide and one-way."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from typing import Any

import pytest

from planners import heap

#: blocks of growing size, each written and freed: above glibc's initial mmap threshold
#: (128 KiB) and below MMAP_THRESHOLD. Written through ctypes, not NumPy, which asks for huge
#: pages on large arrays (fewer, larger faults).
SIZES_MIB = (8, 16, 24, 24)
_PROBE = textwrap.dedent(
    """
    import ctypes, json, resource, sys
    from planners.heap import keep_heap
    touched = [keep_heap(int(a)) for a in sys.argv[1:]]
    libc = ctypes.CDLL(None)
    libc.malloc.restype = ctypes.c_void_p
    libc.malloc.argtypes = [ctypes.c_size_t]
    libc.free.argtypes = [ctypes.c_void_p]
    def faults():
        return resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    class MallInfo2(ctypes.Structure):
        _fields_ = [(name, ctypes.c_size_t) for name in (
            "arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks", "fsmblks",
            "uordblks", "fordblks", "keepcost")]
    try:
        libc.mallinfo2.restype = MallInfo2
        top = libc.mallinfo2().keepcost  # the heap's free top chunk, touched by imports
    except AttributeError:
        top = 0
    out = []
    for mib in SIZES_MIB:
        f0 = faults()
        ptr = libc.malloc(mib << 20)
        ctypes.memset(ptr, 1, mib << 20)
        out.append((faults() - f0) / ((mib << 20) // 4096))
        libc.free(ptr)
    print(json.dumps({"touched": touched, "faults": out, "top": top}))
    """
).replace("SIZES_MIB", repr(SIZES_MIB))


def _probe(*resident: int) -> dict[str, Any]:
    """keep_heap(each of ``resident``) in a fresh interpreter, then the blocks: the bytes each
    call touched, each block's page faults per 4 KiB page it spans, and the heap's free top
    chunk before the first block (glibc's ``mallinfo2().keepcost``; 0 without it)."""
    done = subprocess.run(
        [sys.executable, "-c", _PROBE, *map(str, resident)],
        capture_output=True,
        text=True,
        check=True,
        timeout=120,
    )
    out: dict[str, Any] = json.loads(done.stdout)
    return out


@pytest.fixture(scope="module")
def glibc() -> None:
    if heap._libc() is None:
        pytest.skip("no glibc mallopt in this process's C library")


def test_without_keep_heap_every_larger_block_faults_in_again(glibc: None) -> None:
    # the control, glibc's defaults: a block above the dynamic mmap threshold gets its own
    # mapping and gives it back when freed, so each larger block faults every page in (the
    # last, at the raised threshold, comes from a heap that grows for it)
    faults = _probe()["faults"]
    assert min(faults) > 0.9, faults


def test_kept_heap_faults_only_where_it_grows(glibc: None) -> None:
    out = _probe(0)
    assert out["touched"] == [0]
    # from the heap: each block faults only the part above the largest before it, the first
    # only the part above the free top chunk the interpreter's imports left (what they freed
    # there is mapped already: 0.5-0.8 MiB, depending on what the imports allocate)
    held = float(out["top"])
    growth, before = [], held
    for mib in SIZES_MIB:
        size = float(mib << 20)
        growth.append(max(0.0, size - before) / size)
        before = max(before, size)
    assert all(abs(f - g) < 0.05 for f, g in zip(out["faults"], growth, strict=True)), out


def test_touched_heap_serves_the_first_blocks_without_faults(glibc: None) -> None:
    out = _probe(32 << 20, 32 << 20, 40 << 20)
    # 32 MiB in 16 MiB blocks; the same again touches nothing; 40 MiB rounds up to 48 MiB
    assert out["touched"] == [32 << 20, 0, 48 << 20]
    assert max(out["faults"]) < 0.02, out


def test_touched_heap_is_bounded_below_the_trim_threshold(glibc: None) -> None:
    # a free top above the trim threshold would be given back at once: never touched
    out = _probe(heap.TRIM_THRESHOLD * 4)
    assert out["touched"] == [heap.MAX_RESIDENT_BYTES]
    assert heap.MAX_RESIDENT_BYTES < heap.TRIM_THRESHOLD
    assert max(out["faults"]) < 0.02, out
