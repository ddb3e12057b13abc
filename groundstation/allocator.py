"""Keep freed grid-sized blocks in the process instead of handing them back to the kernel.

Every planning decision and route check builds dozens of whole-grid arrays (a 500 × 500 grid is
0.25–2 MB per array) and frees them again. glibc's malloc serves blocks above its mmap threshold
with a fresh ``mmap`` and unmaps them on ``free``, and it trims a heap's free top back to the
kernel past its trim threshold; both make the next array's every page a page fault that the
kernel zeroes first. A 6-agent valley stack took 5,800 page faults per wall second per companion,
about 3 % of the machine in the kernel (``perf record -a``).

:func:`keep_large_blocks` raises both thresholds once at start-up, so arrays up to
``MMAP_THRESHOLD_BYTES`` come from the heap and a freed one is reused by the next: in the
headless 6-agent valley run (600 s sim) page faults fell from 337,000 to 24,000 and kernel
instructions by 31 %, with the same decisions. Raising the mmap threshold alone still trims;
raising the trim threshold alone switches glibc's adaptive mmap threshold off and makes it
worse (2.4 million faults), so both are set together.

glibc only: on another C library (musl, macOS) there is no ``mallopt`` and nothing is changed.
The rejected alternative, ``MALLOC_MMAP_THRESHOLD_`` and ``MALLOC_TRIM_THRESHOLD_`` in the
environment, reaches only processes the launcher starts, not a companion started by hand next
to a real PX4.
"""

from __future__ import annotations

import ctypes
import ctypes.util

# glibc's <malloc.h>
M_TRIM_THRESHOLD = -1
M_MMAP_THRESHOLD = -3

MMAP_THRESHOLD_BYTES = 32 * 1024 * 1024  # glibc's largest (HEAP_MAX_SIZE / 2 on 64-bit)
TRIM_THRESHOLD_BYTES = 64 * 1024 * 1024  # free heap top kept: a decision's arrays, twice over


def keep_large_blocks() -> bool:
    """Set glibc's mmap and trim thresholds; False where the C library has no ``mallopt``."""
    name = ctypes.util.find_library("c")
    if name is None:
        return False
    try:
        mallopt = ctypes.CDLL(name).mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
    mallopt.restype = ctypes.c_int
    return bool(mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES)) and bool(
        mallopt(M_TRIM_THRESHOLD, TRIM_THRESHOLD_BYTES)
    )
