"""One long-lived worker thread that runs one job at a time (segmentation_node's network).

segmentation_node used to start a thread per pass (hundreds a minute). One thread for the
node's life starts once, keeps one set of per-thread state (torch's, malloc's: ``spin_node``
caps the arenas at two anyway), and ``close`` has one known thread to join. Pure Python, no
ROS types.
"""

from __future__ import annotations

import threading
from typing import Callable, Optional


class IdleWorker:
    """``submit(job)`` runs ``job()`` on the worker thread unless a job is running (then it
    returns False and the caller asks again later). An exception in a job goes to
    ``on_error`` and the worker goes on. ``close()`` lets the running job finish and ends
    the thread (a torch thread alive at interpreter exit aborts the process)."""

    def __init__(self, name: str, on_error: Callable[[BaseException], None]):
        self._name = name
        self._on_error = on_error
        self._cv = threading.Condition()
        self._job: Optional[Callable[[], None]] = None
        self._busy = False
        self._closed = False
        self._thread: Optional[threading.Thread] = None
        self.jobs_run = 0

    @property
    def busy(self) -> bool:
        with self._cv:
            return self._busy

    def submit(self, job: Callable[[], None]) -> bool:
        with self._cv:
            if self._busy or self._closed:
                return False
            if self._thread is None:          # started with the first job
                self._thread = threading.Thread(target=self._loop, daemon=True,
                                                name=self._name)
                self._thread.start()
            self._job, self._busy = job, True
            self._cv.notify_all()
            return True

    def wait_idle(self, timeout: Optional[float] = None) -> bool:
        """Block until no job runs; False if ``timeout`` (s) passed first."""
        with self._cv:
            return self._cv.wait_for(lambda: not self._busy, timeout)

    def _loop(self) -> None:
        while True:
            with self._cv:
                self._cv.wait_for(lambda: self._job is not None or self._closed)
                if self._job is None:
                    return
                job, self._job = self._job, None
            try:
                job()
            except Exception as exc:  # noqa: BLE001 -- report and keep the worker
                self._on_error(exc)
            finally:
                with self._cv:
                    self.jobs_run += 1
                    self._busy = False
                    self._cv.notify_all()

    def close(self) -> None:
        with self._cv:
            self._closed = True
            self._cv.notify_all()
        if self._thread is not None:
            self._thread.join()
