"""Run ObjectNav episodes: one episode in a loop, many in parallel, resumable.

Each finished episode is written at once as ``out_dir/episodes/<id>.json`` (atomically);
a rerun skips the episodes already there, so a killed evaluation resumes where it stopped.
"""

from __future__ import annotations

import json
import logging
import math
import multiprocessing as mp
import os
import time
import traceback
import zlib
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Callable, Dict, Iterable, List, Optional, Union

import numpy as np

from goal_core.agent.agent import ObjectNavAgent
from goal_core.agent.config import ObjectNavConfig
from goal_core.agent.factory import POLICY_MODELS, build_agent, build_mapper, build_policy
from goal_core.agent.observation import Observation
from goal_core.atomic import atomic_save_with
from goal_core.embodiment import AgentConfig, CameraConfig
from goal_core.geometry import Pose2D
from goal_core.maps import MapGeometry
from goal_core.eval.config import EvalConfig
from goal_core.eval.metrics import spl_term
from goal_core.eval.records import EpisodeRecord, record_path, save_record
from goal_core.eval.success import SuccessConfig, judge_stop
from goal_core.eval.visibility import visible_window
from goal_core.eval.world import EpisodeWorld, load_world
from goal_core.world.episodes import Episode

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class EpisodeJob:
    """One episode to run: where (scene spec), what (episode), with which policy."""

    spec: str
    episode: Episode
    policy: str
    save_maps: bool = False
    out_dir: Optional[str] = None   # overrides run_episodes' folder (benchmarks: one per policy)


def camera_for(cfg: EvalConfig) -> CameraConfig:
    return replace(CameraConfig(), width=cfg.camera_width, height=cfg.camera_height)


def make_sim(world: EpisodeWorld, cfg: EvalConfig):
    from goal_core.world.motion import WorldSim
    from goal_core.world.render import RenderConfig
    return WorldSim(world.scene, AgentConfig(max_steps=cfg.max_steps), camera_for(cfg),
                    allow_sliding=cfg.allow_sliding, render_config=RenderConfig(n_threads=1))


def observe(sim, world: EpisodeWorld, mode: str, collided: Optional[bool]) -> Observation:
    pose = sim.pose
    if mode == 'gt2d':
        return Observation(pose, collided=collided,
                           visible=visible_window(world.observable, pose,
                                                  heights_m=world.gt.heights_m))
    frame = sim.observe()
    labels = frame.labels if mode == 'gt' else None
    return Observation(pose, rgb=frame.rgb, depth_m=frame.depth_m, labels=labels,
                       T_map_optical=frame.T_map_optical, collided=collided)


def agent_map_geometry(start: Pose2D, size_m: float, lattice: MapGeometry) -> MapGeometry:
    """The agent's square map of side ``size_m`` centred on ``start``.

    Its cells line up with ``lattice`` (the simulator's raster; only its sub-cell phase is
    used, so 2-D evidence can be pasted without resampling): nothing about the house's
    size or position reaches the agent."""
    res = lattice.resolution_m
    n = int(round(size_m / res))
    ox, oy = lattice.origin_xy_m
    c = math.floor((start.x - ox) / res) - n // 2
    r = math.floor((start.y - oy) / res) - n // 2
    return MapGeometry(n, n, (ox + c * res, oy + r * res), res)


