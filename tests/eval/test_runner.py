"""Closed-loop episodes in a tiny hand-made house (2-D visibility, no rendering)."""

import json

import numpy as np
import pytest

from goal_core.agent.agent import ObjectNavAgent
from goal_core.agent.config import ObjectNavConfig
from goal_core.agent.factory import build_policy
from goal_core.agent.observation import EvidenceMapper
from goal_core.agent.policies.imagination import ImaginationPolicy
from goal_core.eval.config import EvalConfig
from goal_core.eval.records import load_records
from goal_core.eval.runner import EpisodeJob, run_episode, run_episodes
from goal_core.eval.world import EpisodeWorld
from goal_core.geometry import Pose2D
from goal_core.world.episodes import Episode, TargetDistances
from goal_core.world.maps import full_semantic_map
from goal_core.world.scene import Door, ObjectInstance, Room, Scene

CFG = EvalConfig(mode='gt2d', max_steps=150)


def two_rooms() -> EpisodeWorld:
    """Two 4 x 3 m rooms joined by a door; a chair in the far corner of the second."""
    scene = Scene(8.0, 3.0, [Room(0, 'living', 0, 0, 4, 3), Room(1, 'bedroom', 4, 0, 8, 3)],
                  [Door((0, 1), (4.0, 1.5), 0.9, 'y')],
                  [ObjectInstance(0, 'chair', (7.4, 2.5, 0.45), (0.5, 0.5, 0.9))],
                  name='two_rooms')
    gt = full_semantic_map(scene)
    return EpisodeWorld('two_rooms', scene, gt, TargetDistances(gt))


def episode(world, eid='toy-0'):
    start = Pose2D(1.0, 1.0, np.pi)  # facing away from the door
    return Episode(eid, -1, start, 'chair', world.distances.distance('chair', start.x, start.y))


class PointingImaginer:
    """Imagines the target at one fixed world point (x, y); counts its calls."""

    def __init__(self, xy):
        self.xy, self.calls = xy, 0

    def imagine(self, partial, target, n_steps=None, n_samples=1):
        from goal_core.agent.policies.oracle import OracleImagination
        self.calls += 1
        prob = np.zeros(partial.geometry.shape, np.float32)
        r, c = (int(v) for v in partial.geometry.world_to_cell(*self.xy))
        cell = (int(np.clip(r, 0, prob.shape[0] - 1)), int(np.clip(c, 0, prob.shape[1] - 1)))
        prob[cell] = 1.0
        return OracleImagination(partial, prob, cell, True)


@pytest.mark.parametrize('policy', ['frontier', 'oracle'])
def test_policies_find_the_chair(policy):
    world = two_rooms()
    ep = episode(world)
    agent = ObjectNavAgent(build_policy(policy, world.gt.semantic), EvidenceMapper())
    r = run_episode(world, ep, agent, CFG, policy)
    assert r.success and r.called_stop and r.dts_m == 0.0
    assert 0 < r.spl <= 1.0 and r.path_length_m >= ep.geodesic_m * r.spl - 1e-6
    assert r.steps < CFG.max_steps and len(r.trajectory) >= 2


def test_oracle_is_efficient_and_imagination_runs_only_when_due():
    world = two_rooms()
    ep = episode(world)
    oracle = run_episode(world, ep, ObjectNavAgent(build_policy('oracle', world.gt.semantic),
                                                   EvidenceMapper()), CFG, 'oracle')
    assert oracle.spl > 0.6
    imaginer = PointingImaginer((7.4, 2.5))
    agent = ObjectNavAgent(ImaginationPolicy(imaginer, 'goal'), EvidenceMapper())
    r = run_episode(world, ep, agent, CFG, 'goal')
    assert r.success
    # The waypoint was never too close, too far or stuck before the chair came into view:
    # one imagination for the whole episode.
    assert imaginer.calls == 1 == r.imaginations


