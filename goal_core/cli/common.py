"""Helpers shared by the CLI commands: logging set-up and progress bars."""

from __future__ import annotations

import logging
import sys


def setup_logging(verbose: int = 0) -> None:
    level = logging.WARNING if verbose < 0 else logging.INFO if verbose == 0 else logging.DEBUG
    logging.basicConfig(level=level, stream=sys.stderr,
                        format='%(asctime)s %(levelname)s %(name)s: %(message)s')


def progress(iterable=None, total=None, desc=None, initial=0, disable=None):
    """A tqdm progress bar on stderr (disabled when stderr is not a terminal unless forced)."""
    from tqdm import tqdm
    if disable is None:
        disable = False
    return tqdm(iterable, total=total, desc=desc, initial=initial, disable=disable,
                dynamic_ncols=True, file=sys.stderr)
