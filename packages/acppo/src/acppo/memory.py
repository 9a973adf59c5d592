"""Keep freed memory in the process: large tensors stop page-faulting on every epoch.

glibc serves allocations above its mmap threshold (128 KiB to 32 MiB, adapting) with fresh
``mmap`` pages and unmaps them on free. PyTorch's CPU allocator passes each tensor straight to
malloc, so an update's activations of tens of MB (ManyAgentSwimmer 40x2 with the paper's batch:
160k agent-samples x 64 hidden units) are mapped, zero-filled by page faults and unmapped again
in every epoch. Raising the mmap and trim thresholds makes malloc serve them from the heap and
keep them after they are freed, so the next epoch reuses the same pages. Measured on 2 cores:
one ACPPO-PS update on ManyAgentSwimmer 40x2 with 4 x 1000 samples and 50 epochs went from 12.2 s
to 7.0 s, and small updates were unchanged within noise (``benchmarks/train_throughput.py``).

The price is that the process keeps its peak heap, rather than handing freed memory back to the
system. Set ``ACPPO_KEEP_FREED_MEMORY=0`` to leave malloc alone. The tuning is a no-op where
glibc's ``mallopt`` is not available.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os

__all__ = ["keep_freed_memory"]

_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
_MMAP_THRESHOLD = 1 << 30  # allocations up to 1 GiB come from the heap
_TRIM_THRESHOLD = 1 << 31  # keep up to 2 GiB of freed heap

_done = False


def keep_freed_memory() -> bool:
    """Tune glibc malloc as the module docstring says (once per process); True if applied."""
    global _done
    if _done:
        return True
    if os.environ.get("ACPPO_KEEP_FREED_MEMORY", "1") == "0":
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):  # not glibc (macOS, Windows, musl without mallopt)
        return False
    ok = mallopt(_M_MMAP_THRESHOLD, _MMAP_THRESHOLD) == 1
    ok = mallopt(_M_TRIM_THRESHOLD, _TRIM_THRESHOLD) == 1 and ok
    _done = ok
    return ok