def run_episode(world: EpisodeWorld, episode: Episode, agent: ObjectNavAgent, cfg: EvalConfig,
                policy_name: str, on_step: Optional[Callable] = None,
                maps_path: Optional[Path] = None) -> EpisodeRecord:
    """Run one episode to ``stop`` or ``cfg.max_steps`` actions; return its record.

    The agent's map is ``cfg.map_size_m`` square centred on the start pose
    (``agent_map_geometry``): it knows nothing of the house beyond what it observes.
    Success follows ``goal_core.eval.success`` (stop near a view point, target in view).

    ``on_step(step, obs, action, agent)`` is called after every decision (recordings).
    """
    cpu0, wall0 = time.process_time(), time.perf_counter()
    sim = make_sim(world, cfg)
    sim.reset(episode.start)
    geometry = agent_map_geometry(episode.start, cfg.map_size_m, world.gt.geometry)
    agent.reset(episode.target, geometry, seed=_episode_seed(episode))
    render_s, collided, called_stop = 0.0, None, False
    traj = [[round(sim.pose.x, 3), round(sim.pose.y, 3)]]
    waypoints, last_wp = [], None
    for step in range(cfg.max_steps):
        t0 = time.perf_counter()
        obs = observe(sim, world, cfg.mode, collided)
        render_s += time.perf_counter() - t0
        action = agent.step(obs)
        if agent.waypoint != last_wp and agent.waypoint is not None:
            src = agent.last_proposal.source if agent.last_proposal else ''
            waypoints.append([step, int(agent.waypoint[0]), int(agent.waypoint[1]), src])
            last_wp = agent.waypoint
        if on_step is not None:
            on_step(step, obs, action, agent)
        result = sim.step(action)
        if action == 'stop':
            called_stop = True
            break
        collided = result.collided
        if cfg.record_trajectory:
            traj.append([round(result.pose.x, 3), round(result.pose.y, 3)])
    state = sim.state
    check = judge_stop(world.distances, world.observable, world.gt.heights_m, episode.target,
                       state.pose, called_stop,
                       SuccessConfig(cfg.success_distance_m, cfg.require_visible))
    shortest = episode.geodesic_m
    spl = spl_term(check.success, shortest, state.path_length_m)
    timings = dict(agent.stats.timings)
    timings['render' if cfg.mode != 'gt2d' else 'visibility'] = render_s
    if maps_path is not None:
        _save_maps(maps_path, agent, traj)
    eu = episode.euclidean_m
    return EpisodeRecord(
        episode_id=episode.episode_id, seed=episode.seed, target=episode.target,
        policy=policy_name, mode=cfg.mode, success=check.success, called_stop=called_stop,
        spl=float(spl), geodesic_m=float(shortest), path_length_m=float(state.path_length_m),
        dts_m=float(check.distance_m), steps=int(state.steps), collisions=int(state.collisions),
        imaginations=agent.stats.imaginations, timings_s=timings,
        trajectory=traj if cfg.record_trajectory else [], waypoints=waypoints,
        scene=world.spec, first_seen_step=agent.stats.first_seen_step,
        visible_at_stop=check.visible, euclidean_m=float(eu) if math.isfinite(eu) else None,
        visible_after_turn=episode.visible_after_turn,
        map_origin_xy_m=[float(v) for v in geometry.origin_xy_m],
        inspections=agent.stats.inspections,
        cpu_s=round(time.process_time() - cpu0, 3), wall_s=round(time.perf_counter() - wall0, 3))


def _episode_seed(episode: Episode) -> int:
    # crc32, not hash(): str hashes differ between processes (PYTHONHASHSEED).
    if episode.seed < 0:
        return zlib.crc32(episode.episode_id.encode('utf-8')) % (2 ** 31)
    return int(episode.seed)


def _save_maps(path: Path, agent: ObjectNavAgent, traj) -> None:
    sem = agent.semantic
    prop = agent.last_proposal
    arrays = {'partial': (sem.data > 0.5).astype(np.uint8), 'trajectory': np.asarray(traj),
              'origin_xy_m': np.asarray(sem.geometry.origin_xy_m),
              'full_origin_xy_m': np.asarray(agent.full_geometry.origin_xy_m)}
    if prop is not None and prop.target_prob is not None:
        arrays['target_prob'] = prop.target_prob.astype(np.float16)
    if prop is not None and prop.imagined is not None and \
            prop.imagined.data.shape == sem.data.shape:
        arrays['imagined'] = (prop.imagined.data > 0.5).astype(np.uint8)
    atomic_save_with(path, lambda p: np.savez_compressed(p, **arrays), suffix='.npz')


