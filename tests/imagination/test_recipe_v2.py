"""Recipe v2 (metric crop, potentials, t = 0 mass, moving-pixel loss, online masks)."""

import ast
from pathlib import Path

import numpy as np
import pytest
import torch

from goal_core.imagination.config import (CouplingConfig, ImaginationConfig,
                                          ImaginationTrainConfig, ModelSection, TrainSection)
from goal_core.imagination.coupling import make_grid_coupling, sample_times
from goal_core.imagination.crop import known_fraction, to_model_grid
from goal_core.imagination.data import potential_channels, prepare_grid_sample
from goal_core.imagination.imagine import Imaginer
from goal_core.imagination.models import build_model
from goal_core.imagination.synthetic import SyntheticDataset, synthetic_pair
from goal_core.imagination.train import Trainer, weighted_loss
from goal_core.maps import FIRST_CATEGORY_CHANNEL, MapGeometry, SemanticMap

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(autouse=True)
def _one_thread():
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def test_known_fraction_counts_cells_per_pixel():
    obs = np.zeros((8, 8), bool)
    obs[0:2, 0:2] = True        # pixel (0, 0) fully seen
    obs[2, 2] = True            # one cell of pixel (1, 1)
    frac = known_fraction(obs, 4)
    assert frac[0, 0] == 1.0 and frac[1, 1] == 0.25 and frac[3, 3] == 0.0


def test_model_grid_freezes_only_fully_observed_pixels():
    data = np.zeros((3, 40, 40), np.float32)
    data[0, 10:30, 10:30] = 1.0
    data[0, 30, 10:30] = 1.0                 # a row that half-fills the next pixel row
    obs = data.max(axis=0) > 0
    g = to_model_grid(data, obs, side_cells=40, size=20)   # 2 cells per pixel
    assert g.partial.shape == (3, 20, 20)
    # the window is centred on the observed box (rows 10..30, cols 10..29)
    top, left = g.window.top, g.window.left
    for r in range(20):
        for c in range(20):
            cells = obs[max(top + 2 * r, 0):top + 2 * r + 2, max(left + 2 * c, 0):left + 2 * c + 2]
            full_seen = cells.size == 4 and cells.all()
            assert g.frozen[r, c] == full_seen
            assert g.seen_any[r, c] == cells.any()
    assert (g.seen_any & ~g.frozen).any()   # a boundary ring exists and is not frozen


def test_potentials_are_gaussian_in_the_distance_to_the_nearest_object():
    m = np.zeros((2, 30, 30), bool)
    m[0, 15, 15] = True
    pot = potential_channels(m, pixel_m=0.25, sigma_m=1.0, margin=5)
    assert pot.shape == (2, 20, 20)
    assert pot[0, 10, 10] == pytest.approx(1.0)                    # the object pixel
    assert pot[0, 10, 14] == pytest.approx(np.exp(-0.5), rel=1e-5)  # 4 px = 1 m = sigma
    assert not pot[1].any()                                        # no object, no potential


def test_grid_sample_target_and_prior_shapes():
    pair = synthetic_pair(3, 48)
    s = prepare_grid_sample(pair.partial, pair.full, 32, 3.2, None, None,
                            np.random.default_rng(0), 0.05, 'potential', 0.5)
    assert s.partial.shape == s.target.shape == (23, 32, 32)
    assert s.target[FIRST_CATEGORY_CHANNEL:].max() == pytest.approx(1.0)
    assert 0.0 < s.target[FIRST_CATEGORY_CHANNEL:].mean() < 0.5     # smooth, not everywhere 1


def test_grid_coupling_frozen_pixels_do_not_move():
    n, c, L = 2, 23, 16
    g = torch.Generator().manual_seed(0)
    partial = (torch.rand(n, c, L, L, generator=g) > 0.8).float()
    seen = torch.zeros(n, 1, L, L)
    seen[..., :8] = 1
    frozen = torch.zeros(n, 1, L, L)
    frozen[..., :6] = 1
    target = torch.rand(n, c, L, L, generator=g)
    prior = torch.rand(n, c, L, L, generator=g) * 1e-3
    b = make_grid_coupling(partial * seen, target, prior, seen, frozen, noise_std=0.1, generator=g)
    fr = frozen.bool().expand_as(partial)
    assert torch.equal(b.x0[fr], b.x1[fr])                   # zero velocity on frozen pixels
    unk = (1 - seen).bool().expand_as(partial)
    assert b.x0[unk].std() == pytest.approx(0.1, rel=0.2)     # the noise lives on unknown pixels
    bd = (seen.bool() & ~frozen.bool()).expand_as(partial)
    assert torch.equal(b.x0[bd], (partial * seen)[bd])        # boundary starts from what was seen
    assert torch.allclose(b.x1[unk], (target + 1500.0 * prior)[unk])