def test_an_agent_that_never_stops_fails():
    world = two_rooms()
    ep = episode(world)

    class Spinner(ObjectNavAgent):
        def step(self, obs):
            super().step(obs)
            return 'turn_left'

    agent = Spinner(build_policy('frontier'), EvidenceMapper())
    r = run_episode(world, ep, agent, EvalConfig(mode='gt2d', max_steps=20), 'spin')
    assert not r.success and not r.called_stop and r.steps == 20 and r.spl == 0.0
    assert r.dts_m == pytest.approx(ep.geodesic_m, abs=0.05)


def test_run_episodes_saves_each_record_and_resumes(tmp_path, monkeypatch):
    world = two_rooms()
    import goal_core.eval.runner as runner
    monkeypatch.setattr(runner, 'load_world', lambda spec: world)
    jobs = [EpisodeJob('two_rooms', episode(world, f'toy-{k}'), 'frontier') for k in range(2)]
    first = run_episodes(jobs, tmp_path, CFG, ObjectNavConfig(), workers=1)
    assert len(first) == 2 and len(load_records(tmp_path)) == 2
    saved = json.loads((tmp_path / 'episodes' / 'toy-0.json').read_text())
    assert saved['policy'] == 'frontier' and saved['success'] is True
    again = run_episodes(jobs, tmp_path, CFG, ObjectNavConfig(), workers=1)
    assert again == []  # nothing left to do


def test_the_agent_map_is_centred_on_the_start_and_knows_nothing_of_the_house():
    from goal_core.eval.runner import agent_map_geometry
    world = two_rooms()
    start = Pose2D(1.0, 1.0, 0.0)
    geo = agent_map_geometry(start, 48.0, world.gt.geometry)
    assert geo.shape == (960, 960)
    r, c = geo.world_to_cell(start.x, start.y)
    assert (int(r), int(c)) == (480, 480)
    # Cells line up with the simulator's raster (an integer offset) ...
    dx = (geo.origin_xy_m[0] - world.gt.geometry.origin_xy_m[0]) / geo.resolution_m
    assert abs(dx - round(dx)) < 1e-9
    # ... and the map reaches far beyond the 8 x 3 m house on every side.
    x0, x1, y0, y1 = geo.extent_m
    assert x0 < -20 and x1 > 24 and y0 < -20 and y1 > 24


def test_random_goals_are_not_confined_to_the_true_house():
    world = two_rooms()
    agent = ObjectNavAgent(build_policy('random'), EvidenceMapper())
    r = run_episode(world, episode(world), agent, EvalConfig(mode='gt2d', max_steps=60), 'random')
    ox, oy = agent.full_geometry.origin_xy_m
    res = agent.full_geometry.resolution_m
    xs = [ox + (w[2] + 0.5) * res for w in r.waypoints]
    ys = [oy + (w[1] + 0.5) * res for w in r.waypoints]
    outside = [not (0 <= x <= 8 and 0 <= y <= 3) for x, y in zip(xs, ys)]
    assert r.waypoints and any(outside)   # it does not know where the house ends


def test_a_record_made_for_another_episode_under_the_same_id_is_rerun(tmp_path):
    from goal_core.eval.runner import episode_key, pending_jobs
    world = two_rooms()
    ep = episode(world)
    job = EpisodeJob('two_rooms', ep, 'frontier')
    rec = run_episode(world, ep, ObjectNavAgent(build_policy('frontier'), EvidenceMapper()),
                      EvalConfig(mode='gt2d', max_steps=5), 'frontier')
    from goal_core.eval.records import save_record
    rec.episode_key = episode_key(job.spec, ep)
    save_record(tmp_path, rec)
    assert pending_jobs([job], tmp_path) == []
    moved = EpisodeJob('two_rooms', Episode(ep.episode_id, -1, Pose2D(2.0, 1.0, 0.0), 'chair',
                                            ep.geodesic_m), 'frontier')
    assert pending_jobs([moved], tmp_path) == [moved]


