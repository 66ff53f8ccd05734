"""segmentation_node: ``goal/cloud`` (+ ``goal/cloud/updates``) -> ``goal/map``,
``goal/semantic_map/objects``, ``goal/labeled_cloud``, ``goal/semantic_map``,
``goal/semantic_map/image``.

Keeps the voxel cloud (whole clouds replace it, per-frame updates merge into it, each voxel
counting the frames it was sighted in: ``CloudStore``), labels it (the cloud's own labels, or
the network run incrementally: only windows around voxels never labelled before, so a run
costs what the new part of the cloud costs; its labels are kept per row of the store, so
the cloud is held once: ``RowSegmenter``), projects it top-down
(``project_to_map``), keeps only the object cells that pass the detection rule of
``goal eval --mode learned`` (``detection``: confidence, height band, voxels per cell,
sightings) and publishes, all with the cloud's stamp and in the cloud's frame. The map and
the rule are kept up to date from the rows that changed since the previous map (the rows
the store's messages wrote and those a pass relabelled: ``LiveProjection``,
``LiveDetections``), so a map costs what changed, not what the cloud holds:

* ``map`` (OccupancyGrid free/obstacle/unknown, latched) and ``semantic_map/objects``
  (PointCloud2, one point per object cell and category: ``convert.objects``, latched):
  together the whole semantic map, what planner_node and imagination_node read;
* only while something subscribes to them (viewers, recorders): ``labeled_cloud``
  (PointCloud2 + ``label`` UINT32), ``semantic_map`` (the same map as one dense Image
  ``8UC<C>``, or ``32FC<C>`` with ``semantic_encoding``, OccupancyGrid row order, latched)
  and ``semantic_map/image`` (rgb8, north up).

The objects go out before the grid of the same stamp. With ``segment_async`` (the default)
the network's passes run on one long-lived worker thread (``goal_ros.worker.IdleWorker``)
while maps go on being built from the labels so far.
"""

from __future__ import annotations

import contextlib
import sys
import time
from collections import deque
from typing import Optional

import numpy as np
from nav_msgs.msg import OccupancyGrid
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.node import Node
from sensor_msgs.msg import Image, PointCloud2

from goal_core.categories import get_category_set
from goal_core.maps import channel_names
from goal_core.timesync import StampWatch
from goal_ros import convert as cv
from goal_ros import core
from goal_ros.cloud_store import CloudStore, RowLabels
from goal_ros.config import SegmentationNodeConfig
from goal_ros.nodes.common import (CAMERA_PUB_QOS, LATCHED_QOS, AdaptiveSubscription,
                                   Every, InputErrors, guarded, spin_node, steady_timer)
from goal_ros.params import ConfigParameters
from goal_ros.viz import semantic_map_picture
from goal_ros.worker import IdleWorker

RANGES = {'segment_every': (1, 1000), 'map_margin_m': (0.0, 100.0),
          'publish_gap_ratio': (0.0, 100.0),
          'min_map_size_m': (0.5, 500.0), 'max_map_size_m': (1.0, 2000.0)}
RUNTIME = ('segment_every', 'map_margin_m', 'publish_gap_ratio')


