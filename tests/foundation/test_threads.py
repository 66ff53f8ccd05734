"""goal_core.threads: one call bounds torch, numpy's OpenBLAS and OpenMP (in a fresh process,
so the limit does not leak into the test session)."""

import subprocess
import sys
import textwrap

import pytest

from goal_core.threads import limit_blas_threads, limit_threads


def _run(code: str, **env) -> str:
    import os
    environ = {k: v for k, v in os.environ.items()
               if k not in ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS', 'MKL_NUM_THREADS')}
    environ.update(env)
    out = subprocess.run([sys.executable, '-c', textwrap.dedent(code)], env=environ,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    return out.stdout.strip()


def test_limit_threads_bounds_torch_blas_and_children():
    out = _run('''
        import os, subprocess, sys
        import numpy, torch
        from goal_core.threads import blas_threads, limit_threads
        torch.set_num_threads(2)
        assert limit_threads(1) == 1
        child = subprocess.run([sys.executable, '-c',
                                'import os; print(os.environ["OPENBLAS_NUM_THREADS"])'],
                               capture_output=True, text=True).stdout.strip()
        print(torch.get_num_threads(), blas_threads(), child)
    ''')
    assert out.split() == ['1', '1', '1']


def test_limit_blas_threads_leaves_torch_unimported():
    out = _run('''
        import sys
        import numpy
        from goal_core.threads import blas_threads, limit_blas_threads
        limit_blas_threads(1)
        print(blas_threads(), 'torch' in sys.modules)
    ''')
    assert out.split() == ['1', 'False']


def test_a_limit_below_one_is_refused():
    with pytest.raises(ValueError, match='>= 1'):
        limit_threads(0)
    with pytest.raises(ValueError, match='>= 1'):
        limit_blas_threads(-2)
