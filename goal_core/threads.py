"""How many CPU threads the maths libraries of one process may use, set in one call.

``torch.set_num_threads`` bounds torch's own kernels only. numpy and scipy bring their own
OpenBLAS, which starts one thread per core and, after a multi-threaded call, keeps those
threads spinning for a while: on the 2-core reference machine the segmentation passes of
one agent step cost ~18 ms of wall time but ~35 ms of CPU, the second core busy in numpy's
OpenBLAS (VAL houses 1000000 and 1000002, 60 steps each; ``OPENBLAS_NUM_THREADS=1`` gave the
same wall time and ~18 ms of CPU; point-cloud integration likewise used twice its wall time).
``limit_threads`` bounds torch and, through ``threadpoolctl``, every BLAS and OpenMP runtime
loaded in the process at the time of the call.

Entry points call these (the ``goal`` commands that run networks, the eval workers, every
node at start-up and its ``torch_threads`` parameter, the benchmarks); library code never
does.
"""

from __future__ import annotations

import logging
import os

logger = logging.getLogger(__name__)


def limit_threads(n: int) -> int:
    """Let torch, BLAS (OpenBLAS of numpy and scipy) and OpenMP use at most ``n`` threads.

    Applies to the whole process from now on (BLAS limits are global; OpenMP limits hold
    for the calling thread and torch's own pool). Returns ``n``; ``ValueError`` if n < 1.
    """
    n = limit_blas_threads(n)
    import torch
    torch.set_num_threads(n)
    return n


def limit_blas_threads(n: int) -> int:
    """``limit_threads`` without torch (which it does not import): the BLAS and OpenMP
    libraries loaded now, and through ``OPENBLAS_NUM_THREADS`` those loaded later and child
    processes. Returns ``n``; ``ValueError`` if n < 1."""
    n = int(n)
    if n < 1:
        raise ValueError(f'thread limit must be >= 1, got {n}')
    from threadpoolctl import threadpool_limits
    os.environ['OPENBLAS_NUM_THREADS'] = str(n)
    threadpool_limits(limits=n)
    logger.debug('thread limit %d (BLAS, OpenMP)', n)
    return n


def blas_threads() -> int:
    """The largest thread count of the BLAS libraries loaded in this process (0: none)."""
    from threadpoolctl import threadpool_info
    counts = [info['num_threads'] for info in threadpool_info() if info['user_api'] == 'blas']
    return max(counts, default=0)
