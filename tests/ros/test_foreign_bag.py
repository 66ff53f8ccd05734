"""A robot's bag written by another tool (bare MCAP, zstd, RealSense names, real timing) replayed
with ``goal replay`` into the nodes: the map puts the room's walls where they are."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from foreign_bag import ROOM_X, ROOM_Y, TOPICS, BagSpec, write_bag

pytestmark = [pytest.mark.ros, pytest.mark.timeout(300)]
ROOT = Path(__file__).resolve().parents[2]


def _wall_distance(x, y):
    """Distance (m) from points to the nearest wall of the room."""
    return np.minimum.reduce([np.abs(x - ROOM_X[0]), np.abs(x - ROOM_X[1]),
                              np.abs(y - ROOM_Y[0]), np.abs(y - ROOM_Y[1])])


@pytest.mark.parametrize('depth_encoding', ['16UC1'])
def test_foreign_mcap_maps_the_walls_where_they_are(tmp_path, domain_id, depth_encoding):
    from goal_ros import convert as cv
    from goal_ros.bags import bag_topics, read_messages
    bag = write_bag(tmp_path / 'room.mcap', BagSpec(depth_encoding=depth_encoding))
    out = tmp_path / 'outputs'
    remap = [f"{TOPICS['rgb']}:=rgb/image", f"{TOPICS['depth']}:=depth/image",
             f"{TOPICS['info']}:=camera_info"]
    cmd = [sys.executable, '-m', 'goal_ros.cli', 'replay', str(bag), '--rate', '0.5',
           '--remap', *remap, '--params',
           str(ROOT / 'config' / 'robots' / 'realsense_d435_diffdrive.yaml'),
           '--record', str(out), '--linger', '6', '--domain-id', str(domain_id),
           '--set', "segmentation_node:label_source:='cloud'",
           '--set', 'imagination_node:prior_only:=true']
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=280)
    logs = {p.stem: p.read_text() for p in (tmp_path / '.outputs-replay-logs' / 'logs')
            .glob('*.log')}
    assert r.returncode == 0, r.stdout + r.stderr
    summary = [ln for ln in logs['mapping_node'].splitlines() if 'summary:' in ln]
    assert summary and 'resets' in summary[-1], logs['mapping_node'][-3000:]
    assert ' 0 resets' in summary[-1], summary            # odom newer than images: no reset
    assert 'time went backwards' not in logs['mapping_node']
    assert bag_topics(out).get('/goal/map', 0) > 0, (summary, logs['segmentation_node'][-2000:])
    grid = read_messages(out, 'goal/map')[-1]
    assert grid.header.frame_id == 'odom'                 # REP 105: the poses' frame
    arrays = cv.grid_to_arrays(grid)
    geo = arrays.geometry
    rows, cols = np.nonzero(arrays.values == 100)
    xs, ys = _cell_centres(geo, rows, cols)
    assert len(xs) > 200, 'too few obstacle cells'
    near = _wall_distance(xs, ys) < 0.2
    assert near.mean() > 0.9, f'{near.mean():.2f} of obstacle cells lie on a wall'
    # every wall is seen along most of its length (the robot turned a full circle)
    for axis, value, span in ((0, ROOM_X[0], ROOM_Y), (0, ROOM_X[1], ROOM_Y),
                              (1, ROOM_Y[0], ROOM_X), (1, ROOM_Y[1], ROOM_X)):
        along = ys if axis == 0 else xs
        on = np.abs((xs if axis == 0 else ys) - value) < 0.2
        covered = np.unique(np.floor(along[on] / 0.25))
        assert len(covered) >= 0.7 * (span[1] - span[0]) / 0.25, (axis, value, len(covered))
    # free space lies inside the room, and the floor the camera saw is free
    free_r, free_c = np.nonzero(arrays.values == 0)
    fx, fy = _cell_centres(geo, free_r, free_c)
    inside = (fx > ROOM_X[0] - 0.15) & (fx < ROOM_X[1] + 0.15) & (fy > ROOM_Y[0] - 0.15) & \
        (fy < ROOM_Y[1] + 0.15)
    assert inside.mean() > 0.97, f'{1 - inside.mean():.2f} of free cells outside the room'
    ring = (np.hypot(fx, fy) > 1.0) & (np.hypot(fx, fy) < 1.8)   # floor seen all around
    assert ring.sum() * geo.resolution_m ** 2 > 0.7 * np.pi * (1.8 ** 2 - 1.0 ** 2)


def _cell_centres(geo, rows, cols):
    x = geo.origin_xy_m[0] + (cols + 0.5) * geo.resolution_m
    y = geo.origin_xy_m[1] + (rows + 0.5) * geo.resolution_m
    return x, y