# ------------------------------------------------------------------ parallel runs
_WORKER: Dict[str, object] = {}


def _init_worker(cfg: EvalConfig, agent_cfg: ObjectNavConfig, checkpoints: Dict[str, str],
                 threads: int = 1) -> None:
    os.environ.setdefault('OMP_NUM_THREADS', str(threads))
    from goal_core.threads import limit_threads
    limit_threads(threads)   # torch, and numpy's OpenBLAS, whose idle threads spin otherwise
    _WORKER.clear()
    _WORKER.update(cfg=cfg, agent_cfg=agent_cfg, checkpoints=checkpoints, imaginers={},
                   world=None, mapper=None)


def _worker_world(spec: str) -> EpisodeWorld:
    world = _WORKER.get('world')
    if world is None or world.spec != spec:
        world = load_world(spec)
        _WORKER['world'] = world
    return world


def _worker_agent(policy: str, world: EpisodeWorld) -> ObjectNavAgent:
    cfg: EvalConfig = _WORKER['cfg']
    agent_cfg: ObjectNavConfig = _WORKER['agent_cfg']
    imaginers = _WORKER['imaginers']
    imaginer = None
    if policy in POLICY_MODELS:
        if policy not in imaginers:
            from goal_core.agent.factory import load_imaginer
            imaginers[policy] = load_imaginer(policy, _WORKER['checkpoints'].get(policy))
        imaginer = imaginers[policy]
    pol = build_policy(policy, world.observable, agent_cfg, imaginer=imaginer)
    if _WORKER.get('mapper') is None:
        _WORKER['mapper'] = build_mapper(cfg.mode, camera_for(cfg).intrinsics,
                                         world.gt.semantic.categories)
    return build_agent(pol, _WORKER['mapper'], agent_cfg)


def _run_job(args) -> EpisodeRecord:
    job, out_dir = args
    out_dir = job.out_dir or out_dir
    cfg: EvalConfig = _WORKER['cfg']
    try:
        world = _worker_world(job.spec)
        agent = _worker_agent(job.policy, world)
        maps = Path(out_dir) / 'maps' / f'{job.episode.episode_id}.npz' if job.save_maps else None
        rec = run_episode(world, job.episode, agent, cfg, job.policy, maps_path=maps)
        rec.episode_key = episode_key(job.spec, job.episode)
        rec.config_key = config_key(cfg, _WORKER['agent_cfg'], job.policy)
        return rec
    except Exception as exc:  # keep the run going; the record says what broke
        logger.error('episode %s (%s) failed: %s', job.episode.episode_id, job.policy,
                     traceback.format_exc())
        e = job.episode
        return EpisodeRecord(e.episode_id, e.seed, e.target, job.policy, cfg.mode, False, False,
                             0.0, e.geodesic_m, 0.0, math.inf, 0, scene=job.spec,
                             error=f'{type(exc).__name__}: {exc}')


def episode_key(spec: str, episode: Episode) -> str:
    """A short fingerprint of (scene spec, episode): a record made for another episode
    under the same id (the world or the rules changed) is not reused."""
    doc = json.dumps({'spec': str(spec), 'episode': episode.to_dict()}, sort_keys=True)
    return f'{zlib.crc32(doc.encode()):08x}'


#: The learned mode's detection rule does not change a gt or gt2d episode, so the key of those
#: modes holds this fixed value (the rule in force when the key was made, session 6-9) instead
#: of ``LEARNED_DETECTION``: re-tuning the learned rule reruns learned-mode records only.
_GT_KEY_LEARNED_DETECTION = {'max_object_height_m': 0.85, 'min_confidence': 0.7,
                             'min_object_height_m': 0.0, 'min_points_per_cell': 5,
                             'min_sightings': 3, 'voxel_m': 0.05, 'window_frames': 3}

