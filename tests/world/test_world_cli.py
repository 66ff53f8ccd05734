"""`goal world ...` and `goal dataset ...` end to end on tiny inputs."""

import argparse

import numpy as np
import pytest
from PIL import Image

from goal_core.cli import dataset as dataset_cli
from goal_core.cli import world as world_cli


def _run(module, argv):
    parser = argparse.ArgumentParser()
    module.register(parser.add_subparsers(dest='command'))
    args = parser.parse_args(argv)
    return args.func(args)


def test_world_sample_show(tmp_path, capsys):
    scene = tmp_path / 'h.json'
    assert _run(world_cli, ['world', 'sample', '11', '--out', str(scene)]) == 0
    assert 'house 11:' in capsys.readouterr().out
    png = tmp_path / 'h.png'
    assert _run(world_cli, ['world', 'show', str(scene), '--out', str(png), '--mask', 'square']) == 0
    w, h = Image.open(png).size
    assert w > 300 and h > 300


def test_world_render_writes_three_images(tmp_path, repo_root):
    pytest.importorskip('open3d')
    try:
        import goal_core.world.render  # noqa: F401
    except ImportError:
        pytest.skip('renderer not available')
    out = tmp_path / 'views'
    example = str(repo_root / 'docs/examples/two_room_house.json')
    assert _run(world_cli, ['world', 'render', example, '--out-dir', str(out),
                            '--pose', '2.5', '2.5', '-90']) == 0
    depth = np.array(Image.open(out / 'depth.png'))
    assert depth.dtype == np.uint16 and depth.shape == (480, 640)
    # looking south at the sofa, whose front face is 2.5 - 0.95 = 1.55 m away
    assert abs(int(depth[300, 320]) - 1550) < 60
    assert np.array(Image.open(out / 'rgb.png')).shape == (480, 640, 3)
    assert (out / 'labels.png').exists()


def test_dataset_build_and_info(tmp_path, capsys):
    out = tmp_path / 'pairs'
    argv = ['dataset', 'build', '--out', str(out), '--split', 'val', '--houses', '2',
            '--samples-per-house', '1', '--no-progress']
    assert _run(dataset_cli, argv) == 0
    assert '2 samples from 2 houses' in capsys.readouterr().out
    assert _run(dataset_cli, ['dataset', 'info', str(out), '--png', str(tmp_path / 's.png')]) == 0
    text = capsys.readouterr().out
    assert 'split:     val, seeds 1000000..1000001' in text and (tmp_path / 's.png').exists()


def test_the_version_2_house_config_is_the_v2_generator():
    """config/datasets/houses_v2.yaml rebuilds the first-stage data of the shipped
    imagination model (scripts/train_ablations.sh): the v2 generator with its defaults."""
    from pathlib import Path
    from goal_core.config import load_config
    from goal_core.world.config import DatasetConfig, HouseConfig
    path = Path(__file__).resolve().parents[2] / 'config' / 'datasets' / 'houses_v2.yaml'
    cfg = load_config(DatasetConfig, path)
    v2 = HouseConfig.v2()
    assert cfg.house.version == 2
    assert tuple(cfg.house.rooms_range) == tuple(v2.rooms_range)
    assert cfg.house.m2_per_room == v2.m2_per_room
