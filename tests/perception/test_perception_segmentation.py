"""Sparse UNet, Lovasz loss, training schedule, checkpoints (tiny widths, CPU)."""

import numpy as np
import pytest
import torch

from goal_core.config import to_dict
from goal_core.perception.config import SegTrainConfig, UNetConfig
from goal_core.perception.labels import NUM_CLASSES
from goal_core.perception.lovasz import lovasz_softmax
from goal_core.perception.seg_data import load_cloud, save_cloud, synthetic_room
from goal_core.perception.seg_train import SegTrainer, evaluate, lr_at
from goal_core.perception.segmenter import CheckpointError, Segmenter, save_checkpoint
from goal_core.perception.sparse_unet import SparseUNet

TINY = UNetConfig(base_channels=8, channel_mults=(1, 2, 2), blocks_per_level=(1, 1, 1))


@pytest.fixture(autouse=True)
def _one_thread():
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def tiny_cfg(**kw):
    base = dict(steps=30, batch_size=1, lr=0.1, crop_points=10 ** 9, eval_every=1000,
                checkpoint_every=1000, model=TINY)
    base.update(kw)
    return SegTrainConfig(**base)


def test_lovasz_known_values():
    labels = torch.tensor([0, 0, 1, 1])
    perfect = torch.nn.functional.one_hot(labels, 2).float()
    assert float(lovasz_softmax(perfect, labels)) == pytest.approx(0.0)
    # all-wrong hard prediction: Jaccard loss 1 for both classes
    assert float(lovasz_softmax(1 - perfect, labels)) == pytest.approx(1.0)
    ignored = torch.tensor([0, -1, 1, -1])
    assert float(lovasz_softmax(perfect, ignored)) == pytest.approx(0.0)


def test_lr_schedule_warmup_then_cosine():
    lrs = [lr_at(s, 100, 0.05, 0.05) for s in range(100)]
    assert lrs[0] == pytest.approx(0.01) and lrs[4] == pytest.approx(0.05)
    assert max(lrs) == pytest.approx(0.05)
    assert all(a >= b for a, b in zip(lrs[4:], lrs[5:])) and lrs[-1] < 1e-3


def test_network_labels_every_voxel():
    room = synthetic_room(np.random.default_rng(3), size_m=2.0, n_objects=2)
    seg = Segmenter(SparseUNet(TINY)).segment(room.points, room.colors)
    assert seg.labels.shape == (len(room),) and seg.confidence.shape == (len(room),)
    assert seg.labels.min() >= 0 and seg.labels.max() < NUM_CLASSES
    assert ((seg.confidence > 0) & (seg.confidence <= 1)).all()
    tiny = Segmenter(SparseUNet(TINY))
    one = tiny.segment(np.array([[1.0, 2.0, 0.0]]), np.zeros((1, 3), np.uint8))
    assert one.labels.shape == (1,) and one.labels[0] >= 0
    flat = tiny.segment(room.points[:50] * [1, 0, 0], room.colors[:50])   # a line of voxels
    assert (flat.labels >= 0).all()
    bad = tiny.segment(np.full((3, 3), np.nan), np.zeros((3, 3), np.uint8))
    assert (bad.labels == -1).all() and (bad.confidence == 0).all()


def test_network_overfits_a_tiny_cloud(tmp_path):
    room = synthetic_room(np.random.default_rng(0), size_m=2.5, n_objects=3)
    trainer = SegTrainer(tiny_cfg(steps=30), [room], [], tmp_path)
    import goal_core.perception.seg_train as st
    before = evaluate(trainer.model, [room]).miou
    orig = st.augment
    st.augment = lambda cloud, rng: cloud
    try:
        trainer.run()
    finally:
        st.augment = orig
    after = evaluate(trainer.model, [room]).miou
    assert after > 0.85 and after > before + 0.3


