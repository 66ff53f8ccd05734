"""Bags from elsewhere and interrupted runs: unknown types are skipped, a corrupt chunk is a
clean error, type names from a bag never import arbitrary modules, and `goal record`,
`goal demo` and `goal replay --record` leave a readable bag after SIGINT, SIGTERM or an
error. (No reruns: a race here is a bug to fix.)"""

import logging
import os
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import wait_for

pytestmark = pytest.mark.ros
GOAL = [sys.executable, '-m', 'goal_ros.cli']


def _write_bag(path, n=5, custom=False, storage='mcap', size=0, step_ns=10_000_000):
    from rclpy.serialization import serialize_message
    from rosbags.rosbag2 import Writer
    from rosbags.rosbag2.enums import StoragePlugin
    from rosbags.typesys import Stores, get_typestore
    from std_msgs.msg import String
    ts = get_typestore(Stores.ROS2_JAZZY)
    plugin = StoragePlugin.MCAP if storage == 'mcap' else StoragePlugin.SQLITE3
    with Writer(path, version=9, storage_plugin=plugin) as w:
        a = w.add_connection('/chatter', 'std_msgs/msg/String', typestore=ts)
        c = w.add_connection('/custom', 'acme_msgs/msg/Gadget', msgdef='string name\n',
                             rihs01='RIHS01_' + '0' * 64) if custom else None
        for i in range(n):
            t = 1_000_000_000 + i * step_ns
            w.write(a, t, serialize_message(String(data=f'm{i}' + 'x' * size)))
            if c is not None:
                w.write(c, t, b'\x00\x01\x00\x00\x02\x00\x00\x00a\x00')
    return path


def _corrupt_second_chunk(bag):
    """Break the CRC of the MCAP file's second chunk (rosbags checks it when reading)."""
    f = next(Path(bag).glob('*.mcap'))
    d = bytearray(f.read_bytes())
    off, chunks = 8, []
    while off < len(d) and d[off] not in (0x00, 0x0F):       # up to the data end record
        op, ln = d[off], struct.unpack_from('<Q', d, off + 1)[0]
        if op == 0x06:
            chunks.append(off)
        off += 9 + ln
    assert len(chunks) >= 2, chunks
    crc = chunks[1] + 9 + 24            # start, end time, uncompressed size, then the CRC
    d[crc:crc + 4] = bytes(b ^ 0xFF for b in d[crc:crc + 4])
    f.write_bytes(bytes(d))


def test_message_class_resolves_only_installed_message_packages(tmp_path, monkeypatch):
    from std_msgs.msg import String
    from goal_ros.bags import BagError, message_class
    assert message_class('std_msgs/msg/String') is String
    pkg = tmp_path / 'evil_msgs'
    pkg.mkdir()
    marker = tmp_path / 'imported'
    (pkg / '__init__.py').write_text('')
    (pkg / 'msg.py').write_text(f'open({str(marker)!r}, "w").close()\nclass X: pass\n')
    monkeypatch.syspath_prepend(str(tmp_path))
    for bad in ('evil_msgs/msg/X', 'os/path/join', 'std_msgs/msg/__loader__',
                'std_msgs/srv/String', 'std_msgs/msg/../x', 'sensor_msgs/msg'):
        with pytest.raises(BagError, match='unknown message type'):
            message_class(bad)
    assert not marker.exists()


def test_player_skips_unknown_types_with_a_warning(ros, tmp_path, caplog):
    from std_msgs.msg import String
    from goal_ros.bags import BagPlayer, PlayOptions, read_messages
    bag = _write_bag(tmp_path / 'bag', n=3, custom=True)
    got = []
    ros.node.create_subscription(String, 'chatter', lambda m: got.append(m.data), 10)
    with caplog.at_level(logging.WARNING, logger='goal_ros.bags'):
        player = BagPlayer(ros.node, bag, PlayOptions(rate=10.0))
    assert player.skipped == {'/custom': 'acme_msgs/msg/Gadget'}
    assert 'acme_msgs/msg/Gadget' in caplog.text and '/custom' in caplog.text
    assert player.wait_for_subscribers((), 10)
    assert player.play() == 3
    assert wait_for(lambda: len(got) == 3, 10)
    player.close()
    assert [m.data for m in read_messages(bag, 'chatter')] == ['m0', 'm1', 'm2']
    assert read_messages(bag, 'custom') == []


def test_a_corrupt_chunk_is_a_clean_bag_error(ros, tmp_path):
    from goal_ros.bags import BagError, BagPlayer, PlayOptions
    bag = _write_bag(tmp_path / 'bag', n=3000, size=1000, step_ns=1000)
    _corrupt_second_chunk(bag)
    player = BagPlayer(ros.node, bag, PlayOptions(rate=1.0))
    with pytest.raises(BagError, match=r'corrupt.*after \d+ messages'):
        player.play()
    assert 0 < player.published < 3000
    player.close()


