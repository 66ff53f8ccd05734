"""Per-episode evaluation records (one JSON object per episode)."""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Dict, List, Optional

from goal_core.atomic import atomic_write_json


@dataclass
class EpisodeRecord:
    """What happened in one episode.

    Attributes:
        episode_id / seed / target / policy / mode: identity of the run.
        success: ``stop`` was called inside the target's success region.
        called_stop: the agent called ``stop`` (before ``max_steps``).
        spl: success x l* / max(l, l*).
        geodesic_m: l*, the shortest start-to-success-region distance.
        path_length_m: l, the distance actually travelled.
        dts_m: distance (geodesic, metres) to the success region at the end.
        steps: actions taken.
        collisions: steps the simulator reported as blocked.
        imaginations: imagination calls.
        timings_s: seconds per stage (render, mapping, segmentation, imagination, planning).
        trajectory: [[x, y], ...] metres, one per step (start first).
        waypoints: [[step, row, col, source], ...] long-term goals as chosen, as cells of
            the agent's map (whose lower-left corner is ``map_origin_xy_m``).
        scene: the scene spec (a seed or a scene file).
        error: a message if the episode crashed (then success is False).
        first_seen_step: step at which the target first entered the agent's map (None:
            never).
        visible_at_stop: the target was in view from the final pose.
        euclidean_m / visible_after_turn: copied from the episode (subsets, ratio table).
        episode_key: fingerprint of the scene spec and episode (``runner.episode_key``).
        config_key: fingerprint of the evaluation and agent settings the episode ran under
            (``runner.config_key``); None in records written before it existed.
        map_origin_xy_m: [x, y] metres, world position of the agent map's cell (0, 0)
            corner; None in records written before it existed.
        cpu_s / wall_s: process CPU seconds and wall seconds of the whole episode loop
            (CPU time is the load-independent speed figure on a shared machine).
        inspections: tentative targets the agent went to look at and then forgot (learned
            mode, ``ObjectNavConfig.inspect_steps``); None in records written before.
    """

    episode_id: str
    seed: int
    target: str
    policy: str
    mode: str
    success: bool
    called_stop: bool
    spl: float
    geodesic_m: float
    path_length_m: float
    dts_m: float
    steps: int
    collisions: int = 0
    imaginations: int = 0
    timings_s: Dict[str, float] = field(default_factory=dict)
    trajectory: List[List[float]] = field(default_factory=list)
    waypoints: List[list] = field(default_factory=list)
    scene: str = ''
    error: Optional[str] = None
    first_seen_step: Optional[int] = None
    visible_at_stop: Optional[bool] = None
    euclidean_m: Optional[float] = None
    visible_after_turn: Optional[bool] = None
    cpu_s: Optional[float] = None
    wall_s: Optional[float] = None
    episode_key: Optional[str] = None
    config_key: Optional[str] = None
    map_origin_xy_m: Optional[List[float]] = None
    inspections: Optional[int] = None

    def to_dict(self) -> dict:
        d = asdict(self)
        for k in ('dts_m', 'geodesic_m'):
            if not math.isfinite(d[k]):
                d[k] = None
        return d

    @classmethod
    def from_dict(cls, d: dict) -> 'EpisodeRecord':
        names = {f.name for f in fields(cls)}
        d = {k: v for k, v in d.items() if k in names}
        for k in ('dts_m', 'geodesic_m'):
            if d.get(k) is None:
                d[k] = math.inf
        return cls(**d)


def record_path(out_dir, episode_id: str) -> Path:
    safe = ''.join(ch if ch.isalnum() or ch in '-_.' else '_' for ch in episode_id)
    return Path(out_dir) / 'episodes' / f'{safe}.json'


def save_record(out_dir, record: EpisodeRecord) -> Path:
    """Write one record atomically (a kill never leaves half a file)."""
    path = record_path(out_dir, record.episode_id)
    atomic_write_json(path, record.to_dict(), indent=None)
    return path


def load_records(out_dir) -> List[EpisodeRecord]:
    """Every finished record under ``out_dir/episodes`` (sorted by episode id)."""
    folder = Path(out_dir) / 'episodes'
    if not folder.is_dir():
        return []
    out = []
    for p in sorted(folder.glob('*.json')):
        out.append(EpisodeRecord.from_dict(json.loads(p.read_text())))
    return out
