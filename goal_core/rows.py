"""Per-row buffers that grow by doubling (a cloud store, a live projection, the live detection
rule): appending rows costs amortised O(rows appended), not a copy of every row per call."""

from __future__ import annotations

from typing import Dict, Optional, Sequence

import numpy as np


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
        buf = np.zeros(shape, old.dtype) if fill == 0 else np.full(shape, fill, old.dtype)
        buf[:n_used] = old[:n_used]
        setattr(owner, name, buf)