def _run(args, domain_id, **kw):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONPATH=os.environ.get('PYTHONPATH', str(Path(__file__).parents[2])))
    return subprocess.Popen(GOAL + args + ['--domain-id', str(domain_id)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, **kw)


def _finish(p, timeout):
    """``p.communicate(timeout)``; on a hang, the CLI's thread stacks (SIGUSR1) in the failure."""
    try:
        return p.communicate(timeout=timeout)[0]
    except subprocess.TimeoutExpired:
        p.send_signal(signal.SIGUSR1)
        time.sleep(2.0)
        p.kill()
        pytest.fail(f'no exit {timeout} s after the signal; stacks:\n{p.communicate()[0]}')


def _children(pid):
    out = []
    for d in Path('/proc').iterdir():
        if d.name.isdigit():
            try:
                if int((d / 'stat').read_text().rsplit(')', 1)[1].split()[1]) == pid:
                    out.append(int(d.name))
            except (OSError, IndexError, ValueError):
                pass
    return out


def _gone(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    try:     # a zombie has exited
        return (Path('/proc') / str(pid) / 'stat').read_text().rsplit(')', 1)[1].split()[0] == 'Z'
    except OSError:
        return True


def test_replay_error_stops_cleanly_and_leaves_a_readable_record_bag(tmp_path, domain_id):
    from goal_ros.bags import bag_topics
    bag = _write_bag(tmp_path / 'bag', n=3000, size=1000, step_ns=1000)
    _corrupt_second_chunk(bag)
    out = tmp_path / 'out'
    p = _run(['replay', str(bag), '--no-nodes', '--record', str(out), '--linger', '0'],
             domain_id)
    text, _ = p.communicate(timeout=90)
    assert p.returncode == 1, text
    assert 'corrupt' in text and 'Traceback' not in text, text
    assert isinstance(bag_topics(out), dict)           # metadata.yaml written: readable


def _ignore_sigint():
    signal.signal(signal.SIGINT, signal.SIG_IGN)


@pytest.mark.parametrize('sig, inherited', [(signal.SIGINT, 'default'), (signal.SIGTERM, 'default'),
                                            (signal.SIGINT, 'ignored')])
def test_replay_record_survives_a_signal(tmp_path, domain_id, sig, inherited):
    """'ignored': as when a script starts it in the background (SIGINT inherited as ignored),
    a launcher's Ctrl-C must still stop it cleanly."""
    from goal_ros.bags import bag_topics, read_messages
    bag = _write_bag(tmp_path / 'bag', n=20, step_ns=50_000_000)
    out = tmp_path / 'out'
    kw = {'preexec_fn': _ignore_sigint} if inherited == 'ignored' else {}
    p = _run(['replay', str(bag), '--no-nodes', '--loop', '--record', str(out),
              '--remap', '/chatter:=/action'], domain_id, **kw)
    try:
        assert wait_for(lambda: (out / 'metadata.yaml').exists() or
                        any(out.glob('*.mcap')) or p.poll() is not None, 60)
        time.sleep(3.0)                                 # playing (and recording) in a loop
        assert p.poll() is None, p.stdout.read()
        p.send_signal(sig)
        text = _finish(p, 60)
    finally:
        if p.poll() is None:
            p.kill()
    assert 'Traceback' not in text, text
    topics = bag_topics(out)
    assert topics.get('/action', 0) > 0, (topics, text)
    assert read_messages(out, 'action')[0].data.startswith('m')
    if sig == signal.SIGTERM:                      # and `goal replay` plays it back
        again = _run(['replay', str(out), '--no-nodes', '--rate', '50', '--linger', '0'],
                     domain_id)
        text, _ = again.communicate(timeout=60)
        assert again.returncode == 0 and f'played {topics["/action"]} messages' in text, text


def test_record_error_after_start_leaves_a_closed_bag(tmp_path, domain_id):
    from goal_ros.bags import bag_topics
    out = tmp_path / 'bag'
    p = _run(['record', '--out', str(out), '--set', 'not-a-parameter'], domain_id)
    text, _ = p.communicate(timeout=60)
    assert p.returncode != 0 and '--set needs NODE:NAME:=VALUE' in text, text
    assert '/rgb/image' in bag_topics(out)


@pytest.mark.timeout(150)
@pytest.mark.parametrize('command, sig', [('record', signal.SIGTERM), ('demo', signal.SIGINT),
                                          ('demo', signal.SIGTERM)])
def test_interrupted_while_waiting_for_the_nodes(tmp_path, domain_id, command, sig):
    from goal_ros.bags import bag_topics
    out = tmp_path / 'run'
    bag = out if command == 'record' else out / 'bag'
    extra = ['--no-rerun'] if command == 'demo' and sig == signal.SIGTERM else []
    # an episode far longer than the test: the run cannot end on its own before the signal
    p = _run([command, '--out', str(out), '--max-steps', '500', '--width', '64', '--height', '48']
             + extra, domain_id)
    try:
        assert wait_for(lambda: any(bag.glob('*.mcap')) or p.poll() is not None, 60)
        assert wait_for(lambda: len(_children(p.pid)) >= 4 or p.poll() is not None, 60)
        kids = _children(p.pid)
        assert p.poll() is None, p.stdout.read()
        p.send_signal(sig)
        text = _finish(p, 90)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode != 0 and 'Traceback' not in text, text
    assert 'interrupted' in text, text
    assert isinstance(bag_topics(bag), dict), text     # a bag rosbags (and goal replay) reads
    assert wait_for(lambda: all(_gone(k) for k in kids), 20), 'node processes left behind'
