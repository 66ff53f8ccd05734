"""numpy <-> sensor_msgs/Image and CameraInfo -> ``CameraIntrinsics``.

Encodings: ``rgb8``, ``bgr8``, ``rgba8``, ``bgra8``, ``mono8``, ``mono16`` and the generic
``(8|16|32|64)(U|S|F)C<n>`` (so ``16UC1``, ``32FC1`` and ``32FC23`` all work). Rows may be
padded (``step > width * pixel bytes``); ``is_bigendian`` is honoured.
Depth follows REP 118: ``32FC1`` metres (NaN/inf = no reading) or ``16UC1`` millimetres
(0 = no reading); ``image_to_depth_m`` returns float32 metres with 0 for no reading (the
``RenderedFrame`` convention of ``goal_core``).
"""

from __future__ import annotations

import array
import re
import sys
from typing import Optional, Tuple

import numpy as np
from sensor_msgs.msg import CameraInfo, Image

from goal_core.geometry import CameraIntrinsics
from goal_ros.convert.errors import MAX_MESSAGE_BYTES, CameraInfoError, ImageError
from goal_ros.convert.stamps import make_header

NAMED_ENCODINGS = {
    'rgb8': ('u1', 3), 'bgr8': ('u1', 3), 'rgba8': ('u1', 4), 'bgra8': ('u1', 4),
    'mono8': ('u1', 1), 'mono16': ('u2', 1), 'rgb16': ('u2', 3), 'bgr16': ('u2', 3),
}
_GENERIC = re.compile(r'^(8|16|32|64)(U|S|F)C([0-9]+)$')
_KIND = {'U': 'u', 'S': 'i', 'F': 'f'}


def encoding_layout(encoding: str) -> Tuple[np.dtype, int]:
    """(element dtype in native order, channels) of an encoding; ``ImageError`` if unknown."""
    if encoding in NAMED_ENCODINGS:
        code, ch = NAMED_ENCODINGS[encoding]
        return np.dtype(code), ch
    m = _GENERIC.match(encoding or '')
    if not m or int(m.group(3)) < 1 or (m.group(2) == 'F' and m.group(1) in ('8', '16')):
        raise ImageError(f'unsupported image encoding {encoding!r}')
    bits, kind, ch = int(m.group(1)), _KIND[m.group(2)], int(m.group(3))
    return np.dtype(f'{kind}{bits // 8}'), ch


