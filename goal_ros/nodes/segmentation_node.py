"""segmentation_node: ``goal/cloud`` (+ ``goal/cloud/updates``) -> ``goal/labeled_cloud``,
``goal/semantic_map``, ``goal/map``, ``goal/semantic_map/image``.

Keeps the voxel cloud (whole clouds replace it, per-frame updates merge into it), segments it (``Segmenter``), projects it top-down (``project_to_map``) and
publishes, all with the cloud's stamp: ``labeled_cloud`` (PointCloud2 + ``label`` UINT32),
``semantic_map`` (Image ``32FC<C>``, OccupancyGrid row order, latched), ``map``
(OccupancyGrid free/obstacle/unknown, latched; it is the geometry of ``semantic_map``) and
``semantic_map/image`` (rgb8, north up), in the cloud's frame. Segmentation runs in its own
callback group.
"""

from __future__ import annotations

import sys
import threading
import time
from collections import deque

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
from goal_ros.cloud_store import CloudStore
from goal_ros.config import SegmentationNodeConfig
from goal_ros.nodes.common import (CAMERA_PUB_QOS, LATCHED_QOS, AdaptiveSubscription,
                                   InputErrors, guarded, spin_node)
from goal_ros.params import ConfigParameters
from goal_ros.viz import semantic_map_picture

RANGES = {'segment_every': (1, 1000), 'map_margin_m': (0.0, 100.0),
          'min_map_size_m': (0.5, 500.0), 'max_map_size_m': (1.0, 2000.0)}
RUNTIME = ('segment_every', 'map_margin_m')


