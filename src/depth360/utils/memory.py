"""Keep freed tensor memory inside the process (``runtime.reuse_freed_memory`` in train.yaml).

A training step allocates and frees the same large activation tensors every time. glibc's malloc
serves allocations above 32 MB with fresh ``mmap`` regions and returns them to the kernel on free,
so each step page-faults and zero-fills those gigabytes again: measured on 2 CPU cores at
monodepth2's setting (640x192, batch 12) that kernel work was 40 % of the step (19 of 47 s, 6.3
million page faults; docs/performance.md). Serving every allocation from the heap and never trimming
it lets the next step reuse the same pages: the same values, the step's kernel time near zero, and
a peak resident size that is the step's peak, kept for the life of the process (the memory a
training process needs anyway).

Only glibc (Linux) is tuned; elsewhere, or when the C library has no ``mallopt``, nothing changes.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import sys

#: mallopt parameters (malloc.h).
_M_TRIM_THRESHOLD, _M_MMAP_MAX = -1, -4


def reuse_freed_memory() -> bool:
    """Make glibc's malloc keep freed memory for reuse: no ``mmap`` for large blocks, no trimming of
    the heap top (``mallopt(M_MMAP_MAX, 0)``, ``mallopt(M_TRIM_THRESHOLD, -1)``: the threshold is a
    ``size_t`` inside glibc, so -1 is never). Affects allocations made afterwards; returns whether the
    settings took effect."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    return bool(mallopt(_M_MMAP_MAX, 0)) and bool(mallopt(_M_TRIM_THRESHOLD, -1))