def image_to_array(msg: Image, encodings: Optional[Tuple[str, ...]] = None) -> np.ndarray:
    """(H, W) for one channel, (H, W, C) otherwise, in native byte order (a copy-free view
    where possible). ``encodings`` restricts what is accepted."""
    if encodings is not None and msg.encoding not in encodings:
        raise ImageError(f'wrong encoding {msg.encoding!r}; expected one of {list(encodings)}')
    dt, ch = encoding_layout(msg.encoding)
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    px = dt.itemsize * ch
    if h * max(step, w * px) > MAX_MESSAGE_BYTES:
        raise ImageError(f'absurd image size {w}x{h} (step {step})')
    if step < w * px:
        raise ImageError(f'step {step} < width {w} * {px} bytes per {msg.encoding} pixel')
    if step % dt.itemsize:
        raise ImageError(f'step {step} is not a multiple of the {dt.itemsize}-byte element')
    need = step * h
    if len(msg.data) != need:
        kind = 'truncated data' if len(msg.data) < need else 'too much data'
        raise ImageError(f'{kind}: {len(msg.data)} bytes, step {step} * height {h} = {need}')
    dt = dt.newbyteorder('>' if msg.is_bigendian else '<')
    buf = msg.data if isinstance(msg.data, bytes) else memoryview(msg.data).cast('B')
    rows = np.frombuffer(buf, dtype=dt, count=need // dt.itemsize).reshape(h, step // dt.itemsize)
    out = rows[:, :w * ch].reshape(h, w, ch) if ch > 1 else rows[:, :w]
    return out.astype(dt.newbyteorder('='), copy=False)


def array_to_image(arr: np.ndarray, encoding: str, frame_id: str, stamp=None) -> Image:
    """(H, W) or (H, W, C) array -> Image (native byte order, no row padding)."""
    dt, ch = encoding_layout(encoding)
    a = np.asarray(arr)
    if a.ndim == 2:
        a = a[:, :, None]
    if a.ndim != 3 or a.shape[2] != ch:
        raise ImageError(f'{encoding} needs (H, W, {ch}), got {np.asarray(arr).shape}')
    a = np.ascontiguousarray(a, dtype=dt)
    h, w = a.shape[:2]
    msg = Image(header=make_header(frame_id, stamp), height=h, width=w, encoding=encoding,
                is_bigendian=sys.byteorder == 'big', step=w * ch * dt.itemsize)
    msg.data = array.array('B', a.tobytes())
    return msg


def image_to_rgb(msg: Image) -> np.ndarray:
    """(H, W, 3) uint8 RGB from rgb8/bgr8/rgba8/bgra8/mono8."""
    a = image_to_array(msg, ('rgb8', 'bgr8', 'rgba8', 'bgra8', 'mono8'))
    if msg.encoding == 'mono8':
        return np.repeat(a[:, :, None], 3, axis=2)
    a = a[:, :, :3]
    return np.ascontiguousarray(a[:, :, ::-1] if msg.encoding.startswith('bgr') else a)


def image_to_depth_m(msg: Image) -> np.ndarray:
    """(H, W) float32 metres from 32FC1 (m) or 16UC1 (mm); 0 where there is no reading."""
    a = image_to_array(msg, ('32FC1', '16UC1'))
    if msg.encoding == '16UC1':
        return a.astype(np.float32) * np.float32(0.001)
    d = a.astype(np.float32, copy=True)
    d[~np.isfinite(d) | (d < 0)] = 0.0
    return d


def depth_m_to_image(depth_m: np.ndarray, encoding: str, frame_id: str, stamp=None) -> Image:
    """Metres (0 = no reading) -> 32FC1 (NaN = no reading) or 16UC1 (mm, 0 = no reading)."""
    d = np.asarray(depth_m, dtype=np.float32)
    if encoding == '32FC1':
        return array_to_image(np.where(d > 0, d, np.nan).astype(np.float32), encoding,
                              frame_id, stamp)
    if encoding == '16UC1':
        mm = np.clip(np.round(d * 1000.0), 0, 65535).astype(np.uint16)
        return array_to_image(mm, encoding, frame_id, stamp)
    raise ImageError(f'depth encoding must be 32FC1 or 16UC1, got {encoding!r}')


def camera_info_to_intrinsics(msg: CameraInfo) -> CameraIntrinsics:
    """Pinhole intrinsics from ``k`` (raw image); uncalibrated or non-finite -> error."""
    k = np.asarray(msg.k, dtype=np.float64)
    if k.shape != (9,) or not np.isfinite(k).all():
        raise CameraInfoError(f'camera_info.k must be 9 finite numbers, got {k.tolist()}')
    if k[0] <= 0 or k[4] <= 0:
        raise CameraInfoError('camera_info is uncalibrated (k[0] or k[4] is not positive)')
    if not (0 < msg.width <= 100_000 and 0 < msg.height <= 100_000):
        raise CameraInfoError(f'absurd camera_info size {msg.width}x{msg.height}')
    return CameraIntrinsics(int(msg.width), int(msg.height), float(k[0]), float(k[4]),
                            float(k[2]), float(k[5]))


def intrinsics_to_camera_info(intr: CameraIntrinsics, frame_id: str, stamp=None) -> CameraInfo:
    msg = CameraInfo(header=make_header(frame_id, stamp), width=intr.width, height=intr.height,
                     distortion_model='plumb_bob')
    msg.d = [0.0] * 5
    msg.k = [intr.fx, 0.0, intr.cx, 0.0, intr.fy, intr.cy, 0.0, 0.0, 1.0]
    msg.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    msg.p = [intr.fx, 0.0, intr.cx, 0.0, 0.0, intr.fy, intr.cy, 0.0, 0.0, 0.0, 1.0, 0.0]
    return msg
