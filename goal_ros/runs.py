"""Run the node pipeline as separate processes with an in-process observer (demo, record,
replay and the integration tests share this).

rclpy installs no signal handlers here (``SignalHandlerOptions.NO``): the CLI turns SIGINT
and SIGTERM into ``KeyboardInterrupt`` in the main thread (``goal_ros.interrupts``) and always
calls ``Pipeline.finish``, which stops the nodes and closes the bag whatever failed first."""

from __future__ import annotations

import logging
import re
import signal
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Sequence

from goal_ros import interrupts
from goal_ros.launcher import PIPELINE, Launcher

logger = logging.getLogger(__name__)


@dataclass
class RunResult:
    results: List[dict]
    actions: Dict[str, int]
    topic_counts: Dict[str, int]
    exit_codes: Dict[str, int]
    logs: Dict[str, str]
    timed_out: bool
    wall_s: float
    notes: List[str] = field(default_factory=list)


# The simulator's ground-truth labels stand in when no segmentation model is shipped.
# (Inputs need no QoS override: 'auto' subscribes reliable to the simulator's reliable
# publishers, so a lock-stepped frame is never lost.)
PIPELINE_OVERRIDES = {'mapping_node': ['use_label_image:=true']}


def sim_overrides(episodes: int, house: str, max_steps: int, width: int, height: int,
                  house_side_m: float = 0.0, target: str = '') -> List[str]:
    out = [f'n_episodes:={episodes}', f"house:='{house}'", f'max_steps:={max_steps}',
           f'width:={width}', f'height:={height}', f'house_side_m:={float(house_side_m)}',
           'episode_gap_s:=1.0', 'publish_labels:=true']
    if target:
        out.append(f'target:={target}')
    return out


class Pipeline:
    """Launches nodes, spins an ``Observer`` in this process, stops everything on exit."""

    def __init__(self, out_dir, domain_id: int, bag_path=None, bag_topics=None, rrd_path=None,
                 params: Optional[str] = None, extra_params: Sequence[str] = ()):
        from goal_ros.nodes.common import use_shipped_dds_profile
        use_shipped_dds_profile()          # the player and recorder in this process too
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions
        from goal_ros.observer import Observer
        self.out_dir = Path(out_dir)
        self.launcher = Launcher(self.out_dir / 'logs', domain_id, params, extra_params)
        self.context = Context()
        self.observer = None
        self._finished = None
        # the observer records the camera topics: a simulator must wait for it (wait_for_nodes)
        self.records_camera = bag_path is not None and 'rgb/image' in (bag_topics or {})
        rclpy.init(context=self.context, domain_id=domain_id, args=[],
                   signal_handler_options=SignalHandlerOptions.NO)
        try:
            self.observer = Observer(bag_path, bag_topics, rrd_path, context=self.context)
            # One thread: the observer's callbacks share one group, and a second thread
            # only made rclpy's MultiThreadedExecutor loop compete with them for the GIL.
            self.executor = SingleThreadedExecutor(context=self.context)
            self.executor.add_node(self.observer)
            self.thread = threading.Thread(target=self.executor.spin, daemon=True)
            self.thread.start()
        except BaseException:       # an error or a signal half-way: leave a closed bag
            if self.observer is not None:
                self.observer.close()
                self.observer.destroy_node()
            rclpy.try_shutdown(context=self.context)
            raise
        self.t0 = time.monotonic()

    def start(self, name: str, overrides: Sequence[str] = ()):
        return self.launcher.start(name, overrides)

    def start_pipeline(self, overrides: Dict[str, Sequence[str]] = None):
        for name in PIPELINE:
            self.start(name, (overrides or {}).get(name, ()))

    def wait_ready(self, timeout_s: float = 180.0) -> bool:
        """Wait until the pipeline is up: the imagine service, the planner and the mapper."""
        from nav_msgs.srv import GetMap
        client = self.observer.create_client(GetMap, 'goal/imagine')
        deadline = time.monotonic() + timeout_s
        try:
            while time.monotonic() < deadline:
                if (client.service_is_ready() and self.observer.count_publishers('action') > 0
                        and self.observer.count_subscribers('rgb/image') > 0
                        and self.observer.count_subscribers('goal/semantic_map/objects')
                        + self.observer.count_subscribers('goal/semantic_map') > 1):
                    return True
                if not all(self.launcher.alive().values()):
                    return False
                interrupts.check()
                time.sleep(0.1)
            return False
        finally:
            self.observer.destroy_client(client)

    def wait_results(self, n: int, timeout_s: float, on_result=None) -> bool:
        """Wait for ``n`` episode results (``on_result(index, result dict)`` for each as it
        comes); False on timeout or when a node process exited."""
        self.observer.expected = n
        deadline = time.monotonic() + timeout_s
        seen = 0
        while time.monotonic() < deadline:
            results = list(self.observer.results)
            if on_result is not None:
                for k in range(seen, len(results)):
                    on_result(k, results[k])
            seen = len(results)
            if len(results) >= n:
                return True
            dead = [k for k, v in self.launcher.alive().items() if not v]
            if dead:
                logger.error('node process(es) exited early: %s', ', '.join(dead))
                return False
            interrupts.check()
            time.sleep(0.2)
        return False

    def finish(self, timed_out: bool = False) -> RunResult:
        """Stop the nodes, close the bag and the recording, shut rclpy down (once; each step
        runs even if an earlier one failed, and SIGINT/SIGTERM cannot cut it short)."""
        import rclpy
        if self._finished is not None:
            return self._finished
        interrupts.acknowledge()
        previous = {}
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
            try:
                previous[sig] = signal.signal(sig, signal.SIG_IGN)
            except (ValueError, OSError):
                pass
        codes = {}
        try:
            try:
                codes = self.launcher.stop()
            finally:
                # The executor stops before the bag closes: closing destroys the recording
                # subscriptions (and their QoS event handlers), and destroying them while the
                # spin thread builds its wait set raised InvalidHandle in that thread.
                try:
                    self.executor.shutdown()
                    self.thread.join(timeout=10)
                finally:
                    try:
                        self.observer.close()
                    finally:
                        self.observer.destroy_node()
                        rclpy.try_shutdown(context=self.context)
        finally:
            for sig, h in previous.items():
                if sig != signal.SIGINT:    # a second Ctrl-C stays ignored until exit
                    signal.signal(sig, h)
        counts = dict(self.observer.recorder.counts) if self.observer.recorder else {}
        logs = {p.name: p.log() for p in self.launcher.procs}
        self._finished = RunResult(list(self.observer.results), dict(self.observer.actions),
                                   counts, codes, logs, timed_out, time.monotonic() - self.t0,
                                   model_notes(logs))
        return self._finished


def model_notes(logs: Dict[str, str]) -> List[str]:
    """The nodes' one-line statements about which models they use or miss."""
    notes = []
    for name, text in logs.items():
        for line in text.splitlines():
            if re.search(r'model|imaginer:', line) and ('WARN' in line or 'INFO' in line):
                notes.append(f'{name}: {line.split("]: ", 1)[-1].strip()}')
    return notes
