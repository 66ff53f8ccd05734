"""Resumable run directories (trainers, dataset builds): one owner, no stale temp files,
the same config on resume, and logs that survive a kill.

* ``claim_run_dir(dir)``: an exclusive ``flock`` on ``<dir>/.goal-run.lock`` held for the
  rest of the process (released by the OS when it dies, so a killed run never blocks the
  next one); a second live process gets ``RunDirBusy``. Under it, the temporary files that
  killed atomic writes left (``goal_core.atomic`` names them ``.<target>.<8 chars><suffix>``)
  are removed: nobody else can be writing them. ``run_dir_lock(dir)`` is the same as a
  context manager that releases on exit.
* ``check_resume_config(saved, current, source, force)``: the dotted keys whose values differ
  between a checkpoint's config and this run's; ``ResumeConfigError`` naming them unless
  ``force`` (then a warning).
* ``read_metrics(path)`` / ``trim_metrics(path, step)``: a JSON-lines log read tolerantly
  (a line torn by a kill, or any malformed line, is skipped with a warning) and cut back to
  the checkpoint's step, atomically.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import logging
import os
import re
from pathlib import Path
from typing import Any, Dict, Iterator, List, Optional, Sequence

from goal_core.atomic import atomic_write_text

logger = logging.getLogger(__name__)

LOCK_NAME = '.goal-run.lock'
# goal_core.atomic.atomic_path: mkstemp(prefix='.<name>.', suffix=suffix or '.tmp')
_ATOMIC_TEMP = re.compile(r'^\.(?P<target>.+)\.[A-Za-z0-9_]{8}(?P<suffix>\.[A-Za-z0-9]+)$')


class RunDirBusy(RuntimeError):
    """Another live process owns this run directory."""


class ResumeConfigError(ValueError):
    """The checkpoint was made with another config (the message lists the differences)."""


_HELD: Dict[str, int] = {}        # realpath -> fd of the flock this process holds


def _acquire(directory: Path) -> bool:
    """Lock ``directory``; False if this process already held it."""
    key = os.path.realpath(directory)
    if key in _HELD:
        return False
    directory.mkdir(parents=True, exist_ok=True)
    fd = os.open(directory / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise RunDirBusy(f'{directory} is in use by another process (it holds '
                         f'{directory / LOCK_NAME}); wait for it or use another '
                         'directory') from None
    os.ftruncate(fd, 0)
    os.write(fd, f'{os.getpid()}\n'.encode())
    _HELD[key] = fd
    return True


def release_run_dir(directory) -> None:
    fd = _HELD.pop(os.path.realpath(Path(directory)), None)
    if fd is not None:
        os.close(fd)            # closing the descriptor drops the flock


def atomic_temp_files(directory) -> List[Path]:
    """Files in ``directory`` named like ``goal_core.atomic`` temporaries."""
    directory = Path(directory)
    if not directory.is_dir():
        return []
    return sorted(p for p in directory.iterdir()
                  if p.name != LOCK_NAME and _ATOMIC_TEMP.match(p.name) and p.is_file())


def remove_stale_temps(directory) -> List[Path]:
    """Delete atomic-write temporaries in ``directory``; call only while owning it."""
    removed = []
    for p in atomic_temp_files(directory):
        try:
            p.unlink()
        except FileNotFoundError:
            continue
        removed.append(p)
    if removed:
        logger.warning('removed %d temporary file(s) of killed writes in %s: %s', len(removed),
                       directory, ', '.join(p.name for p in removed[:5]))
    return removed


def claim_run_dir(directory) -> List[Path]:
    """Own ``directory`` for the rest of this process and clear killed writes' temporaries;
    returns the files removed. Raises ``RunDirBusy`` if another process owns it."""
    directory = Path(directory)
    _acquire(directory)
    return remove_stale_temps(directory)


@contextlib.contextmanager
def run_dir_lock(directory) -> Iterator[List[Path]]:
    """``claim_run_dir`` for the ``with`` block only (kept if the caller held it already)."""
    directory = Path(directory)
    fresh = _acquire(directory)
    try:
        yield remove_stale_temps(directory)
    finally:
        if fresh:
            release_run_dir(directory)


# --- configs --------------------------------------------------------------------------------
def _flatten(d: Any, prefix: str = '') -> Dict[str, Any]:
    if isinstance(d, dict):
        out = {}
        for k, v in d.items():
            out.update(_flatten(v, f'{prefix}{k}.'))
        return out if out or not prefix else {prefix[:-1]: {}}
    return {prefix[:-1] if prefix else '': d}


def _norm(v):
    return list(v) if isinstance(v, tuple) else v


def config_diff(saved: Optional[dict], current: dict, ignore: Sequence[str] = ()) -> List[str]:
    """``'key.path: saved -> current'`` for every differing (dotted) key, sorted."""
    a, b = _flatten(saved or {}), _flatten(current)
    out = []
    for key in sorted(set(a) | set(b)):
        if any(key == i or key.startswith(i + '.') for i in ignore):
            continue
        va, vb = a.get(key, '<absent>'), b.get(key, '<absent>')
        if _norm(va) != _norm(vb):
            out.append(f'{key}: {va!r} -> {vb!r}')
    return out


def check_resume_config(saved: Optional[dict], current: dict, source, force: bool = False,
                        ignore: Sequence[str] = ()) -> List[str]:
    """Compare a checkpoint's config with this run's before resuming from ``source``.

    Raises ``ResumeConfigError`` listing the differences unless ``force`` (then they are
    logged and returned)."""
    if saved is None:
        diff = ['(the checkpoint stores no config)']
    else:
        diff = config_diff(saved, current, ignore)
    if diff and not force:
        shown = '; '.join(diff[:8]) + (f'; ... {len(diff) - 8} more' if len(diff) > 8 else '')
        raise ResumeConfigError(f'{source} was made with another config ({shown}); use the '
                                'same config, another run directory, or --force to resume '
                                'with this one')
    if diff:
        logger.warning('resuming %s with a different config (--force): %s', source,
                       '; '.join(diff))
    return diff


# --- metrics logs ---------------------------------------------------------------------------
def read_metrics(path) -> List[dict]:
    """Rows of a JSON-lines log; a torn or malformed line is skipped (with a warning)."""
    path = Path(path)
    if not path.exists():
        return []
    rows, bad = [], 0
    for ln in path.read_bytes().decode('utf-8', errors='replace').splitlines():
        if not ln.strip():
            continue
        try:
            row = json.loads(ln)
        except (ValueError, RecursionError):
            bad += 1
            continue
        if isinstance(row, dict):
            rows.append(row)
        else:
            bad += 1
    if bad:
        logger.warning('%s: skipped %d malformed line(s) (a write cut short by a kill)', path,
                       bad)
    return rows


def trim_metrics(path, step: int, key: str = 'step') -> List[dict]:
    """Keep the rows up to ``step`` (those a resume from that checkpoint would rewrite go),
    drop torn lines; rewrite atomically. Returns the rows kept."""
    path = Path(path)
    if not path.exists():
        return []
    keep = []
    for row in read_metrics(path):
        s = row.get(key, 0)
        if isinstance(s, (int, float)) and not isinstance(s, bool) and s <= step:
            keep.append(row)
    atomic_write_text(path, ''.join(json.dumps(r) + '\n' for r in keep))
    return keep
