"""SIGINT and SIGTERM end a node's spin, without the lost wake-up of rclpy's own handlers.

rclpy (Jazzy, 7.1) takes both signals on a helper thread that first triggers the executors'
signal guard conditions and only then shuts the context down. An executor that wakes in
between finds the context still valid, waits again and, when nothing else arrives (every
other node of a launch is stopping too), sleeps until a second signal: an idle node then
ignores SIGTERM. Measured here: 5 of 200 idle MultiThreadedExecutor nodes signalled under
CPU load hung; none with this module (``benchmarks/signal_race.py``,
benchmarks/results/signal_race.md).

``SignalShutdown`` replaces those handlers (``rclpy.init(signal_handler_options=NO)``) with
Python's own, which in whichever thread the signal lands only write its number to a pipe
(``signal.set_wakeup_fd``); the Python-level handler itself does nothing. One thread reads
the pipe, sets ``received`` and only then calls the wakers (``spin_node`` registers a guard
condition of the node), so the spin loop, which checks ``received`` after every wake-up,
always sees it. The context stays valid until ``spin_node`` shuts it down after the node's
clean-up, so its last log lines still reach /rosout. A second signal ends the process at
once (exit status 128 + signal), for a clean-up that hangs.
"""

from __future__ import annotations

import logging
import os
import signal
import threading
from typing import Callable, Dict, List, Optional

logger = logging.getLogger(__name__)

SHUTDOWN_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class SignalShutdown:
    """The signal handling of one node process. ``install()`` in the main thread, after
    ``rclpy.init(..., signal_handler_options=SignalHandlerOptions.NO)``; ``add_waker(fn)``
    for what must wake on the signal; ``uninstall()`` at the end. ``received`` is the first
    signal's number (None until one arrives)."""

    def __init__(self, log: Optional[Callable[[str], None]] = None) -> None:
        self._log = log or logger.info
        self._lock = threading.Lock()
        self._wakers: List[Callable[[], None]] = []
        self._old: Dict[int, object] = {}
        self._old_fd: Optional[int] = None
        self._pipe: Optional[tuple] = None
        self._thread: Optional[threading.Thread] = None
        self.received: Optional[int] = None

    def install(self) -> None:
        read_fd, write_fd = os.pipe()
        os.set_blocking(write_fd, False)        # required by set_wakeup_fd
        self._pipe = (read_fd, write_fd)
        self._old_fd = signal.set_wakeup_fd(write_fd, warn_on_full_buffer=False)
        for sig in SHUTDOWN_SIGNALS:     # also takes back a SIGINT inherited as ignored
            self._old[sig] = signal.signal(sig, _ignore)
        self._thread = threading.Thread(target=self._watch, args=(read_fd,),
                                        name='signal-shutdown', daemon=True)
        self._thread.start()

    def uninstall(self) -> None:
        """Previous handlers and wake-up fd back (main thread); the watcher thread ends."""
        if self._pipe is None:
            return
        for sig, handler in self._old.items():
            signal.signal(sig, handler)
        signal.set_wakeup_fd(self._old_fd if self._old_fd is not None else -1)
        self._old.clear()
        os.close(self._pipe[1])                 # end of file for the watcher
        self._pipe = None
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=5.0)

    def add_waker(self, wake: Callable[[], None]) -> None:
        """Call ``wake`` on the signal; when one arrived already, call it now."""
        with self._lock:
            self._wakers.append(wake)
            late = self.received is not None
        if late:
            _call(wake)

    def _watch(self, read_fd: int) -> None:
        try:
            self._handle_signals(read_fd)
        finally:
            os.close(read_fd)

    def _handle_signals(self, read_fd: int) -> None:
        sig = _read_signal(read_fd)
        if sig is None:
            return
        with self._lock:
            self.received = sig                 # before any wake-up: a woken loop sees it
            wakers = list(self._wakers)
        self._log(f'{_name(sig)} received: stopping')
        for wake in wakers:
            _call(wake)
        sig = _read_signal(read_fd)
        if sig is None:
            return
        self._log(f'second signal ({_name(sig)}): exiting without clean-up')
        os._exit(128 + sig)


def _call(wake: Callable[[], None]) -> None:
    try:
        wake()
    except Exception as exc:  # noqa: BLE001 -- e.g. the node destroyed meanwhile
        logger.debug('signal wake-up: %s', exc)


def _ignore(signum, frame) -> None:
    """The Python-level handler: the watcher thread acts on the pipe's byte instead."""


def _read_signal(fd: int) -> Optional[int]:
    """The next SIGINT/SIGTERM written to the pipe (other signals' bytes are skipped);
    None at end of file (``uninstall``)."""
    while True:
        data = os.read(fd, 1)
        if not data:
            return None
        if data[0] in SHUTDOWN_SIGNALS:
            return data[0]


def _name(sig: int) -> str:
    return signal.Signals(sig).name