class SegmentationNode(Node):
    def __init__(self, **kwargs):
        super().__init__('segmentation_node', **kwargs)
        self.input_errors = InputErrors(self.get_logger())
        self.params = ConfigParameters(self, SegmentationNodeConfig(), RANGES, RUNTIME)
        cfg = self.params.config
        self.categories = get_category_set(cfg.category_set)
        self.declare_parameter('channel_names', list(channel_names(self.categories)),
                               _read_only('semantic_map channel order (derived from '
                                          'category_set)'))
        if cfg.semantic_encoding not in cv.SEMANTIC_KINDS:
            raise SystemExit(f'semantic_encoding must be one of {cv.SEMANTIC_KINDS}, '
                             f'got {cfg.semantic_encoding!r}')
        if cfg.detection.tentative_confidence:
            raise SystemExit('detection.tentative_confidence must stay 0 here: tentative '
                             'targets are an in-process agent experiment (goal eval --mode '
                             'learned); the nodes publish and plan on detected cells only')
        if cfg.label_source not in ('model', 'cloud', 'auto'):
            raise SystemExit(f'label_source must be model, cloud or auto, '
                             f'got {cfg.label_source!r}')
        self.segmenter, self.use_cloud_labels = None, cfg.label_source == 'cloud'
        if cfg.label_source != 'cloud':
            loaded = core.load_segmenter(cfg.model_path)
            self.segmenter = loaded.component
            if loaded.fallback and cfg.label_source == 'auto':
                self.segmenter, self.use_cloud_labels = None, True
                self.get_logger().warning(loaded.description.split(';')[0] + '; using the '
                                          "labels carried by the cloud's label field instead "
                                          '(simulator ground truth), geometry only without them')
            else:
                (self.get_logger().warning if loaded.fallback else self.get_logger().info)(
                    loaded.description)
        if cfg.torch_threads > 0 and self.segmenter is not None and not self.use_cloud_labels:
            from goal_core.threads import limit_threads
            limit_threads(cfg.torch_threads)
        self.incremental = None
        self.geometry = None
        self.clouds = 0
        self.segmentations = 0
        self.segmented_voxels = 0
        self.seg_seconds = 0.0
        self.worker = IdleWorker('segmentation', lambda exc: self.get_logger().error(
            f'segmentation failed: {type(exc).__name__}: {exc}'))
        self.last_stamp = -1          # stamp of the newest map published
        self.last_seen = {}           # topic -> stamp of the last cloud applied
        self.watch = StampWatch()
        self.recent_updates = deque(maxlen=64)
        self.last_outputs = {}          # output name -> the message last published
        self.outliers = 0
        self.duplicates = 0
        self.clouds_since_pass = cfg.segment_every      # the first cloud gets a pass
        self.pending_header = None    # header of the newest merged cloud not yet published
        self.next_publish_t = 0.0     # monotonic time before which no map is built
        self.deferred = 0             # clouds merged without a map of their own
        self.maps = 0                 # maps built ...
        self.maps_from_changes = 0    # ... of them from the changed rows only
        self.map_seconds = 0.0        # wall time building them
        group = MutuallyExclusiveCallbackGroup()
        # reliable: rviz2's and Foxglove's default subscriptions match it
        self.pub_cloud = self.create_publisher(PointCloud2, 'goal/labeled_cloud', CAMERA_PUB_QOS)
        self.pub_sem = self.create_publisher(Image, 'goal/semantic_map', LATCHED_QOS)
        self.pub_objects = self.create_publisher(PointCloud2, 'goal/semantic_map/objects',
                                                 LATCHED_QOS)
        self.pub_map = self.create_publisher(OccupancyGrid, 'goal/map', LATCHED_QOS)
        self.pub_pic = self.create_publisher(Image, 'goal/semantic_map/image', LATCHED_QOS)
        self.store = CloudStore(0.05)
        self.row_labels = RowLabels()
        self.log_map = Every(10.0)
        self.live = self._live_projection(cfg)
        self.detections = core.live_detections(self.categories, cfg.detection)
        self.synced_version = None    # store version the live map and detections are at
        self.reset()
        self.cloud_subs = [
            # only the newest whole cloud counts (WHOLE_CLOUD_QOS): one is kept
            AdaptiveSubscription(self, PointCloud2, 'goal/cloud', self.on_cloud,
                                 cfg.input_qos, callback_group=group, depth=1),
            AdaptiveSubscription(self, PointCloud2, 'goal/cloud/updates', self.on_update,
                                 cfg.input_qos, callback_group=group)]
        # the map held back by publish_gap_ratio goes out when its gap has passed
        steady_timer(self, 0.02, self._publish_pending, callback_group=group)

    def reset(self) -> None:
        # A new segmenter state: a worker still running on the old one fuses into that.
        if self.segmenter is not None:
            self.incremental = core.row_segmenter(self.segmenter,
                                                  self.params.config.incremental)
        self.geometry = None
        self.last_outputs = {}
        self.last_stamp = -1
        self.last_seen = {}
        self.recent_updates.clear()
        self.store.clear()
        self.live.reset()
        self.detections.reset()
        self.synced_version = None
        self.pending_header = None
        self.next_publish_t = 0.0

    @guarded('goal/cloud')
    def on_cloud(self, msg: PointCloud2) -> None:
        """A whole cloud: it replaces what the store holds."""
        self._cloud(msg, full=True)

    @guarded('goal/cloud/updates')
    def on_update(self, msg: PointCloud2) -> None:
        """The new/changed voxels of one frame: merged into the store."""
        self._cloud(msg, full=False)

    def _cloud(self, msg: PointCloud2, full: bool) -> None:
        cfg = self.params.config
        if not msg.header.frame_id:
            raise cv.FrameError('cloud: empty header.frame_id')
        if cfg.fixed_frame:
            cv.check_frame(msg.header.frame_id, (cfg.fixed_frame,), 'cloud')
        stamp = cv.stamp_to_ns(msg.header.stamp)
        topic = 'goal/cloud' if full else 'goal/cloud/updates'
        if stamp == self.last_seen.get(topic):
            self.duplicates += 1            # a copy of a cloud already applied
            return
        part = cv.cloud_to_arrays(msg)                      # a bad cloud never resets
        # Each topic's own stamps decide a reset: the whole cloud and the updates travel on
        # two topics, so a whole cloud may arrive after the update of the next frame.
        if self.watch.jumped_back(topic, stamp):
            self.get_logger().info(f'{topic} stamps jumped back: new episode or bag loop; map '
                                   'reset')
            self.reset()
        self.last_seen[topic] = stamp
        inc = self.incremental
        # A pass on the worker reads the store's rows under the segmenter's lock.
        with inc.lock if inc is not None else contextlib.nullcontext():
            if full:
                changes = [self.store.replace(part.points, part.colors, part.labels, stamp)]
                later = [(t, u) for t, u in self.recent_updates if t > stamp]
                for t, u in later:          # updates that overtook this cloud still count
                    changes.append(self.store.update(u.points, u.colors, u.labels, t))
                self.recent_updates.clear()
                self.recent_updates.extend(later)
            else:
                changes = [self.store.update(part.points, part.colors, part.labels, stamp)]
                self.recent_updates.append((stamp, part))
            if inc is not None:             # the network only ever sees the new rows
                for ch in changes:
                    if ch.rebuilt_from is not None:
                        inc.remap(ch.rebuilt_from)      # labels follow their voxels
                    inc.observe(ch.n_rows)
        self.clouds += 1
        self.clouds_since_pass += 1
        if stamp <= self.last_stamp:
            return                          # nothing newer than the map already published
        self.last_stamp = stamp
        if self.pending_header is not None:
            self.deferred += 1              # the held-back map will show this cloud too
        self.pending_header = msg.header
        if time.monotonic() >= self.next_publish_t:
            self._publish_pending()

    @guarded('segmentation map')
    def _publish_pending(self) -> None:
        """Build and publish the map of everything merged so far, stamped with the newest
        cloud, unless the gap after the previous map has not passed yet."""
        if self.pending_header is None or time.monotonic() < self.next_publish_t:
            return
        header, self.pending_header = self.pending_header, None
        t0 = time.monotonic()
        self._build_and_publish(header)
        spent = time.monotonic() - t0
        self.maps += 1
        self.map_seconds += spent
        self.next_publish_t = time.monotonic() + self.params.config.publish_gap_ratio * spent

    def _build_and_publish(self, header) -> None:
        cfg = self.params.config
        version, self.synced_version = self.synced_version, None     # None until synced
        snap = self.store.view()            # views: the store does not change in this callback
        store_version = self.store.version
        extent = self.store.xy_extent()     # O(1): the store keeps it per message
        keep = self._inside_cap(snap.points, extent)
        if keep is None:                    # the usual case: every point is inside the cap
            cloud = cv.CloudArrays(snap.points, snap.colors, snap.labels)
            sightings = snap.sightings
        else:
            cloud = cv.CloudArrays(snap.points[keep], snap.colors[keep],
                                   None if snap.labels is None else snap.labels[keep])
            sightings = snap.sightings[keep]
            extent = core.xy_extent(cloud.points)
        if len(cloud.points) == 0:
            self.get_logger().info('empty cloud: publishing an unknown map',
                                   throttle_duration_sec=10.0)
        label_rows = np.zeros(0, np.int64)  # rows whose labels changed besides the store's
        if self.use_cloud_labels and cloud.labels is not None:
            labels, conf = cloud.labels, np.ones(len(cloud.labels), np.float32)
        elif self.use_cloud_labels and self.segmenter is None:
            labels, conf = np.full(len(cloud.points), -1), np.zeros(len(cloud.points))
        else:
            if self.clouds_since_pass >= cfg.segment_every and len(cloud.points):
                self.clouds_since_pass = 0
                if cfg.segment_async:
                    self._segment_in_background()
                else:
                    self._segment(self.incremental)
            # only the rows added since the last map, unless the labels moved (a pass)
            labels, conf = self.row_labels.get(self.incremental, len(snap.points))
            label_rows = self.row_labels.changed_rows
            if keep is not None:
                labels, conf = labels[keep], conf[keep]
        self.geometry = core.geometry_for_extent(extent, self.geometry, cfg.map_margin_m,
                                                 cfg.min_map_size_m)
        if self.live.cfg != cfg.projection:         # a new projection parameter
            self.live = self._live_projection(cfg)
        # Only the rows that may have changed since the last map are looked at: those the
        # store's messages wrote and those the segmenter relabelled (every row after a
        # reset, a rebuild, a map left unfinished or with far points left out).
        rows = None
        if keep is None and version is not None and label_rows is not None:
            written = self.store.rows_written_since(version)
            if written is not None:
                rows = np.concatenate([written, label_rows])
        # The map of the whole cloud, updated where rows changed. It stays as projected: the
        # detection rule only selects its object cells (a cell dropped now may be confirmed
        # by later sightings); a copy with the rule applied is made for viewers only.
        self.maps_from_changes += rows is not None
        self.live.update(cloud.points, labels, conf, self.geometry, rows=rows)
        found = self.detections.sync(cloud.points, labels, conf, sightings, self.geometry,
                                     rows=rows)
        if keep is None:
            self.synced_version = store_version
        self._publish(header, cloud, labels, found)

    def _live_projection(self, cfg):
        # No dense (C, H, W) map: the node reads the detected object cells only; viewers
        # get one built on demand (``semantic_map``).
        return core.live_projection(cfg.projection, self.categories, cv.OCCUPANCY_CODES,
                                    dense_categories=False)

    def _inside_cap(self, pts, extent) -> Optional[np.ndarray]:
        """(N,) bool: points inside a ``max_map_size_m`` window around the cloud's median;
        ``None`` when that is every point (``extent``: the store's xy extent)."""
        cap = self.params.config.max_map_size_m
        if extent is None or (extent[1] - extent[0]).max() <= cap:
            return None
        lo, hi = extent
        centre = np.median(pts[:, :2], axis=0)
        keep = (np.abs(pts[:, :2] - centre) <= cap / 2).all(axis=1)
        self.outliers += int((~keep).sum())
        self.get_logger().warning(
            f'cloud spans {(hi - lo).max():.0f} m > max_map_size_m {cap:.0f}: '
            f'{int((~keep).sum())} far points left out of the map', throttle_duration_sec=10.0)
        return keep

    def _segment(self, incremental) -> None:
        """Up to ``max_passes`` incremental passes (each within the voxel budget)."""
        for _ in range(self.params.config.max_passes):
            stats = incremental.run_pass(self._store_rows)
            if stats is None:
                return
            self.segmentations += 1
            self.segmented_voxels += stats.n_context
            self.seg_seconds += stats.elapsed_s
            if stats.n_dirty_left == 0:
                return

    def _store_rows(self):
        """(points (N, 3) float32, colours (N, 3) uint8) views of the store's rows."""
        return self.store.points, self.store.colors

    def _segment_in_background(self) -> None:
        """A pass on the worker thread, unless one is running (the next map asks again)."""
        incremental = self.incremental        # a reset swaps it; this run keeps the old
        self.worker.submit(lambda: self._segment(incremental))

    def _publish(self, header, cloud, labels, found) -> None:
        """The map is ``self.live`` (the projection, not to be edited); ``found``: the object
        cells the detection rule keeps (``VoxelDetections``)."""
        frame = header.frame_id
        live = self.live
        flat, values = core.confirmed_cells(live, found)
        # objects first: a reader pairing by stamp usually has them when the grid comes
        outs = {'objects': (self.pub_objects, cv.object_cells_to_cloud(
                    live.geometry, flat, values, frame, header.stamp)),
                'map': (self.pub_map, cv.array_to_grid(self.live.occupancy, live.geometry,
                                                       frame, header.stamp))}
        # The dense map, the whole labelled cloud and the picture are for viewers and
        # recorders: built only while someone listens (each is O(cells) or O(voxels)).
        smap = None
        if self.pub_sem.get_subscription_count() > 0 or \
                self.pub_pic.get_subscription_count() > 0:
            smap = core.confirm_objects(live.semantic_map(), found)
        if self.pub_sem.get_subscription_count() > 0:
            outs['semantic_map'] = (self.pub_sem, cv.semantic_map_to_image(
                smap, frame, header.stamp, self.params.config.semantic_encoding))
        if self.pub_cloud.get_subscription_count() > 0:
            colors = cloud.colors if cloud.colors is not None else \
                np.full((len(cloud.points), 3), 128, np.uint8)
            outs['labeled_cloud'] = (self.pub_cloud, cv.arrays_to_cloud(
                cloud.points, frame, header.stamp, colors=colors, labels=labels))
        if self.pub_pic.get_subscription_count() > 0:
            outs['picture'] = (self.pub_pic, cv.array_to_image(semantic_map_picture(smap),
                                                               'rgb8', frame, header.stamp))
        for pub, out in outs.values():
            pub.publish(out)
        self.last_outputs = {name: out for name, (_, out) in outs.items()}
        if self.log_map():
            geo = live.geometry
            self.get_logger().info(
                f'cloud {self.clouds}: {len(cloud.points)} points -> {geo.width}x{geo.height} '
                f'map, {int((values > 0.5).sum())} detected object cells')

    def close(self) -> None:
        self.worker.close()           # a torch thread alive at exit aborts the process
        size = f'{self.geometry.width}x{self.geometry.height}' if self.geometry else 'no'
        src = 'cloud labels' if self.use_cloud_labels else 'the segmentation network'
        self.get_logger().info(
            f'summary: {self.clouds} clouds -> {self.maps} maps ({self.deferred} merged into a '
            f'later map; {self.maps_from_changes} from the changed rows only; '
            f'{1000 * self.map_seconds / max(1, self.maps):.1f} ms each; {size} cells last), '
            f'{self.segmentations} '
            f'segmentation passes ({self.segmented_voxels} voxels, {self.seg_seconds:.0f} s), '
            f'labels from {src}, '
            f'{self.outliers} far points left out, {self.duplicates} duplicate clouds, '
            f'{self.input_errors.total()} bad messages')


def _read_only(description: str):
    from rcl_interfaces.msg import ParameterDescriptor
    return ParameterDescriptor(description=description, read_only=True)


def main(args=None):
    return spin_node(SegmentationNode, args, threads=2, events=True)


if __name__ == '__main__':
    sys.exit(main())
