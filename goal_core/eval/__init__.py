"""Closed-loop ObjectNav evaluation: episodes, SR / SPL / DTS, reports and recordings.

``runner.run_episodes(jobs, out_dir, EvalConfig(...), workers=N)`` runs episodes in
parallel and resumably; ``metrics`` holds the pure metric functions; ``report`` writes the
markdown table and figures; ``recording.RerunRecorder`` saves a rerun recording.
"""

from goal_core.eval.config import EvalConfig
from goal_core.eval.metrics import dts, spl, success_rate, summarize
from goal_core.eval.records import EpisodeRecord, load_records

__all__ = ['EvalConfig', 'dts', 'spl', 'success_rate', 'summarize', 'EpisodeRecord',
           'load_records']
