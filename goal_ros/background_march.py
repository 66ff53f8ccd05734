"""Distance-field marches in a worker process, for the planner on a timer.

On a robot the planner acts on a timer (``lockstep: false``), and a decision that marches a
new field (a new goal, a refresh) took 65 ms at the median and up to 0.35 s on a 600 x 700
map on the 2-core CPU this project is measured on; every map that arrived meanwhile was
superseded. The split Nav2 makes between its planner server and its controller is the model:
the march goes to a worker process (scikit-fmm holds the GIL, so a thread would not run
beside the executor) and the decision follows the field it already has while that field
still leads somewhere (its path open), until the new one comes. ``BackgroundMarcher`` runs
the marches, one at a time; ``MarchAhead`` is the rule of what a decision may follow and
when it marches in place (``PlannerNode._follow`` uses it).

The worker is started with ``spawn`` (a fork of a process with DDS threads is unsafe), on
the first march; its start (~1 s of imports) overlaps the decisions, which march in process
until the worker answers. A worker that dies or raises is logged and replaced by marching in
process (``available`` turns false): a decision never waits on a broken pool.
"""

from __future__ import annotations

import logging
import multiprocessing
import signal
import time
from concurrent.futures import Future, ProcessPoolExecutor
from dataclasses import dataclass
from typing import Callable, Hashable, Optional, Tuple

import numpy as np

from goal_core.planning.field_cache import DistanceFieldCache, reframed
from goal_core.planning.planner import agent_cell

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class MarchRequest:
    """The inputs of one march (``goal_ros.core.plan_step_field``'s, banded).

    ``traversible``, ``goal_mask``, ``known`` and ``walls`` are (H, W) bool on
    ``geometry``'s grid; ``pose`` the agent's ``Pose2D`` (metres, rad); ``cfg`` the
    ``PlannerConfig``; ``band_hint_m`` the band's hint (metres)."""

    traversible: np.ndarray
    goal_mask: np.ndarray
    pose: object
    geometry: object
    cfg: object
    is_target: bool
    known: np.ndarray
    walls: Optional[np.ndarray]
    band_hint_m: float


@dataclass(frozen=True)
class MarchedField:
    """A finished march: the goal ``key`` it was asked for, the grid it is on, the
    (H, W) float64 field (geodesic metres, inf = unreachable) and its wall time (s)."""

    key: Hashable
    geometry: object
    field: np.ndarray
    seconds: float


def march(request: MarchRequest, memo=None) -> np.ndarray:
    """The field of one request: what the worker runs, and the planner in a decision
    (there with its ``FieldMemo``, which reuses the field of identical inputs)."""
    from goal_ros import core
    return core.plan_step_field(request.traversible, request.goal_mask, request.pose,
                                request.geometry, request.cfg, request.is_target,
                                request.known, request.walls, memo, banded=True,
                                band_hint_m=request.band_hint_m).field


