"""One exception family for every numpy <-> message conversion.

Nodes catch ``ConversionError`` around each callback and log the message once per cause;
the subclasses tell the kind of message that was bad.
"""

from __future__ import annotations

# Anything larger is refused before allocation (a corrupt header must not exhaust memory).
MAX_MESSAGE_BYTES = 1 << 30
MAX_GRID_CELLS = 50_000_000
MAX_IMAGE_PIXELS = 8192 * 8192
MAX_FIELD_COUNT = 1024      # PointField.count (a corrupt count must not build a huge dtype)


class ConversionError(ValueError):
    """A message that cannot be converted (names the field and what was expected)."""


class PointCloudError(ConversionError):
    """Bad sensor_msgs/PointCloud2 (fields, point_step, sizes, truncated data)."""


class ImageError(ConversionError):
    """Bad sensor_msgs/Image (encoding, step, sizes, truncated data)."""


class CameraInfoError(ConversionError):
    """Bad sensor_msgs/CameraInfo (uncalibrated, non-finite, inconsistent size)."""


class GridError(ConversionError):
    """Bad nav_msgs/OccupancyGrid or semantic-map layout."""


class PoseError(ConversionError):
    """Bad pose, odometry or path (non-finite values, zero quaternion)."""


class FrameError(ConversionError):
    """A message in a frame the node does not handle."""


def check_frame(frame_id: str, allowed, what: str) -> None:
    """Raise ``FrameError`` unless ``frame_id`` is one of ``allowed``."""
    allowed = tuple(allowed)
    if frame_id not in allowed:
        raise FrameError(f'{what}: frame_id {frame_id!r} is not one of {list(allowed)}')