def test_a_record_made_under_other_settings_is_rerun(tmp_path):
    from goal_core.agent.config import ExplorationConfig, ObjectNavConfig
    from goal_core.eval.records import save_record
    from goal_core.eval.runner import config_key, episode_key, pending_jobs
    world = two_rooms()
    ep = episode(world)
    job = EpisodeJob('two_rooms', ep, 'frontier')
    cfg = EvalConfig(mode='gt2d', max_steps=5)
    rec = run_episode(world, ep, ObjectNavAgent(build_policy('frontier'), EvidenceMapper()),
                      cfg, 'frontier')
    rec.episode_key = episode_key(job.spec, ep)
    old = config_key(cfg, ObjectNavConfig())
    new = config_key(cfg, ObjectNavConfig(exploration=ExplorationConfig(cost_per_m=6.0)))
    assert old != new and old == config_key(cfg, ObjectNavConfig())
    rec.config_key = old
    save_record(tmp_path, rec)
    assert pending_jobs([job], tmp_path, old) == []
    assert pending_jobs([job], tmp_path, new) == [job]
    rec.config_key = None                      # written before the key existed: trusted
    save_record(tmp_path, rec)
    assert pending_jobs([job], tmp_path, new) == []


def test_the_blind_zone_wedge_stops_at_a_wall():
    """The floor wedge the agent assumes free must not reach through a mapped wall (it
    used to, leaving free cells outside the house: frontiers that never went away)."""
    world = two_rooms()
    start = Pose2D(3.3, 0.35, 0.0)      # 0.7 m from the wall x = 4 m, facing it (door: y > 1.05)
    ep = Episode('wall-0', -1, start, 'chair', world.distances.distance("chair", 3.3, 0.35))
    agent = ObjectNavAgent(build_policy('frontier'), EvidenceMapper())
    run_episode(world, ep, agent, EvalConfig(mode='gt2d', max_steps=1), 'frontier')
    g = agent.full_geometry
    rr, cc = np.nonzero(agent._full['assumed_free'])
    x, y = g.cell_to_world(rr, cc)
    assert rr.size > 100                                  # the floor in front is assumed free
    assert x.max() < 4.0                                  # ... and nothing behind the wall
    assert (x > 3.6).any()                                # it reaches close to the wall


def test_a_setting_added_at_its_neutral_value_keeps_old_records_valid():
    """``pocket_max_m2`` came after records existed: at 0 (the behaviour before it) the key
    is the one hashed without the field, so those records stay valid (the 2-D mode runs at
    0: af239f14 is the key of the committed gt2d records, 49233141 that of the gt ones made
    before the pocket rule); any other value, the depth modes' default, reruns them."""
    from dataclasses import asdict, replace
    from goal_core.agent.config import ExplorationConfig, ObjectNavConfig
    from goal_core.eval.config import agent_config_for, exploration_for
    from goal_core.eval.runner import config_key
    assert 'pocket_max_m2' in asdict(ExplorationConfig())
    off = ObjectNavConfig(exploration=replace(ExplorationConfig(), pocket_max_m2=0.0))
    # (frontier's key: the imagination policies' keys also carry the waypoint smoothing)
    assert config_key(EvalConfig(mode='gt'), off, 'frontier') == '49233141'
    assert config_key(EvalConfig(mode='gt'), agent_config_for('gt'), 'frontier') != '49233141'
    assert exploration_for('gt2d').pocket_max_m2 == 0.0 < exploration_for('gt').pocket_max_m2
    assert config_key(EvalConfig(mode='gt2d'), agent_config_for('gt2d'), 'frontier') == 'af239f14'
    with pytest.raises(ValueError, match='unknown mode'):
        exploration_for('gt3d')


