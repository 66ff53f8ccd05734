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
from goal_ros.convert.errors import (MAX_IMAGE_PIXELS, MAX_MESSAGE_BYTES, CameraInfoError,
                                     ImageError)
from goal_ros.convert.stamps import make_header

NAMED_ENCODINGS = {
    'rgb8': ('u1', 3), 'bgr8': ('u1', 3), 'rgba8': ('u1', 4), 'bgra8': ('u1', 4),
    'mono8': ('u1', 1), 'mono16': ('u2', 1), 'rgb16': ('u2', 3), 'bgr16': ('u2', 3),
    'rgba16': ('u2', 4), 'bgra16': ('u2', 4),
    # packed 4:2:2 (2 bytes per pixel): yuv422 = UYVY (image_encodings), yuv422_yuy2 = YUYV
    'yuv422': ('u1', 2), 'uyvy': ('u1', 2), 'yuv422_yuy2': ('u1', 2), 'yuyv': ('u1', 2),
    **{f'bayer_{p}{b}': ('u1' if b == 8 else 'u2', 1) for p in ('rggb', 'bggr', 'gbrg', 'grbg')
       for b in (8, 16)},
}
COLOR_ENCODINGS = ('rgb8', 'bgr8', 'rgba8', 'bgra8', 'mono8', 'mono16', 'rgb16', 'bgr16',
                   'rgba16', 'bgra16', '8UC1', '8UC3', '8UC4', 'yuv422', 'uyvy',
                   'yuv422_yuy2', 'yuyv') + tuple(
    f'bayer_{p}{b}' for p in ('rggb', 'bggr', 'gbrg', 'grbg') for b in (8, 16))
