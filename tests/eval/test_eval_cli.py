"""`goal eval` end to end on a folder with one tiny hand-made house (2-D visibility)."""

import argparse
import json

import pytest

from goal_core.cli import evaluate
from goal_core.world.scene import Door, ObjectInstance, Room, Scene
from goal_core.world.scene_io import save_scene


def parse(argv):
    parser = argparse.ArgumentParser()
    evaluate.register(parser.add_subparsers(dest='command'))
    return parser.parse_args(['eval'] + argv)


@pytest.fixture
def scenes(tmp_path):
    folder = tmp_path / 'scenes'
    folder.mkdir()
    scene = Scene(8.0, 3.0, [Room(0, 'living', 0, 0, 4, 3), Room(1, 'bedroom', 4, 0, 8, 3)],
                  [Door((0, 1), (4.0, 1.5), 0.9, 'y')],
                  [ObjectInstance(0, 'bed', (6.5, 1.5, 0.3), (1.6, 2.0, 0.6))], name='toy')
    save_scene(scene, folder / 'toy.json')
    return folder


def test_eval_writes_records_table_and_figures(scenes, tmp_path, capsys):
    out = tmp_path / 'run'
    args = parse(['--policy', 'frontier', '--scenes', str(scenes), '--episodes', '2',
                  '--episodes-per-scene', '2', '--mode', 'gt2d', '--max-steps', '120',
                  '--out', str(out), '--figures', '1'])
    assert args.func(args) == 0
    records = json.loads((out / 'records.json').read_text())
    assert len(records) == 2 and {r['target'] for r in records} == {'bed'}
    table = (out / 'summary.md').read_text()
    assert '| frontier | 2 |' in table and 'SR %' in table
    assert (out / 'category_sr.png').stat().st_size > 0
    assert list((out / 'trajectories').glob('*.png'))
    # Rerun: everything is already there, nothing runs again, same table.
    assert args.func(args) == 0
    assert len(json.loads((out / 'records.json').read_text())) == 2


def test_eval_one_episode_with_rerun_recording(scenes, tmp_path, capsys):
    out = tmp_path / 'one'
    rrd = tmp_path / 'ep.rrd'
    args = parse(['--policy', 'oracle', '--scenes', str(scenes), '--episodes', '1',
                  '--mode', 'gt2d', '--max-steps', '80', '--out', str(out),
                  '--episode-id', 'toy-0', '--rerun-recording', str(rrd)])
    assert args.func(args) == 0
    assert rrd.stat().st_size > 1000
    assert 'toy-0: target bed, success True' in capsys.readouterr().out


def test_eval_rejects_test_seeds_outside_their_split(tmp_path, capsys):
    args = parse(['--policy', 'frontier', '--seeds', '5:9', '--out', str(tmp_path)])
    assert args.func(args) == 2
    assert 'not in the' in capsys.readouterr().err
