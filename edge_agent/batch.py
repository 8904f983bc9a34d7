"""Memory settings for a batch command (``edge-agent replay``): issue 15's run time.

A replay reads and estimates a run block by block (:mod:`edge_agent.runlog.sensors`, ~45 000
rows a block), so each block allocates the same few dozen arrays of ~2 MB again. glibc's
malloc serves arrays that large with ``mmap`` and, once freed, returns the memory to the
kernel (``munmap``, or trimming the heap's top), so every block faults its arrays' pages
in afresh: ~75 000 page faults, ~0.2 s of system time, for a 30-minute run. Told to keep
what it frees (``mallopt(3)``: ``M_MMAP_THRESHOLD``, ``M_TRIM_THRESHOLD``), malloc reuses the
same pages block after block; the peak memory stays what it was (the blocks' arrays are
freed before the next block's are made). Not for the long-running agent, which should
give memory back.
"""

from __future__ import annotations

import ctypes
import sys

M_TRIM_THRESHOLD = -1
M_MMAP_THRESHOLD = -3
"""glibc's ``mallopt`` parameters (``<malloc.h>``)."""

MMAP_THRESHOLD_BYTES = 32 * 1024 * 1024
"""Allocations below this come from the heap (glibc's largest allowed value on 64 bits:
a block's arrays are ~2 MB)."""
TRIM_THRESHOLD_BYTES = 256 * 1024 * 1024
"""Free memory at the heap's top kept up to this (a replay peaks at ~90 MB)."""


def keep_freed_memory() -> bool:
    """Have glibc's malloc keep freed memory for reuse; False where there is no glibc
    ``mallopt`` (another C library, another system), which changes nothing else."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
    mallopt.restype = ctypes.c_int
    # the mmap threshold first: setting either stops glibc adjusting both by itself
    return bool(mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES)) and bool(
        mallopt(M_TRIM_THRESHOLD, TRIM_THRESHOLD_BYTES)
    )