def _ignore_interrupts() -> None:
    """The worker leaves Ctrl-C (SIGINT to the whole process group) to the node, which
    shuts it down; SIGTERM and a parent that died still end it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _timed_march(request: MarchRequest):
    start = time.monotonic()
    field = march(request)
    return field, time.monotonic() - start


class BackgroundMarcher:
    """One worker process that marches distance fields, one request at a time.

    ``submit(key, request)`` starts a march unless one is running (False then: ask again
    at a later decision); ``take()`` returns the finished ``MarchedField`` once, or None;
    ``busy()``: a march is running; ``discard()`` forgets it. ``close()`` stops the worker."""

    def __init__(self) -> None:
        self._pool: Optional[ProcessPoolExecutor] = None
        self._job: Optional[tuple] = None           # (key, geometry, future)
        self.available = True
        self.submitted = 0
        self.failed = 0

    def busy(self) -> bool:
        return self._job is not None and not self._job[2].done()

    def submit(self, key: Hashable, request: MarchRequest) -> bool:
        if not self.available or self._job is not None:
            return False
        try:
            if self._pool is None:
                self._pool = ProcessPoolExecutor(
                    1, mp_context=multiprocessing.get_context('spawn'),
                    initializer=_ignore_interrupts)
            future: Future = self._pool.submit(_timed_march, request)
        except Exception as exc:  # noqa: BLE001 - a broken pool: march in process
            self._give_up(f'cannot start the march worker: {exc}')
            return False
        self._job = (key, request.geometry, future)
        self.submitted += 1
        return True

    def take(self) -> Optional[MarchedField]:
        if self._job is None or not self._job[2].done():
            return None
        key, geometry, future = self._job
        self._job = None
        try:
            field, seconds = future.result()
        except Exception as exc:  # noqa: BLE001 - the worker died or raised
            self.failed += 1
            self._give_up(f'background march failed ({type(exc).__name__}: {exc})')
            return None
        return MarchedField(key, geometry, field, seconds)

    def discard(self) -> None:
        """Forgets the running march (a new episode): its field is never returned."""
        self._job = None

    def _give_up(self, why: str) -> None:
        logger.warning('%s; marching in process from now on', why)
        self.available = False
        self.close()

    def close(self) -> None:
        pool, self._pool, self._job = self._pool, None, None
        if pool is not None:
            pool.shutdown(wait=False, cancel_futures=True)


@dataclass(frozen=True)
class Held:
    """What a decision follows while a march runs: the cached field and its goal ``key``;
    ``sent``: why a march for the decision's goal was sent to the worker with this
    decision (a ``DistanceFieldCache`` miss reason), None when one was already running."""

    key: Hashable
    field: np.ndarray
    sent: Optional[str]


class MarchAhead:
    """The timer-mode planner's rule around a ``BackgroundMarcher``.

    ``follow(fields, key, request)`` first moves a finished background field into ``fields``
    (on the request's grid), unless ``fields`` meanwhile holds a field of ``key`` marched in
    the decision. Then, when ``fields`` does not serve ``key`` but holds a field whose path
    from the agent is still open to its own goal, it sends ``request`` to the worker (unless
    a march is running) and returns that field (``Held``) for the decision to follow. None:
    march in the decision (a target, whose stop reads its own field; nothing open to follow;
    ``fields`` serves ``key`` already; the worker is gone, ``available`` false).
    ``on_finished(seconds)`` is told each finished march's wall time."""

    def __init__(self, marcher: Optional[BackgroundMarcher] = None,
                 on_finished: Optional[Callable[[float], None]] = None):
        self.marcher = marcher if marcher is not None else BackgroundMarcher()
        self.on_finished = on_finished

    @property
    def available(self) -> bool:
        return self.marcher.available

    def follow(self, fields: DistanceFieldCache, key: Hashable,
               request: MarchRequest) -> Optional[Held]:
        geo = request.geometry
        agent = agent_cell(request.pose, geo)
        self._take(fields, key, geo)
        why = None if request.is_target else fields.miss_reason(key, request.traversible, agent)
        if why is None or not self.marcher.available:
            return None
        served = fields.serving(request.traversible, agent)
        if served is None:
            return None
        sent = why if self.marcher.submit(key, request) else None   # none while one runs
        return Held(served[0], served[1], sent)

    def discard(self) -> None:
        self.marcher.discard()

    def close(self) -> None:
        self.marcher.close()

    def _take(self, fields: DistanceFieldCache, key: Hashable, geo) -> None:
        done = self.marcher.take()
        if done is None or (fields.key == key and done.key != key):
            return
        if self.on_finished is not None:
            self.on_finished(done.seconds)
        field = done.field
        if done.geometry != geo:
            offset = lattice_offset(done.geometry, geo)
            field = None if offset is None else reframed(field, *offset, geo.shape)
        if field is not None:
            fields.put(done.key, field)


def lattice_offset(old, new) -> Optional[Tuple[int, int]]:
    """(rows, cols) of ``old``'s cell (0, 0) in ``new`` (``MapGeometry``s) when both grids
    share one lattice (the map grew), else None."""
    res = new.resolution_m
    dc = (old.origin_xy_m[0] - new.origin_xy_m[0]) / res
    dr = (old.origin_xy_m[1] - new.origin_xy_m[1]) / res
    if old.resolution_m != res or abs(dc - round(dc)) > 1e-6 or abs(dr - round(dr)) > 1e-6:
        return None
    return int(round(dr)), int(round(dc))