def test_waypoint_smoothing_enters_the_key_only_when_it_is_used(monkeypatch):
    """The smoothed waypoint (the imaginer's default sigma 1.25 m since session 12, or a
    sigma in the agent config) reruns the records of the learned argmax policies and no
    others; at 0 (the rule before it) the committed gt2d key af239f14 is kept."""
    from dataclasses import replace
    from functools import partial
    from goal_core.agent.config import PolicyConfig
    from goal_core.eval.config import agent_config_for
    from goal_core.eval.runner import config_key
    from goal_core.imagination import config as imagination_config
    base = agent_config_for('gt2d')
    gt2d = EvalConfig(mode='gt2d')
    assert base.policy.waypoint_smoothing_m is None
    assert imagination_config.ImaginationConfig().waypoint_smoothing_m == 1.25
    assert config_key(gt2d, base, 'goal') != 'af239f14' == config_key(gt2d, base, 'frontier')
    plain = partial(imagination_config.ImaginationConfig, waypoint_smoothing_m=0.0)
    monkeypatch.setattr(imagination_config, 'ImaginationConfig', plain)
    assert config_key(gt2d, base) == config_key(gt2d, base, 'goal') == 'af239f14'
    smooth = replace(base, policy=PolicyConfig(waypoint_smoothing_m=1.25))
    explicit = config_key(gt2d, smooth)
    assert explicit != 'af239f14'
    assert config_key(gt2d, smooth, 'goal') == config_key(gt2d, smooth, 'oracle') != 'af239f14'
    # Random, frontier and goal_frontier never take an argmax: their records stay valid.
    for policy in ('random', 'frontier', 'goal_frontier'):
        assert config_key(gt2d, smooth, policy) == 'af239f14'
    monkeypatch.undo()
    # A sigma in the agent config overrides the imaginer's: its key ignores their default.
    assert config_key(gt2d, smooth) == explicit
    # The oracle's and the prior's imaginers have no smoothing setting of their own.
    for policy in ('frontier', 'oracle', 'prior_only'):
        assert config_key(gt2d, base, policy) == 'af239f14'


def test_goal_frontier_weight_reruns_goal_frontier_records_only():
    """``PolicyConfig.frontier_prob_weight`` / ``frontier_prob_reach_m`` are read by goal_frontier
    alone: another value reruns its records, no other policy's; at the values the policy had
    as constants (30, 2 m) the committed gt2d key af239f14 is kept."""
    from dataclasses import replace
    from goal_core.agent.config import PolicyConfig
    from goal_core.eval.config import agent_config_for
    from goal_core.eval.runner import config_key
    base = agent_config_for('gt2d')
    gt2d = EvalConfig(mode='gt2d')
    assert config_key(gt2d, base, 'goal_frontier') == 'af239f14'
    for change in ({'frontier_prob_weight': 100.0}, {'frontier_prob_reach_m': 3.0}):
        other = replace(base, policy=replace(base.policy, **change))
        assert config_key(gt2d, other, 'goal_frontier') != 'af239f14'
        for policy in ('random', 'frontier'):
            assert config_key(gt2d, other, policy) == 'af239f14'
        assert config_key(gt2d, other, 'goal') == config_key(gt2d, base, 'goal')
    with pytest.raises(ValueError, match='frontier_prob_weight'):
        PolicyConfig(frontier_prob_weight=-1.0)


def test_a_new_agent_revision_reruns_old_records(monkeypatch):
    from goal_core.agent import config as agent_config
    from goal_core.agent.config import ObjectNavConfig
    from goal_core.eval.runner import config_key
    before = config_key(CFG, ObjectNavConfig())
    monkeypatch.setattr(agent_config, 'AGENT_REVISION', agent_config.AGENT_REVISION + 1)
    assert config_key(CFG, ObjectNavConfig()) != before


