"""Keep the C allocator from handing freed memory back to the system (glibc only).

A continuation run assembles and factorizes systems of ~10^4 unknowns hundreds of
times; every assembly allocates a few dozen arrays of 1-6 MB. glibc serves blocks
above its mmap threshold (dynamic, from 128 kB) with ``mmap`` and returns them with
``munmap`` when freed, so each new array is page-faulted in and zeroed by the kernel
again (measured on a quick-mesh strip diagram: 2.1 s of system time in 14.7 s).
Raising the mmap and trim thresholds (``mallopt``) keeps freed blocks in the heap
for reuse (0.4 s of system time, 12.3 s in all). Blocks above 256 MB are still
mapped; at most 1 GB of free heap top is kept.

:func:`keep_freed_memory` is called by :func:`solver.continuation.pseudo_arclength`
(once per process); ``SULCUS_KEEP_MALLOC=0`` in the environment leaves the
allocator alone.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import sys

__all__ = ["keep_freed_memory"]

M_TRIM_THRESHOLD = -1
M_MMAP_THRESHOLD = -3
MMAP_THRESHOLD = 256 * 2**20
TRIM_THRESHOLD = 2**30

_done: bool | None = None


def keep_freed_memory() -> bool:
    """Set glibc's mmap threshold to 256 MB and its trim threshold to 1 GB, once per
    process; False where that is not possible (not Linux/glibc) or not wanted
    (``SULCUS_KEEP_MALLOC=0``)."""
    global _done
    if _done is not None:
        return _done
    _done = False
    if os.environ.get("SULCUS_KEEP_MALLOC", "1") == "0" or not sys.platform.startswith(
        "linux"
    ):
        return False
    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):  # not glibc
        return False
    mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
    mallopt.restype = ctypes.c_int
    ok = mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD) == 1
    ok = mallopt(M_TRIM_THRESHOLD, TRIM_THRESHOLD) == 1 and ok
    _done = ok
    return ok
