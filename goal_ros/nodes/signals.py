"""SIGINT and SIGTERM end a node's spin, without the lost wake-up of rclpy's own handlers.

rclpy (Jazzy, 7.1) takes both signals on a helper thread that first triggers the executors'
signal guard conditions and only then shuts the context down. An executor that wakes in
between finds the context still valid, waits again and, when nothing else arrives (every
other node of a launch is stopping too), sleeps until a second signal: an idle node then
ignores SIGTERM. Measured here: 3 of 140 idle MultiThreadedExecutor nodes signalled under
CPU load hung; 0 of 180 with this module (``benchmarks/signal_race.py``,
benchmarks/results/signal_race.md).

``SignalShutdown`` replaces those handlers (``rclpy.init(signal_handler_options=NO)``) with
Python's own, which in whichever thread the signal lands only write its number to a pipe
(``signal.set_wakeup_fd``). One thread reads the pipe: it shuts the context down first and
wakes the executors after, so a woken executor always sees the shutdown. The Python-level
handler itself does nothing (the main thread is blocked in the wait set anyway). A second
signal ends the process at once (exit status 128 + signal), for a clean-up that hangs.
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
    """The signal handling of one node process. ``install(context)`` in the main thread,
    after ``rclpy.init(..., signal_handler_options=SignalHandlerOptions.NO)``;
    ``add_executor(executor)`` once it exists; ``uninstall()`` at the end. ``received`` is
    the first signal's number (None until one arrives)."""

    def __init__(self, log: Optional[Callable[[str], None]] = None) -> None:
        self._log = log or logger.info
        self._lock = threading.Lock()
        self._executors: List = []
        self._context = None
        self._old: Dict[int, object] = {}
        self._old_fd: Optional[int] = None
        self._pipe: Optional[tuple] = None
        self._thread: Optional[threading.Thread] = None
        self.received: Optional[int] = None

    def install(self, context) -> None:
        self._context = context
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

    def add_executor(self, executor) -> None:
        """Wake ``executor`` on the signal; one that arrived already wakes it now."""
        with self._lock:
            self._executors.append(executor)
            late = self.received is not None
        if late:
            executor.wake()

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
            self.received = sig
            executors = list(self._executors)
        self._log(f'{_name(sig)} received: stopping')
        self.shutdown_context()
        for executor in executors:      # after the shutdown: the woken spin sees it
            executor.wake()
        sig = _read_signal(read_fd)
        if sig is None:
            return
        self._log(f'second signal ({_name(sig)}): exiting without clean-up')
        os._exit(128 + sig)

    def shutdown_context(self) -> None:
        """rcl shutdown of the context (what rclpy's handler does, without its early wake)."""
        context = self._context
        handle = None if context is None else context.handle
        if handle is None:
            return
        try:
            with handle:
                if context.ok():
                    handle.shutdown()
        except Exception as exc:  # noqa: BLE001 -- shut down meanwhile by the main thread
            logger.debug('context shutdown on signal: %s', exc)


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