def test_a_retuned_learned_detection_rule_reruns_learned_records_only(monkeypatch):
    """gt and gt2d records do not depend on the learned rule: their key ignores it (and keeps
    the value it hashed before, so the committed records stay valid); learned ones rerun."""
    from dataclasses import replace
    from goal_core.agent import detection
    from goal_core.agent.config import ObjectNavConfig
    from goal_core.eval.runner import _GT_KEY_LEARNED_DETECTION, config_key
    modes = ('gt', 'gt2d', 'learned')
    before = {m: config_key(replace(CFG, mode=m), ObjectNavConfig()) for m in modes}
    monkeypatch.setattr(detection, 'LEARNED_DETECTION',
                        replace(detection.LEARNED_DETECTION, min_confidence=0.55))
    after = {m: config_key(replace(CFG, mode=m), ObjectNavConfig()) for m in modes}
    assert after['gt'] == before['gt'] and after['gt2d'] == before['gt2d']
    assert after['learned'] != before['learned']
    # the frozen value is a DetectionConfig as it was (every field, valid values)
    assert detection.DetectionConfig(**_GT_KEY_LEARNED_DETECTION).min_confidence == 0.7


@pytest.mark.parametrize('bearing_deg, expected', [(0.0, 'stop'), (80.0, 'turn_left'),
                                                   (-80.0, 'turn_right')])
def test_stuck_next_to_the_target_the_agent_faces_it_before_stopping(bearing_deg, expected):
    """Stuck beside the target (turning in place to face it reads as a deadlock), the agent
    must still turn toward it first: success needs the target in view from the stop pose."""
    from goal_core.maps import MapGeometry
    from goal_core.planning.planner import PlanResult
    agent = ObjectNavAgent(build_policy('frontier'), EvidenceMapper())
    geo = MapGeometry(80, 80, (-2.0, -2.0), 0.05)
    agent.reset('chair', geo)
    agent._set_window((0, 80, 0, 80))     # the whole map is the active window
    pose = Pose2D(0.0, 0.0, 0.0)
    target = np.zeros(agent.geometry.shape, bool)
    tx, ty = np.cos(np.radians(bearing_deg)), np.sin(np.radians(bearing_deg))
    target[tuple(int(v) for v in agent.geometry.world_to_cell(0.6 * tx, 0.6 * ty))] = True
    agent.rule.deadlocked = lambda: True
    agent._plan = lambda *a, **k: PlanResult('move_forward', None, None, 0.1, True, False)
    plan = agent._plan_to_target(None, target, pose)
    assert plan.action == expected and plan.stop == (expected == 'stop')


def test_waypoints_are_placed_in_the_world_from_the_agent_maps_corner():
    from goal_core.eval.figures import waypoint_xy_m
    world = two_rooms()
    ep = episode(world)
    agent = ObjectNavAgent(build_policy('frontier'), EvidenceMapper())
    rec = run_episode(world, ep, agent, EvalConfig(mode='gt2d', max_steps=20), 'frontier')
    assert rec.waypoints and rec.map_origin_xy_m is not None
    xy = waypoint_xy_m(rec, agent.full_geometry.resolution_m)
    step, row, col, _ = rec.waypoints[0]
    expect = agent.full_geometry.cell_to_world(row, col)
    assert np.allclose(xy[0], expect)
    assert (0.0 <= xy[:, 0]).all() and (xy[:, 0] <= 8.0).all()      # inside the house
    assert (0.0 <= xy[:, 1]).all() and (xy[:, 1] <= 3.0).all()


def test_a_target_seen_at_the_end_of_a_look_around_is_chased_not_forgotten():
    """Fifteen turns in place read as a deadlock; when the target comes into view during
    them the agent must go for it (the deadlock clock restarts), not forget it."""
    from goal_core.maps import MapGeometry
    from goal_core.planning.planner import PlanResult
    agent = ObjectNavAgent(build_policy('frontier'), EvidenceMapper())
    agent.reset('chair', MapGeometry(80, 80, (-2.0, -2.0), 0.05))
    agent._set_window((0, 80, 0, 80))
    for _ in range(agent.cfg.goal_update.deadlock_steps):
        agent.rule.record_position((0.0, 0.0))          # turning on the spot
    assert agent.rule.deadlocked()
    target = np.zeros(agent.geometry.shape, bool)
    target[tuple(int(v) for v in agent.geometry.world_to_cell(1.5, 0.0))] = True
    chase = PlanResult('move_forward', None, None, 1.2, True, False)
    agent._target_mask = lambda semantic: target
    agent._plan = lambda *a, **k: chase
    agent._plan_to_waypoint = lambda *a, **k: None
    assert agent._plan_to_goal(None, None, Pose2D(0.0, 0.0, 0.0)) is chase
    assert not agent.target_invalid.any()