DEPTH_ENCODINGS = ('32FC1', '16UC1', 'mono16')
# Encodings sensor_msgs/image_encodings defines that are refused, and why.
NOT_COLOUR = {
    '16UC1': 'a 16-bit single channel is depth here; use mono16 for 16-bit grey',
    '32FC1': '32-bit float is depth here, not colour',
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
    if h * max(step, w * px) > MAX_MESSAGE_BYTES or h * w > MAX_IMAGE_PIXELS:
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
    # check_fields: the data setter then keeps our array instead of copying it once more
    msg = Image(header=make_header(frame_id, stamp), height=h, width=w, encoding=encoding,
                is_bigendian=sys.byteorder == 'big', step=w * ch * dt.itemsize,
                check_fields=True)
    data = array.array('B')
    data.frombytes(memoryview(a).cast('B'))      # one copy (tobytes + array() made two)
    msg.data = data
    return msg


def check_color_image(msg: Image) -> None:
    """``ImageError`` unless ``image_to_rgb`` can read the message (no pixel is copied)."""
    if msg.encoding in NOT_COLOUR:
        raise ImageError(f'colour image encoding {msg.encoding!r}: {NOT_COLOUR[msg.encoding]}')
    image_to_array(msg, COLOR_ENCODINGS)
    if msg.encoding.startswith(('yuv422', 'uyvy', 'yuyv')) and msg.width % 2:
        raise ImageError(f'{msg.encoding} needs an even width, got {msg.width}')


def check_depth_image(msg: Image) -> None:
    """``ImageError`` unless ``image_to_depth_m`` can read the message."""
    image_to_array(msg, DEPTH_ENCODINGS)


def _yuv_to_rgb(y, u, v) -> np.ndarray:
    """BT.601 limited-range YUV (uint8 arrays) -> (..., 3) uint8 RGB."""
    c = y.astype(np.float32) - 16.0
    d = u.astype(np.float32) - 128.0
    e = v.astype(np.float32) - 128.0
    rgb = np.stack([1.164 * c + 1.596 * e, 1.164 * c - 0.392 * d - 0.813 * e,
                    1.164 * c + 2.017 * d], -1)
    return np.clip(np.rint(rgb), 0, 255).astype(np.uint8)


def _demosaic(raw: np.ndarray, pattern: str) -> np.ndarray:
    """Bayer mosaic (H, W) -> (H, W, 3): each 2x2 cell's R, mean G and B fill the cell
    (nearest-neighbour demosaicing; odd last row/column repeat the previous cell)."""
    h, w = raw.shape
    hh, ww = (h + 1) // 2 * 2, (w + 1) // 2 * 2
    a = np.pad(raw, ((0, hh - h), (0, ww - w)), mode='edge').astype(np.float32)
    cells = {f'{pattern[0]}0': a[0::2, 0::2], f'{pattern[1]}1': a[0::2, 1::2],
             f'{pattern[2]}2': a[1::2, 0::2], f'{pattern[3]}3': a[1::2, 1::2]}
    r = next(v for k, v in cells.items() if k[0] == 'r')
    b = next(v for k, v in cells.items() if k[0] == 'b')
    g = np.mean([v for k, v in cells.items() if k[0] == 'g'], axis=0)
    out = np.stack([r, g, b], -1).repeat(2, axis=0).repeat(2, axis=1)[:h, :w]
    return out


def image_to_rgb(msg: Image) -> np.ndarray:
    """(H, W, 3) uint8 RGB from any colour encoding of sensor_msgs/image_encodings: rgb8,
    bgr8, rgba8, bgra8, mono8, the 16-bit ones (scaled by 1/256), 8UC1/8UC3/8UC4 (taken as
    OpenCV's grey/BGR/BGRA), yuv422 (UYVY) and yuv422_yuy2 (YUYV), bayer_* 8 and 16 bit.
    Depth-like encodings (16UC1, 32FC1) are refused with the reason."""
    check_color_image(msg)
    enc = msg.encoding
    a = image_to_array(msg, COLOR_ENCODINGS)
    if a.dtype == np.uint16:
        a = (a >> 8).astype(np.uint8)
    if enc.startswith('bayer_'):
        return np.clip(_demosaic(a, enc[6:10]), 0, 255).astype(np.uint8)
    if enc in ('yuv422', 'uyvy', 'yuv422_yuy2', 'yuyv'):
        flat = a.reshape(a.shape[0], -1)                # (H, 2W) bytes
        if enc in ('yuv422', 'uyvy'):
            u, y0, v, y1 = flat[:, 0::4], flat[:, 1::4], flat[:, 2::4], flat[:, 3::4]
        else:
            y0, u, y1, v = flat[:, 0::4], flat[:, 1::4], flat[:, 2::4], flat[:, 3::4]
        y = np.stack([y0, y1], -1).reshape(a.shape[0], -1)
        return _yuv_to_rgb(y, u.repeat(2, axis=1), v.repeat(2, axis=1))
    if a.ndim == 2:
        return np.repeat(a[:, :, None], 3, axis=2)
    a = a[:, :, :3]
    bgr = enc.startswith('bgr') or enc in ('8UC3', '8UC4')
    return np.ascontiguousarray(a[:, :, ::-1] if bgr else a)


def image_to_depth_m(msg: Image) -> np.ndarray:
    """(H, W) float32 metres from 32FC1 (m) or 16UC1 / mono16 (mm); 0 where there is no
    reading (NaN, inf, negative or 0)."""
    a = image_to_array(msg, DEPTH_ENCODINGS)
    if msg.encoding in ('16UC1', 'mono16'):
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


DISTORTION_TOLERANCE = 1e-6


def camera_info_to_intrinsics(msg: CameraInfo) -> CameraIntrinsics:
    """Pinhole intrinsics of the image the message describes.

    The images are taken to be undistorted (RealSense colour and aligned depth are): a
    non-zero distortion ``d`` with ``p`` set means the image is rectified, so ``p`` (fx =
    p[0], cx = p[2], fy = p[5], cy = p[6]) is used; non-zero ``d`` without ``p`` is refused
    (undistort first, e.g. image_proc). ``binning_x/y`` > 1 divide the focal lengths and
    centre, and the image size is width / binning (REP 104); a region of interest is
    refused. Uncalibrated or non-finite values -> ``CameraInfoError``.
    """
    k = np.asarray(msg.k, dtype=np.float64)
    p = np.asarray(msg.p, dtype=np.float64)
    d = np.asarray(msg.d, dtype=np.float64)
    if k.shape != (9,) or not np.isfinite(k).all():
        raise CameraInfoError(f'camera_info.k must be 9 finite numbers, got {k.tolist()}')
    if not np.isfinite(d).all() or not np.isfinite(p).all():
        raise CameraInfoError('camera_info.d or .p is not finite')
    has_p = p.shape == (12,) and p[0] > 0 and p[5] > 0
    distorted = d.size and np.abs(d).max() > DISTORTION_TOLERANCE
    if distorted and not has_p:
        raise CameraInfoError(f'camera_info has distortion d={d.tolist()} and no projection '
                              'p: rectify the images first (image_proc)')
    if distorted:
        fx, fy, cx, cy = p[0], p[5], p[2], p[6]
    else:
        fx, fy, cx, cy = k[0], k[4], k[2], k[5]
    if fx <= 0 or fy <= 0:
        raise CameraInfoError('camera_info is uncalibrated (k[0] or k[4] is not positive)')
    if not (0 < msg.width <= 100_000 and 0 < msg.height <= 100_000):
        raise CameraInfoError(f'absurd camera_info size {msg.width}x{msg.height}')
    roi = msg.roi
    if roi.width or roi.height or roi.x_offset or roi.y_offset:
        if (roi.x_offset, roi.y_offset, roi.width, roi.height) != (0, 0, msg.width, msg.height):
            raise CameraInfoError('camera_info with a region of interest is not supported')
    bx, by = max(int(msg.binning_x), 1), max(int(msg.binning_y), 1)
    width, height = int(msg.width) // bx, int(msg.height) // by
    return CameraIntrinsics(width, height, float(fx) / bx, float(fy) / by,
                            float(cx) / bx, float(cy) / by)


def intrinsics_to_camera_info(intr: CameraIntrinsics, frame_id: str, stamp=None) -> CameraInfo:
    msg = CameraInfo(header=make_header(frame_id, stamp), width=intr.width, height=intr.height,
                     distortion_model='plumb_bob')
    msg.d = [0.0] * 5
    msg.k = [intr.fx, 0.0, intr.cx, 0.0, intr.fy, intr.cy, 0.0, 0.0, 1.0]
    msg.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    msg.p = [intr.fx, 0.0, intr.cx, 0.0, 0.0, intr.fy, intr.cy, 0.0, 0.0, 0.0, 1.0, 0.0]
    return msg