def test_checkpoint_round_trip(tmp_path):
    model = SparseUNet(TINY)
    for p in model.parameters():
        torch.nn.init.normal_(p, std=0.2)
    path = tmp_path / 'seg.pt'
    save_checkpoint(path, model, {'step': 7})
    loaded = Segmenter.from_checkpoint(path)
    assert loaded.meta['step'] == 7 and loaded.cfg == TINY
    room = synthetic_room(np.random.default_rng(1), size_m=2.0, n_objects=2)
    a = Segmenter(model).segment(room.points, room.colors)
    b = loaded.segment(room.points, room.colors)
    np.testing.assert_array_equal(a.labels, b.labels)
    np.testing.assert_allclose(a.confidence, b.confidence, atol=1e-6)
    save_checkpoint(tmp_path / 'half.pt', model, half=True)
    c = Segmenter.from_checkpoint(tmp_path / 'half.pt').segment(room.points, room.colors)
    assert (c.labels == a.labels).mean() > 0.95      # fp16 storage changes little
    bad = tmp_path / 'bad.pt'
    bad.write_bytes(b'not a checkpoint')
    with pytest.raises(CheckpointError):
        Segmenter.from_checkpoint(bad)
    torch.save({'format': 'something-else'}, bad)
    with pytest.raises(CheckpointError):
        Segmenter.from_checkpoint(bad)


def test_training_resumes_exactly(tmp_path):
    room = synthetic_room(np.random.default_rng(2), size_m=2.0, n_objects=2)
    straight = SegTrainer(tiny_cfg(steps=4), [room], [], tmp_path / 'a')
    straight.run()
    first = SegTrainer(tiny_cfg(steps=4), [room], [], tmp_path / 'b')
    first.run(stop_after_s=0.0)                       # stops (and saves) after one step
    assert first.step == 1
    second = SegTrainer(tiny_cfg(steps=4), [room], [], tmp_path / 'b')
    assert second.resume() and second.step == 1
    second.run()
    for p, q in zip(straight.model.state_dict().values(), second.model.state_dict().values()):
        torch.testing.assert_close(p, q)
    lines = (tmp_path / 'b' / 'metrics.jsonl').read_text().splitlines()
    assert len(lines) == 4


def test_cloud_shard_round_trip(tmp_path):
    room = synthetic_room(np.random.default_rng(4), size_m=2.0, n_objects=1)
    save_cloud(tmp_path / 'cloud_1_0.npz', room)
    back = load_cloud(tmp_path / 'cloud_1_0.npz')
    np.testing.assert_array_equal(back.points, room.points)
    np.testing.assert_array_equal(back.labels, room.labels)


def test_train_cli_registers_segmentation():
    import argparse
    from goal_core.perception.cli import register_train
    parser = argparse.ArgumentParser()
    register_train(parser.add_subparsers(dest='cmd'))
    args = parser.parse_args(['segmentation', '--steps', '10', '--max-minutes', '1'])
    assert args.steps == 10 and args.lr == 0.05 and callable(args.func)


def test_feature_sets_and_warm_start_across_features(tmp_path):
    from goal_core.config import ConfigError, from_dict
    with pytest.raises(ValueError):
        UNetConfig(in_channels=6, features=('xyz', 'rgb', 'normal'))
    with pytest.raises(ValueError):
        UNetConfig.for_features(('xyz', 'colour'))
    # old checkpoints (no 'features' key) still load as xyz + rgb
    old = {k: v for k, v in to_dict(TINY).items() if k != 'features'}
    assert from_dict(UNetConfig, old).features == ('xyz', 'rgb')
    src = SparseUNet(TINY)
    for p in src.parameters():
        torch.nn.init.normal_(p, std=0.2)
    save_checkpoint(tmp_path / 'src.pt', src)
    new = UNetConfig.for_features(('height', 'rgb', 'normal'), base_channels=8,
                                  channel_mults=(1, 2, 2), blocks_per_level=(1, 1, 1))
    room = synthetic_room(np.random.default_rng(5), size_m=2.0, n_objects=1)
    trainer = SegTrainer(tiny_cfg(model=new), [room], [], tmp_path / 'run')
    trainer.init_from(tmp_path / 'src.pt')
    w_old, w_new = src.stem[0].weight.detach(), trainer.model.stem[0].weight.detach()
    torch.testing.assert_close(w_new[..., 0], w_old[..., 2])       # height <- z of xyz
    torch.testing.assert_close(w_new[..., 1:4], w_old[..., 3:6])   # rgb kept
    assert (w_new[..., 4:] == 0).all()                              # normals start at zero
    torch.testing.assert_close(trainer.model.head.weight, src.head.weight)
    seg = Segmenter(trainer.model).segment(room.points, room.colors)
    assert (seg.labels >= 0).all()
    with pytest.raises(ConfigError):
        from_dict(UNetConfig, {'in_channels': 4, 'features': ['xyz', 'normal']})