def test_euler_steps_come_from_the_setting_then_the_model_card_then_the_fallback():
    from goal_core.agent.config import PolicyConfig

    class Learned:
        def __init__(self, card):
            self.card_n_steps = card

    assert ImaginationPolicy(Learned(1), 'goal', PolicyConfig()).n_steps() == 1
    assert ImaginationPolicy(Learned(None), 'goal_no_llm', PolicyConfig()).n_steps() == 16
    assert ImaginationPolicy(Learned(1), 'goal', PolicyConfig(n_steps=8)).n_steps() == 8
    assert ImaginationPolicy(PointingImaginer((0, 0)), 'x', PolicyConfig()).n_steps() is None


def test_a_noisy_imagination_episode_does_not_depend_on_the_episodes_before_it():
    """The imaginer's noise generator restarts from the episode's seed (ImaginationPolicy.
    reset): the same episode gives the same record whether or not another ran first in the
    process (before, a worker's goal episodes depended on its job order)."""
    import torch
    from goal_core.imagination.config import ImaginationConfig
    from goal_core.imagination.dit import DiT, model_config
    from goal_core.imagination.imagine import Imaginer
    torch.manual_seed(0)
    imaginer = Imaginer(DiT(model_config('DiT-tiny/8-32')),
                        ImaginationConfig(n_steps=2, noise_std=0.5, waypoint_threshold=0.0))
    world = two_rooms()
    cfg = EvalConfig(mode='gt2d', max_steps=25)

    def run(eid):
        agent = ObjectNavAgent(ImaginationPolicy(imaginer, 'goal'), EvidenceMapper())
        return run_episode(world, episode(world, eid), agent, cfg, 'goal')

    first = run('toy-1')
    run('toy-2')                                  # draws noise in between
    again = run('toy-1')
    assert first.imaginations > 1
    assert again.trajectory == first.trajectory and again.waypoints == first.waypoints
    imaginer.reseed(5)
    a = torch.randn(4, generator=imaginer._gen)
    imaginer.reseed(5)
    assert torch.equal(a, torch.randn(4, generator=imaginer._gen))


def test_incremental_segmentation_settings_enter_the_learned_key_only(monkeypatch):
    """The incremental passes' settings change learned-mode labels, so a new default
    (``fuse_context`` since session 18) reruns the learned records; gt and gt2d records
    (af239f14) keep their key. At the settings the older learned records were made with,
    nothing is added to the key."""
    from functools import partial
    from goal_core.eval.config import agent_config_for
    from goal_core.eval.runner import _incremental_key, config_key
    from goal_core.perception import incremental
    learned = EvalConfig(mode='learned')
    now = config_key(learned, agent_config_for('learned'), 'frontier')
    assert _incremental_key() == {'fuse_context': True}
    monkeypatch.setattr(incremental, 'IncrementalConfig',
                        partial(incremental.IncrementalConfig, fuse_context=False))
    assert _incremental_key() == {}
    assert config_key(learned, agent_config_for('learned'), 'frontier') != now
    assert config_key(EvalConfig(mode='gt2d'), agent_config_for('gt2d'), 'frontier') == 'af239f14'
    monkeypatch.setattr(incremental, 'IncrementalConfig',
                        partial(incremental.IncrementalConfig, fuse_context=False, context_m=1.0))
    assert _incremental_key() == {'context_m': 1.0}