def test_zero_mass_time_sampling():
    t = sample_times(4000, 'zero_mass', torch.Generator().manual_seed(1), t0_mass=0.5)
    share = (t == 0).float().mean().item()
    assert 0.45 < share < 0.55 and t.max() <= 1.0
    assert (sample_times(50, 'zero_mass', None, t0_mass=1.0) == 0).all()
    with pytest.raises(ValueError):
        CouplingConfig(time_sampling='bogus')


def test_weighted_loss_ignores_frozen_pixels_and_weights_channels():
    pred = torch.zeros(1, 23, 4, 4)
    target = torch.zeros(1, 23, 4, 4)
    move = torch.zeros(1, 1, 4, 4)
    move[..., :2] = 1
    target[:, 5, :, 2:] = 10.0                       # error only on frozen pixels
    assert weighted_loss(pred, target, move, 'moving').item() == 0.0
    assert weighted_loss(pred, target, move, 'all').item() > 0.0
    target2 = torch.zeros(1, 23, 4, 4)
    target2[:, 0] = 1.0                              # free channel error
    a = weighted_loss(pred, target2, move, 'moving', 2.0, 0.1).item()
    b = weighted_loss(pred, target2, move, 'moving', 2.0, 1.0).item()
    assert a == pytest.approx(0.1 * b)


def _v2_cfg(tmp_path, steps=4, **train):
    tr = dict(steps=steps, batch_size=2, lr=1e-3, warmup_frac=0.0, plateau_frac=0.0,
              log_every=1, ckpt_every=2, ema_warmup=True, seed=5, out_dir=str(tmp_path),
              loss_region='moving', loss_category_weight=2.0, loss_free_obstacle_weight=0.1)
    tr.update(train)
    return ImaginationTrainConfig(
        ModelSection(name='DiT-tiny/8-32', t_scale=1000.0),
        CouplingConfig(crop_mode='metric', crop_m=1.6, target='potential',
                       potential_sigma_m=0.3, time_sampling='zero_mass', prior_lambda=1500.0),
        TrainSection(**tr))


def test_v2_training_resumes_exactly(tmp_path):
    ds = SyntheticDataset(5, 48)
    full = Trainer(_v2_cfg(tmp_path / 'a'), ds)
    full.run()
    part = Trainer(_v2_cfg(tmp_path / 'b'), ds)
    part.run(steps=2)
    again = Trainer(_v2_cfg(tmp_path / 'b'), ds)
    again.load()
    again.run()
    for k, v in full.model.state_dict().items():
        assert torch.equal(v, again.model.state_dict()[k]), k


def test_a_training_step_adds_the_weighted_ranking_loss(tmp_path, monkeypatch):
    """The trainer's loss with ``loss_rank_weight`` = its loss without + weight x the ranking
    loss of the same batch (a second trainer with the weight 0: same seed, same batch)."""
    import goal_core.imagination.train as train
    seen = []
    real = train.ranking_loss
    monkeypatch.setattr(train, 'ranking_loss',
                        lambda *a, **k: seen.append(real(*a, **k)) or seen[-1])
    ds = SyntheticDataset(5, 48)
    on = train.Trainer(_v2_cfg(tmp_path / 'on', loss_rank_weight=0.5), ds).train_step()
    off = train.Trainer(_v2_cfg(tmp_path / 'off'), ds).train_step()
    assert len(seen) == 1 and seen[0].item() > 0
    assert on.loss == pytest.approx(off.loss + 0.5 * seen[0].item(), rel=1e-5)


def test_v2_file_round_trip_and_inference(tmp_path):
    from goal_core.config import to_dict
    from goal_core.imagination.checkpoint import save_weights
    cfg = _v2_cfg(tmp_path)
    cfg.coupling.noise_std = 0.2
    model = build_model(cfg.model.dit_config('dependent'))
    torch.nn.init.normal_(model.final_layer.linear.weight, std=0.5)   # a non-zero field
    path = tmp_path / 'v2.pt'
    save_weights(path, model.state_dict(), to_dict(cfg), {'n_steps': 2})
    im = Imaginer.from_checkpoint(path)
    assert im.crop_mode == 'metric' and im.crop_m == pytest.approx(1.6)
    assert im.cfg.n_steps == 2 and im.cfg.noise_std == pytest.approx(0.2)
    assert im.model.cfg.t_scale == 1000.0
    pair = synthetic_pair(4, 48)
    sm = SemanticMap(pair.partial.astype(np.float32), MapGeometry(48, 48))
    r = im.imagine(sm, 'chair', n_samples=3)
    observed = pair.partial.any(axis=0)
    assert np.array_equal(r.imagined.data[:, observed], sm.data[:, observed])
    assert len(r.samples) == 3
    assert not np.allclose(r.samples[0], r.samples[1])           # different draws