class LabelMemory:
    """Labels of the last segmentation, looked up by voxel for points in between.

    ``store`` swaps one tuple, so a lookup from another thread sees old or new, never a mix.
    """

    def __init__(self, voxel_m: float):
        self.voxel_m = voxel_m
        self._data = (np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0, np.float32))

    def _key(self, points: np.ndarray) -> np.ndarray:
        q = np.floor(np.asarray(points) / self.voxel_m).astype(np.int64) + (1 << 20)
        return (q[:, 0] << 42) | (q[:, 1] << 21) | q[:, 2]

    def store(self, points, labels, conf) -> None:
        keys = self._key(points)
        order = np.argsort(keys, kind='stable')
        self._data = (keys[order], np.asarray(labels, np.int64)[order],
                      np.asarray(conf, np.float32)[order])

    def lookup(self, points):
        keys_s, labels_s, conf_s = self._data
        keys = self._key(points)
        if not len(keys_s):
            return np.full(len(keys), -1, np.int64), np.zeros(len(keys), np.float32)
        idx = np.clip(np.searchsorted(keys_s, keys), 0, len(keys_s) - 1)
        hit = keys_s[idx] == keys
        return (np.where(hit, labels_s[idx], -1).astype(np.int64),
                np.where(hit, conf_s[idx], 0.0).astype(np.float32))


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
        if cfg.label_source not in ('model', 'cloud', 'auto'):
            raise SystemExit(f'label_source must be model, cloud or auto, '
                             f'got {cfg.label_source!r}')
        self.segmenter, self.use_cloud_labels = None, cfg.label_source == 'cloud'
        if cfg.label_source != 'cloud':
            loaded = core.load_segmenter(cfg.model_path)
            self.segmenter = loaded.component
            if loaded.fallback and cfg.label_source == 'auto':
                self.use_cloud_labels = True
                self.get_logger().warning(loaded.description.split(';')[0] + '; using the '
                                          "labels carried by the cloud's label field instead "
                                          '(simulator ground truth), geometry only without them')
            else:
                (self.get_logger().warning if loaded.fallback else self.get_logger().info)(
                    loaded.description)
        if cfg.torch_threads > 0 and self.segmenter is not None and not self.use_cloud_labels:
            import torch
            torch.set_num_threads(cfg.torch_threads)
        self.memory = LabelMemory(0.05)
        self.geometry = None
        self.clouds = 0
        self.segmentations = 0
        self.seg_seconds = 0.0
        self.worker = None
        self.generation = 0
        self.last_stamp = -1          # stamp of the newest map published
        self.last_seen = {}           # topic -> stamp of the last cloud applied
        self.watch = StampWatch()
        self.recent_updates = deque(maxlen=64)
        self.last_outputs = []
        self.outliers = 0
        self.duplicates = 0
        group = MutuallyExclusiveCallbackGroup()
        # reliable: rviz2's and Foxglove's default subscriptions match it
        self.pub_cloud = self.create_publisher(PointCloud2, 'goal/labeled_cloud', CAMERA_PUB_QOS)
        self.pub_sem = self.create_publisher(Image, 'goal/semantic_map', LATCHED_QOS)
        self.pub_map = self.create_publisher(OccupancyGrid, 'goal/map', LATCHED_QOS)
        self.pub_pic = self.create_publisher(Image, 'goal/semantic_map/image', LATCHED_QOS)
        self.store = CloudStore(0.05)
        self.cloud_subs = [
            AdaptiveSubscription(self, PointCloud2, 'goal/cloud', self.on_cloud,
                                 cfg.input_qos, callback_group=group),
            AdaptiveSubscription(self, PointCloud2, 'goal/cloud/updates', self.on_update,
                                 cfg.input_qos, callback_group=group)]

    def reset(self) -> None:
        self.memory = LabelMemory(0.05)
        self.geometry = None
        self.last_outputs = []
        self.last_stamp = -1
        self.last_seen = {}
        self.recent_updates.clear()
        self.store.clear()
        self.generation += 1          # a running worker's result is dropped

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
        if full:
            self.store.replace(part.points, part.colors, part.labels)
            later = [(t, u) for t, u in self.recent_updates if t > stamp]
            for _, u in later:              # updates that overtook this cloud still count
                self.store.update(u.points, u.colors, u.labels)
            self.recent_updates.clear()
            self.recent_updates.extend(later)
        else:
            self.store.update(part.points, part.colors, part.labels)
            self.recent_updates.append((stamp, part))
        if stamp <= self.last_stamp:
            return                          # nothing newer than the map already published
        self.last_stamp = stamp
        snap = self.store.snapshot()
        cloud = self._inside_cap(cv.CloudArrays(snap.points, snap.colors, snap.labels))
        if len(cloud.points) == 0:
            self.get_logger().info('empty cloud: publishing an unknown map',
                                   throttle_duration_sec=10.0)
        colors = cloud.colors if cloud.colors is not None else \
            np.full((len(cloud.points), 3), 128, np.uint8)
        if self.use_cloud_labels and cloud.labels is not None:
            labels, conf = cloud.labels, np.ones(len(cloud.labels), np.float32)
        elif self.use_cloud_labels and self.segmenter is None:
            labels, conf = np.full(len(cloud.points), -1), np.zeros(len(cloud.points))
        elif cfg.segment_async:
            if self.clouds % cfg.segment_every == 0 and len(cloud.points):
                self._segment_in_background(cloud.points, colors)
            labels, conf = self.memory.lookup(cloud.points)
        elif self.clouds % cfg.segment_every == 0 and len(cloud.points):
            labels, conf = self._segment(cloud.points, colors)
            self.memory.store(cloud.points, labels, conf)
        else:
            labels, conf = self.memory.lookup(cloud.points)
        self.clouds += 1
        self.geometry = core.map_geometry_for(cloud.points, self.geometry, cfg.map_margin_m,
                                              cfg.min_map_size_m)
        smap = core.project(cloud.points, labels, conf, self.geometry, cfg.projection,
                            self.categories).semantic
        self._publish(msg.header, cloud, colors, labels, smap)

    def _inside_cap(self, cloud):
        """Drops points outside a ``max_map_size_m`` window around the cloud's median."""
        cap = self.params.config.max_map_size_m
        pts = cloud.points
        if not len(pts):
            return cloud
        lo, hi = pts[:, :2].min(axis=0), pts[:, :2].max(axis=0)
        if (hi - lo).max() <= cap:
            return cloud
        centre = np.median(pts[:, :2], axis=0)
        keep = (np.abs(pts[:, :2] - centre) <= cap / 2).all(axis=1)
        self.outliers += int((~keep).sum())
        self.get_logger().warning(
            f'cloud spans {(hi - lo).max():.0f} m > max_map_size_m {cap:.0f}: '
            f'{int((~keep).sum())} far points left out of the map', throttle_duration_sec=10.0)
        return cv.CloudArrays(pts[keep], None if cloud.colors is None else cloud.colors[keep],
                              None if cloud.labels is None else cloud.labels[keep])

    def _segment(self, points, colors):
        t0 = time.monotonic()
        seg = self.segmenter.segment(points, colors)
        self.segmentations += 1
        self.seg_seconds += time.monotonic() - t0
        return np.asarray(seg.labels, np.int64), np.asarray(seg.confidence, np.float32)

    def _segment_in_background(self, points, colors) -> None:
        if self.worker is not None and self.worker.is_alive():
            return
        generation = self.generation

        def work():
            try:
                labels, conf = self._segment(points, colors)
            except Exception as exc:  # noqa: BLE001 -- keep the node up, say why
                self.get_logger().error(f'segmentation failed: {type(exc).__name__}: {exc}')
                return
            if generation == self.generation:
                self.memory.store(points, labels, conf)
        self.worker = threading.Thread(target=work, daemon=True, name='segmentation')
        self.worker.start()

    def _publish(self, header, cloud, colors, labels, smap) -> None:
        frame = header.frame_id
        outs = [(self.pub_cloud, cv.arrays_to_cloud(cloud.points, frame, header.stamp,
                                                    colors=colors, labels=labels)),
                (self.pub_map, cv.array_to_grid(cv.semantic_to_occupancy(smap), smap.geometry,
                                                frame, header.stamp)),
                (self.pub_sem, cv.semantic_map_to_image(smap, frame, header.stamp)),
                (self.pub_pic, cv.array_to_image(semantic_map_picture(smap), 'rgb8', frame,
                                                 header.stamp))]
        for pub, out in outs:
            pub.publish(out)
        self.last_outputs = outs
        n_cat = int((smap.objects.max(axis=0) > 0.5).sum()) if smap.objects.size else 0
        self.get_logger().info(
            f'cloud {self.clouds}: {len(cloud.points)} points -> {smap.geometry.width}x'
            f'{smap.geometry.height} map, {n_cat} object cells', throttle_duration_sec=10.0)


    def close(self) -> None:
        if self.worker is not None:
            self.worker.join()        # a torch thread alive at exit aborts the process
        size = f'{self.geometry.width}x{self.geometry.height}' if self.geometry else 'no'
        src = 'cloud labels' if self.use_cloud_labels else 'the segmentation network'
        self.get_logger().info(
            f'summary: {self.clouds} clouds -> maps ({size} cells last), {self.segmentations} '
            f'segmentation runs ({self.seg_seconds:.0f} s), labels from {src}, '
            f'{self.outliers} far points left out, {self.duplicates} duplicate clouds, '
            f'{self.input_errors.total()} bad messages')


def _read_only(description: str):
    from rcl_interfaces.msg import ParameterDescriptor
    return ParameterDescriptor(description=description, read_only=True)


def main(args=None):
    return spin_node(SegmentationNode, args, threads=2)


if __name__ == '__main__':
    sys.exit(main())
