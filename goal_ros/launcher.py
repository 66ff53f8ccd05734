"""Start the node executables as separate processes and stop them cleanly (no ros2 launch).

Used by ``goal demo``/``record``/``replay`` and the multi-process tests.
"""

from __future__ import annotations

import logging
import os
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Optional, Sequence

from goal_core.assets import find_asset

logger = logging.getLogger(__name__)

PIPELINE = ('mapping_node', 'segmentation_node', 'imagination_node', 'planner_node')

# ``GOAL_ROS_NATIVE_STACKS=1``: a node that outlives ``Launcher.stop`` also gets its native
# (C/C++) thread stacks written to its log by gdb before the SIGKILL, where gdb is installed.
# A hang inside rclpy/rmw (destroy_node) shows no Python frame below the call.
NATIVE_STACKS_ENV = 'GOAL_ROS_NATIVE_STACKS'
NATIVE_STACKS_TIMEOUT_S = 60.0


def write_native_stacks(pid: int, log_path: Path,
                        timeout_s: float = NATIVE_STACKS_TIMEOUT_S) -> bool:
    """Append every native thread's backtrace of process ``pid`` (gdb, batch mode) to
    ``log_path``; False where gdb is missing, cannot attach or runs out of time."""
    gdb = shutil.which('gdb')
    if gdb is None:
        return False
    try:
        with open(log_path, 'ab') as fh:
            fh.write(f'\n--- native stacks of pid {pid} (gdb) ---\n'.encode())
            fh.flush()
            done = subprocess.run([gdb, '-p', str(pid), '-batch', '-nx',
                                   '-ex', 'thread apply all bt'],
                                  stdout=fh, stderr=subprocess.STDOUT, timeout=timeout_s)
        return done.returncode == 0
    except (OSError, subprocess.TimeoutExpired):
        return False


def ros_env(domain_id: Optional[int] = None) -> Dict[str, str]:
    """Environment for node processes: localhost discovery, one domain, line-buffered logs."""
    env = dict(os.environ)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    if domain_id is not None:
        env['ROS_DOMAIN_ID'] = str(domain_id)
    env['PYTHONUNBUFFERED'] = '1'
    from goal_ros.nodes.common import use_shipped_dds_profile
    use_shipped_dds_profile(env)
    env['RCUTILS_COLORIZED_OUTPUT'] = '0'
    env.setdefault('OMP_NUM_THREADS', '1')
    return env


def pid_domain_id() -> int:
    """A domain id in 1..100 from the process id (tests and demos run side by side)."""
    return 1 + os.getpid() % 100


def executable(name: str) -> List[str]:
    exe = shutil.which(name, path=os.path.dirname(sys.executable) + os.pathsep +
                       os.environ.get('PATH', ''))
    if exe:
        return [exe]
    return [sys.executable, '-m', f'goal_ros.nodes.{name}']


def params_file() -> str:
    return str(find_asset('config/goal_ros.yaml'))


# Signals the launcher defers while it forks a node (see ``Launcher.start``).
_DEFERRED = {signal.SIGINT, signal.SIGTERM, signal.SIGHUP}


def _die_with_parent() -> None:
    """Linux: the child gets SIGTERM when the launching process dies (no orphans); it
    also takes back the signals the parent deferred around the fork."""
    signal.pthread_sigmask(signal.SIG_UNBLOCK, _DEFERRED)
    try:
        import ctypes
        ctypes.CDLL('libc.so.6', use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


@dataclass
class NodeProcess:
    name: str
    popen: subprocess.Popen
    log_path: Path

    def log(self) -> str:
        try:
            return self.log_path.read_text(errors='replace')
        except FileNotFoundError:
            return ''


class Launcher:
    """Runs node executables with ``--ros-args`` and collects their logs in ``log_dir``."""

    def __init__(self, log_dir, domain_id: Optional[int] = None, params: Optional[str] = None,
                 extra_params: Sequence[str] = (), native_stacks: Optional[bool] = None):
        """``native_stacks``: gdb's stacks of a node that will not stop (see ``stop``);
        None reads ``GOAL_ROS_NATIVE_STACKS``."""
        self.native_stacks = (os.environ.get(NATIVE_STACKS_ENV, '') == '1'
                              if native_stacks is None else native_stacks)
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.env = ros_env(domain_id)
        self.params = params if params is not None else params_file()
        self.extra_params = [str(p) for p in extra_params]   # after the shipped file: they win
        self.procs: List[NodeProcess] = []

    def start(self, name: str, overrides: Sequence[str] = (),
              extra: Sequence[str] = ()) -> NodeProcess:
        args = executable(name) + ['--ros-args']
        for f in ([self.params] if self.params else []) + self.extra_params:
            args += ['--params-file', f]
        for o in overrides:
            args += ['-p', f'{name}:{o}']
        args += list(extra)
        log_path = self.log_dir / f'{name}.log'
        fh = open(log_path, 'ab')
        # A signal that lands during the fork would run its handler inside an at-fork
        # callback, where Python drops (and prints) the handler's exception: defer it to
        # just after the fork, where it raises normally.
        old_mask = signal.pthread_sigmask(signal.SIG_BLOCK, _DEFERRED)
        try:
            popen = subprocess.Popen(args, stdout=fh, stderr=subprocess.STDOUT, env=self.env,
                                     start_new_session=True, preexec_fn=_die_with_parent)
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, old_mask)
        fh.close()
        proc = NodeProcess(name, popen, log_path)
        self.procs.append(proc)
        return proc

    def alive(self) -> Dict[str, bool]:
        return {p.name: p.popen.poll() is None for p in self.procs}

    def stop(self, sig: int = signal.SIGINT, timeout_s: float = 15.0) -> Dict[str, int]:
        """Signal every process, wait, escalate to SIGKILL; returns exit codes. A process
        still running at the deadline is first sent SIGUSR1, so the node (``spin_node``
        registers faulthandler on it) writes every thread's Python stack to its log, and with
        ``native_stacks`` gdb adds the native ones."""
        for p in self.procs:
            if p.popen.poll() is None:
                p.popen.send_signal(sig)
        deadline = time.monotonic() + timeout_s
        codes = {}
        for p in self.procs:
            try:
                codes[p.name] = p.popen.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                logger.warning('%s still running %.0f s after signal %d: stacks in %s, then '
                               'SIGKILL', p.name, timeout_s, sig, p.log_path)
                p.popen.send_signal(signal.SIGUSR1)
                try:
                    codes[p.name] = p.popen.wait(timeout=1.0)
                except subprocess.TimeoutExpired:
                    if self.native_stacks and not write_native_stacks(p.popen.pid, p.log_path):
                        logger.warning('%s: no native stacks (gdb missing or not allowed '
                                       'to attach)', p.name)
                    p.popen.kill()
                    codes[p.name] = p.popen.wait()
        return codes