def test_old_format_files_still_load(tmp_path):
    """A session-2 file (its config has none of the v2 keys) loads as before: raw t,
    the expand crop, its training noise."""
    from goal_core.config import to_dict
    from goal_core.imagination.checkpoint import save_weights
    cfg = to_dict(ImaginationTrainConfig(ModelSection(name='DiT-tiny/8-32')))
    del cfg['model']['t_scale']
    for k in ('t0_mass', 'crop_mode', 'crop_m', 'target', 'potential_sigma_m'):
        del cfg['coupling'][k]
    for k in ('loss_region', 'loss_category_weight', 'loss_free_obstacle_weight', 'val_data',
              'val_max_samples', 'val_n_steps'):
        del cfg['train'][k]
    model = build_model(ImaginationTrainConfig(ModelSection(name='DiT-tiny/8-32'))
                        .model.dit_config('dependent'))
    save_weights(tmp_path / 'old.pt', model.state_dict(), cfg, {'waypoint_threshold': 0.05})
    im = Imaginer.from_checkpoint(tmp_path / 'old.pt')
    assert im.model.cfg.t_scale == 1.0 and im.crop_mode == 'expand'
    assert im.cfg.waypoint_threshold == 0.05 and im.cfg.n_steps == ImaginationConfig().n_steps


def test_shipped_file_loads():
    path = REPO / 'models' / 'imagination_goal.pt'
    if not path.exists():
        pytest.skip('no shipped file')
    im = Imaginer.from_checkpoint(path)
    assert im.size == 64 and im.cfg.n_steps >= 1


def test_online_house_cache(tmp_path):
    from goal_core.imagination.houses import HouseCache, OnlineMaskDataset, build_house_cache
    man = build_house_cache(tmp_path / 'h', [0, 1], 'train', houses_per_shard=1)
    assert man['num_houses'] == 2
    mtime = (tmp_path / 'h' / 'houses_00000.npz').stat().st_mtime_ns
    build_house_cache(tmp_path / 'h', [0, 1], 'train', houses_per_shard=1)   # resume: kept
    assert (tmp_path / 'h' / 'houses_00000.npz').stat().st_mtime_ns == mtime
    ds = OnlineMaskDataset(HouseCache(tmp_path / 'h'))
    a = ds.draw(0, np.random.default_rng(1))
    b = ds.draw(0, np.random.default_rng(1))
    c = ds.draw(0, np.random.default_rng(2))
    assert np.array_equal(a.partial, a.full & a.mask[None])
    assert np.array_equal(a.mask, b.mask) and not np.array_equal(a.mask, c.mask)
    assert 0 < a.mask.mean() < 1
    with pytest.raises(ValueError):
        build_house_cache(tmp_path / 'x', [2_000_000], 'train')


def test_prior_candidate_cap():
    from goal_core.priors.field import PriorFieldConfig, candidate_sets
    from goal_core.priors.matrices import load_prior
    p = load_prior('chatgpt')
    uncapped = candidate_sets(p, PriorFieldConfig(max_candidates=0))
    capped = candidate_sets(p, PriorFieldConfig())
    for i, (u, c) in enumerate(zip(uncapped, capped)):
        if len(u) >= 8:
            nearest = [j for j in np.argsort(p.distance_m[i], kind='stable') if j != i][:5]
            assert list(c) == nearest
        else:
            assert list(c) == list(u)
    assert any(len(u) >= 8 for u in uncapped)


def test_imagination_package_has_no_import_cycle():
    pkg = REPO / 'goal_core' / 'imagination'
    mods = {f'goal_core.imagination.{p.stem}': p for p in pkg.glob('*.py') if p.stem != '__init__'}
    graph = {}
    for name, path in mods.items():
        deps = set()
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):       # every import, lazy ones included
            if isinstance(node, ast.ImportFrom) and node.module in mods:
                deps.add(node.module)
        graph[name] = deps
    seen, stack = set(), []

    def visit(n):
        if n in stack:
            raise AssertionError('import cycle: ' + ' -> '.join(stack[stack.index(n):] + [n]))
        if n in seen:
            return
        stack.append(n)
        for d in graph[n]:
            visit(d)
        stack.pop()
        seen.add(n)
    for n in graph:
        visit(n)
