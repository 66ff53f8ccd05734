"""Per-row buffers that grow by doubling (a cloud store, a live projection, the live detection
rule): appending rows costs amortised O(rows appended), not a copy of every row per call.
Buffers of ``MAPPED_MIN_BYTES`` or more live in anonymous memory maps of their own
(``mapped_zeros``), so a buffer left behind by a doubling goes back to the system at once.
Measured (session 24, benchmarks/results/ros_pipeline.md): no change per voxel in process
(benchmarks/segmentation_rss.py); segmentation_node's growth over the pipeline benchmark's five
minutes +13.7 to +14.5 MiB in three runs against +13.0 to +24.1 in eight of the code before."""

from __future__ import annotations

import mmap
from typing import Dict, Optional, Sequence

import numpy as np

# Smaller buffers come from malloc's heap as before (a map per small array would cost a
# system call and a page each).
MAPPED_MIN_BYTES = 1 << 16


def reserve_rows(owner, names: Sequence[str], n_used: int, n_needed: int,
                 fills: Optional[Dict[str, int]] = None, minimum: int = 1024) -> None:
    """Make the array attributes ``owner.<name>`` (rows on the first axis, all of one length;
    a ``None`` attribute is skipped) hold at least ``n_needed`` rows: when they are too short,
    each is replaced by one of ``max(n_needed, 2 * length, minimum)`` rows whose first
    ``n_used`` rows are the old ones and the rest ``fills[name]`` (0 by default; zero-filled
    buffers are allocated lazily, so unused capacity costs no resident memory)."""
    arrays = [getattr(owner, name) for name in names]
    length = next(len(a) for a in arrays if a is not None)
    if n_needed <= length:
        return
    cap = max(int(n_needed), 2 * length, minimum)
    for name, old in zip(names, arrays):
        if old is None:
            continue
        fill = (fills or {}).get(name, 0)
        shape = (cap,) + old.shape[1:]
        buf = mapped_zeros(shape, old.dtype)
        if fill != 0:
            buf[n_used:] = fill
        buf[:n_used] = old[:n_used]
        setattr(owner, name, buf)


def mapped_zeros(shape, dtype) -> np.ndarray:
    """A zero-filled array in its own anonymous memory map: its pages are the kernel's zero
    pages until written, and go back to the system when the array is freed (a buffer from
    malloc's heap may stay resident after ``free``: the heap only shrinks from the top)."""
    dtype = np.dtype(dtype)
    n = int(np.prod(shape, dtype=np.int64)) * dtype.itemsize
    if n < MAPPED_MIN_BYTES:
        return np.zeros(shape, dtype)
    return np.ndarray(shape, dtype, buffer=mmap.mmap(-1, n, flags=mmap.MAP_PRIVATE))
