"""Rerun (rerun-sdk 0.41) recording of one episode: camera, agent map, imagination, path.

``rerun`` is imported lazily, only when a recording is asked for. Open the file with
``rerun out.rrd``.
"""

from __future__ import annotations

import numpy as np

from goal_core.eval.figures import map_image


class RerunRecorder:
    """``on_step`` callback for ``run_episode`` that streams everything to an .rrd file."""

    def __init__(self, path, truth, target: str, app_id: str = 'goal_eval'):
        import rerun as rr
        self.rr = rr
        self.rec = rr.RecordingStream(app_id)
        self.rec.save(str(path))
        self.truth = truth
        self.channel = truth.categories.channel(target)
        self._traj = []
        self._last_prop = None
        self.rec.log('map/true', rr.Image(_flip(map_image(truth.data, self.channel))),
                     static=True)

    def __call__(self, step: int, obs, action: str, agent) -> None:
        rr, rec = self.rr, self.rec
        rec.set_time('step', sequence=step)
        if obs.rgb is not None:
            rec.log('camera/rgb', rr.Image(obs.rgb))
        if obs.depth_m is not None:
            rec.log('camera/depth', rr.DepthImage(obs.depth_m, meter=1.0))
        if obs.labels is not None:
            rec.log('camera/labels', rr.SegmentationImage(np.maximum(obs.labels, 0)))
        if agent.semantic is not None:
            rec.log('map/agent', rr.Image(_flip(map_image(agent.semantic.data, self.channel))))
        geo = agent.geometry
        r, c = geo.world_to_cell(obs.pose.x, obs.pose.y)
        self._traj.append((float(c), float(geo.height - 1 - r)))
        for view in ('map/agent', 'map/true'):
            rec.log(f'{view}/trajectory', rr.LineStrips2D([self._traj], colors=[(30, 120, 255)]))
            rec.log(f'{view}/agent', rr.Points2D([self._traj[-1]], radii=3.0,
                                                 colors=[(0, 160, 0)]))
            if agent.waypoint is not None:
                wr, wc = agent.waypoint
                rec.log(f'{view}/waypoint', rr.Points2D([(wc, geo.height - 1 - wr)], radii=3.0,
                                                        colors=[(255, 140, 0)]))
        prop = agent.last_proposal
        if prop is not None and prop is not self._last_prop and prop.target_prob is not None:
            rec.log('imagination/target_prob', rr.Image(np.flipud(prop.target_prob)))
            if prop.imagined is not None:
                rec.log('imagination/map', rr.Image(_flip(map_image(prop.imagined.data,
                                                                    self.channel))))
        self._last_prop = prop
        rec.log('agent/action', rr.TextLog(f'{action} (waypoint from '
                                           f'{prop.source if prop else "-"})'))

    def close(self) -> None:
        self.rec.flush()


def _flip(img: np.ndarray) -> np.ndarray:
    """Map convention (row 0 = lowest y) -> image convention, as uint8."""
    return (np.flipud(img) * 255).astype(np.uint8)