def test_normals_of_planes_and_object_crops():
    from goal_core.perception.seg_train import crop
    from goal_core.perception.sparse_unet import voxel_normals
    g = np.stack(np.meshgrid(np.arange(6), np.arange(6), [3]), -1).reshape(-1, 3)
    np.testing.assert_allclose(voxel_normals(g), np.tile([0, 0, 1], (len(g), 1)), atol=1e-6)
    wall = g[:, [2, 0, 1]]                                          # the plane x = 3
    np.testing.assert_allclose(np.abs(voxel_normals(wall)[:, 0]), 1.0, atol=1e-6)
    assert (voxel_normals(np.array([[0, 0, 0]])) == 0).all()        # a lone voxel has none
    room = synthetic_room(np.random.default_rng(6), size_m=4.0, n_objects=1)
    obj = (room.labels < 21).mean()
    rng = np.random.default_rng(0)
    hits = [(crop(room, 200, rng, 1.0).labels < 21).any() for _ in range(20)]
    assert all(hits) and obj < 0.2


def test_class_balanced_crops_draw_rare_categories_as_often_as_common_ones():
    from goal_core.perception.seg_data import LabelledCloud
    from goal_core.perception.seg_train import crop
    rng = np.random.default_rng(1)
    # along x: a bed (label 6) of 990 points at 0-10 m, a bathtub (15) of 10 points at
    # 20 m, wall (21) at 30-60 m; a 20-point crop centred on one never reaches the other
    x = np.concatenate([rng.uniform(0, 10, 990), rng.uniform(20, 20.1, 10),
                        rng.uniform(30, 60, 1000)])
    pts = np.stack([x, np.zeros_like(x), np.ones_like(x)], 1).astype(np.float32)
    labels = np.concatenate([np.full(990, 6), np.full(10, 15), np.full(1000, 21)])
    cloud = LabelledCloud(pts, np.zeros((len(x), 3), np.uint8), labels.astype(np.int16), 0)

    def rare_share(power):
        r = np.random.default_rng(0)
        return np.mean([(crop(cloud, 20, r, 1.0, power).labels == 15).any()
                        for _ in range(400)])

    assert rare_share(0.0) < 0.05            # uniform over object voxels: 1 % of them
    assert 0.4 < rare_share(1.0) < 0.6       # uniform over the two categories present
    with pytest.raises(ValueError, match='crop_class_power'):
        SegTrainConfig(crop_class_power=1.5)


def test_init_from_grows_the_encoder_with_identity_blocks(tmp_path):
    src = SparseUNet(TINY)
    for p in src.parameters():
        torch.nn.init.normal_(p, std=0.2)
    src.eval()
    save_checkpoint(tmp_path / 'src.pt', src)
    deeper = UNetConfig(base_channels=8, channel_mults=(1, 2, 2), blocks_per_level=(1, 3, 2))
    room = synthetic_room(np.random.default_rng(6), size_m=2.0, n_objects=2)
    trainer = SegTrainer(tiny_cfg(model=deeper, steps=3), [room], [], tmp_path / 'run')
    trainer.init_from(tmp_path / 'src.pt')
    assert [len(e) for e in trainer.model.encoders] == [1, 3, 2]
    want = Segmenter(src).probabilities(room.points, room.colors)
    got = Segmenter(trainer.model).probabilities(room.points, room.colors)
    np.testing.assert_allclose(got, want, atol=1e-5)        # the grown UNet starts as the file
    trainer.model.train()
    trainer.run()                                            # the new blocks leave identity
    assert torch.count_nonzero(trainer.model.encoders[1][2].bn2.weight) > 0
    fewer = UNetConfig(base_channels=8, channel_mults=(1, 2, 2), blocks_per_level=(1, 1, 0))
    with pytest.raises(ValueError, match='has UNet'):
        SegTrainer(tiny_cfg(model=fewer), [room], [], tmp_path / 'x').init_from(tmp_path / 'src.pt')


def test_blocks_per_level_option_parses_or_names_the_mistake():
    from goal_core.perception.cli import _blocks
    assert _blocks(None) == {}                       # the UNetConfig default stays the default
    assert _blocks('1,1,4,4') == {'blocks_per_level': (1, 1, 4, 4)}
    with pytest.raises(SystemExit, match='--blocks-per-level'):
        _blocks('1,one,2')
