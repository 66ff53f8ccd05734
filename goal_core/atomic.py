"""Atomic file writes: a reader never sees a half-written file, a kill never corrupts one.

Every file the project writes (checkpoints, shards, manifests, results, figures) goes
through these helpers: write to a temporary file in the same directory, ``fsync``, then
``os.replace`` onto the target.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from pathlib import Path
from typing import Any, Callable, Iterator, Union

PathLike = Union[str, os.PathLike]


@contextlib.contextmanager
def atomic_path(target: PathLike, suffix: str = '') -> Iterator[Path]:
    """Yield a temporary path next to ``target``; on success it replaces ``target``.

    ``suffix`` lets writers that pick the format from the extension (PNG, npz) see it.
    """
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f'.{target.name}.', suffix=suffix or '.tmp',
                               dir=target.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp_path, 0o666 & ~umask)  # mkstemp makes 0600; give what open() would

    try:
        yield tmp_path
        with open(tmp_path, 'rb') as fh:
            os.fsync(fh.fileno())
        os.replace(tmp_path, target)
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


def atomic_write_bytes(target: PathLike, data: bytes) -> None:
    with atomic_path(target) as tmp:
        tmp.write_bytes(data)


def atomic_write_text(target: PathLike, text: str) -> None:
    atomic_write_bytes(target, text.encode('utf-8'))


def atomic_write_json(target: PathLike, obj: Any, indent: int = 2) -> None:
    atomic_write_text(target, json.dumps(obj, indent=indent, sort_keys=False) + '\n')


def atomic_save_with(target: PathLike, save: Callable[[Path], None], suffix: str = '') -> None:
    """Atomically write ``target`` with a writer callback ``save(tmp_path)``.

    Example: ``atomic_save_with(p, lambda t: torch.save(state, t))``.
    """
    with atomic_path(target, suffix=suffix) as tmp:
        save(tmp)
