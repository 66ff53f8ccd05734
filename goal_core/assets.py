"""Find shipped files (priors, model weights, configs) in a checkout or an install.

Search order: the source checkout (``<repo>/config``, ``<repo>/models``), then
``<prefix>/share/goal_ros/...`` for ``sys.prefix`` and every ``AMENT_PREFIX_PATH`` entry
(where ``pip install`` and ``colcon build`` put ``data_files``).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import List

PACKAGE_SHARE = 'goal_ros'
REPO_ROOT = Path(__file__).resolve().parent.parent


def search_roots() -> List[Path]:
    roots = [REPO_ROOT]
    prefixes = [sys.prefix] + [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep)
                               if p]
    roots += [Path(p) / 'share' / PACKAGE_SHARE for p in prefixes]
    return roots


def find_asset(relative: str) -> Path:
    """Absolute path of a shipped file, e.g. ``find_asset('config/priors/mp3d21_chatgpt.json')``.

    Raises ``FileNotFoundError`` naming every place it looked.
    """
    p = Path(relative)
    if p.is_absolute() or p.exists():
        if p.exists():
            return p.resolve()
        raise FileNotFoundError(f'{p} does not exist')
    tried = []
    for root in search_roots():
        cand = root / relative
        if cand.exists():
            return cand
        tried.append(str(cand))
    raise FileNotFoundError(f'{relative} not found; looked in: ' + ', '.join(tried))