#: Agent settings added after records existed, with the value that reproduces the older
#: behaviour exactly: at that value a setting is left out of the key, so the records made
#: before it existed stay valid; any other value reruns them.
_KEY_NEUTRAL = {'exploration': {'pocket_max_m2': 0.0},
                'policy': {'waypoint_smoothing_m': None, 'frontier_prob_weight': 30.0,
                           'frontier_prob_reach_m': 2.0}}

#: Policy settings only the argmax-of-imagination policies read (``factory.ARGMAX_POLICIES``):
#: for any other policy they count as neutral, so a change of them reruns those policies'
#: records and no others.
_ARGMAX_ONLY = {'policy': {'waypoint_smoothing_m'}}

#: Policy settings only the named policies read: for any other policy they count as neutral.
_POLICY_ONLY = {'policy': {'frontier_prob_weight': {'goal_frontier'},
                           'frontier_prob_reach_m': {'goal_frontier'}}}


#: Detection-rule settings added after records existed, at the value that reproduces the
#: older rule exactly (left out of the key there).
_DETECTION_NEUTRAL = {'tentative_confidence': 0.0}


def _without_neutral(rule: dict) -> dict:
    """``rule`` (a DetectionConfig as a dict) without its settings at ``_DETECTION_NEUTRAL``."""
    return {k: v for k, v in rule.items()
            if not (k in _DETECTION_NEUTRAL and v == _DETECTION_NEUTRAL[k])}


def _incremental_key() -> dict:
    """The learned mode's incremental-segmentation settings (``IncrementalConfig()``) that
    differ from the ones every learned record before session 18 was made with; empty then."""
    from goal_core.perception.incremental import IncrementalConfig
    return IncrementalConfig().changed_settings()


def _segmentation_digest() -> str:
    """SHA-256 prefix of the shipped segmentation weights learned mode loads ('' if none)."""
    import hashlib
    from goal_core.perception.segmenter import DEFAULT_CHECKPOINT
    from goal_core.assets import find_asset
    try:
        return hashlib.sha256(find_asset(DEFAULT_CHECKPOINT).read_bytes()).hexdigest()[:12]
    except OSError:
        return ''


def config_key(cfg: EvalConfig, agent_cfg: ObjectNavConfig,
               policy: Optional[str] = None) -> str:
    """A short fingerprint of the evaluation and agent settings (every field, policy
    parameters, the mappers' detection rules and ``AGENT_REVISION`` included): a record
    made under other settings (say a retuned frontier utility) or by an older agent is run
    again instead of being tabulated beside new ones. The learned detection rule counts in
    learned mode only (``_GT_KEY_LEARNED_DETECTION``), and so does the segmentation model
    (its file's digest). With ``policy`` named, settings that policy never reads
    (``_ARGMAX_ONLY``, the imaginer's default smoothing) are left out."""
    from goal_core.agent.factory import ARGMAX_POLICIES, POLICY_MODELS
    from goal_core.agent.config import AGENT_REVISION
    from goal_core.agent.detection import LEARNED_DETECTION, DetectionConfig
    learned = (_without_neutral(asdict(LEARNED_DETECTION)) if cfg.mode == 'learned'
               else _GT_KEY_LEARNED_DETECTION)
    from goal_core.imagination.config import ImaginationConfig
    argmax = policy is None or policy in ARGMAX_POLICIES
    agent = asdict(agent_cfg)
    if cfg.mode != 'learned':
        del agent['inspect_steps']          # only learned mode has tentative targets
    for part, settings in _KEY_NEUTRAL.items():
        for name, neutral in settings.items():
            unused = not argmax and name in _ARGMAX_ONLY.get(part, set())
            readers = _POLICY_ONLY.get(part, {}).get(name)
            unused = unused or (policy is not None and readers is not None
                                and policy not in readers)
            if unused or agent[part].get(name) == neutral:
                del agent[part][name]
    doc = {'eval': asdict(cfg), 'agent': agent, 'agent_revision': AGENT_REVISION,
           'detection': _without_neutral(asdict(DetectionConfig())),   # the mappers' rules
           'learned_detection': learned}
    # A learned imaginer's own waypoint smoothing is what its argmax policy uses when the
    # agent config names none: a new default there reruns those records (0 is neutral; the
    # oracle's and the prior's imaginers have no such setting; a sigma in the agent config
    # overrides it).
    smoothing = ImaginationConfig().waypoint_smoothing_m
    if (smoothing and agent_cfg.policy.waypoint_smoothing_m is None
            and (policy is None or (argmax and policy in POLICY_MODELS))):
        doc['imagination_waypoint_smoothing_m'] = smoothing
    if cfg.mode == 'learned':          # a retrained segmentation model reruns the records
        doc['segmentation'] = _segmentation_digest()
        incremental = _incremental_key()
        if incremental:                 # the incremental passes' settings, where not neutral
            doc['incremental_segmentation'] = incremental
    doc = json.dumps(doc, sort_keys=True, default=str)
    return f'{zlib.crc32(doc.encode()):08x}'


