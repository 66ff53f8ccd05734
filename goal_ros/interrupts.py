"""SIGINT, SIGTERM and SIGHUP as ``KeyboardInterrupt`` in the CLI's main thread, reliably.

The handler raises ``Interrupted`` in the main thread, so ``finally`` clauses stop the nodes
and close the bag. Python drops an exception raised inside a callback whose errors it only
prints: an at-fork handler while a node process starts, a ``__del__``, a weakref callback.
A signal landing there would be lost and the run would wait out its whole timeout. So the
handler also leaves the interrupt *pending*, and every long wait of the CLI calls
``check()``, which raises a pending interrupt that nobody has handled yet.
``acknowledge()`` (the cleanup's first step) marks it handled.
"""

from __future__ import annotations

import contextlib
import signal
import threading

_PENDING = threading.Event()
_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


class Interrupted(KeyboardInterrupt):
    """SIGINT, SIGTERM or SIGHUP received; handled like Ctrl-C."""


def _handler(signum, frame):
    _PENDING.set()
    raise Interrupted(signal.Signals(signum).name)


@contextlib.contextmanager
def interrupts_raise():
    """Within the block, SIGINT, SIGTERM and SIGHUP raise ``Interrupted`` in the main thread
    (and stay pending for ``check``); the previous handlers are restored after.

    SIGINT is set here too: a process started in the background by a non-interactive shell
    inherits SIGINT *ignored*, and Python then never raises ``KeyboardInterrupt``, so a
    launcher's or a test's Ctrl-C would be lost."""
    _PENDING.clear()
    old = {}
    for sig in _SIGNALS:
        try:
            old[sig] = signal.signal(sig, _handler)
        except (ValueError, OSError):      # not the main thread
            pass
    try:
        yield
    finally:
        for sig, h in old.items():
            signal.signal(sig, h)


def check() -> None:
    """Raise ``Interrupted`` if a signal arrived and its exception has not been handled
    (call it in every wait loop; cheap)."""
    if _PENDING.is_set():
        _PENDING.clear()
        raise Interrupted('signal')


def acknowledge() -> None:
    """The interrupt is being handled (the cleanup has started): nothing is pending."""
    _PENDING.clear()


def wait(event: threading.Event, timeout_s: float, slice_s: float = 0.25) -> bool:
    """``event.wait(timeout_s)`` that notices a pending interrupt every ``slice_s``."""
    import time
    deadline = time.monotonic() + timeout_s
    while True:
        check()
        left = deadline - time.monotonic()
        if left <= 0:
            return event.is_set()
        if event.wait(min(slice_s, left)):
            return True