def record_matches(doc: dict, job: EpisodeJob, config: Optional[str] = None) -> bool:
    """Whether a saved record (dict) belongs to ``job``'s episode and, when ``config`` is
    given, was made under those settings (records written before a key existed are
    trusted for that key)."""
    key = doc.get('episode_key')
    if key is not None and key != episode_key(job.spec, job.episode):
        return False
    made = doc.get('config_key')
    return config is None or made is None or made == config


def pending_jobs(jobs: Iterable[EpisodeJob], out_dir,
                 config: Union[None, str, Callable[[str], str]] = None) -> List[EpisodeJob]:
    """Jobs without a finished record on disk (a crashed episode's record, or one made for
    another episode under the same id, is run again). ``config``: the settings key every
    record must carry, or a function of the policy name giving it."""
    todo = []
    for j in jobs:
        key = config(j.policy) if callable(config) else config
        path = record_path(j.out_dir or out_dir, j.episode.episode_id)
        if not path.exists():
            todo.append(j)
            continue
        doc = json.loads(path.read_text())
        if doc.get('error') or not record_matches(doc, j, key):
            todo.append(j)
    return todo


def run_episodes(jobs: List[EpisodeJob], out_dir, cfg: EvalConfig = EvalConfig(),
                 agent_cfg: ObjectNavConfig = ObjectNavConfig(), workers: int = 1,
                 checkpoints: Optional[Dict[str, str]] = None,
                 on_record: Optional[Callable[[EpisodeRecord], None]] = None,
                 deadline: Optional[float] = None) -> List[EpisodeRecord]:
    """Run the jobs that have no record in ``out_dir`` yet; save each record as it finishes.

    ``workers`` > 1 runs episodes in that many processes (one thread each). Returns the
    records produced by this call (load all with ``records.load_records``). Past
    ``deadline`` (a ``time.time()`` value) no new episode starts; running ones are dropped
    (they rerun next time).
    """
    todo = pending_jobs(jobs, out_dir, lambda policy: config_key(cfg, agent_cfg, policy))
    init = (cfg, agent_cfg, dict(checkpoints or {}))
    done: List[EpisodeRecord] = []
    tasks = [(j, str(out_dir)) for j in todo]

    folders = {j.episode.episode_id + j.policy: j.out_dir or out_dir for j in todo}

    def finish(rec: EpisodeRecord) -> None:
        save_record(folders.get(rec.episode_id + rec.policy, out_dir), rec)
        done.append(rec)
        if on_record is not None:
            on_record(rec)

    if workers <= 1 or len(todo) <= 1:
        _init_worker(*init, threads=max(1, workers))
        for t in tasks:
            if deadline is not None and time.time() > deadline:
                break
            finish(_run_job(t))
        return done
    ctx = mp.get_context('spawn')
    with ctx.Pool(workers, initializer=_init_worker, initargs=init) as pool:
        for rec in pool.imap_unordered(_run_job, tasks):
            finish(rec)
            if deadline is not None and time.time() > deadline:
                logger.warning('time budget spent: stopping (%d episodes done)', len(done))
                pool.terminate()
                break
    return done
