"""numpy <-> sensor_msgs/PointCloud2, read by field offsets and datatypes (no sensor_msgs_py).

Writing uses one layout: x, y, z FLOAT32 at 0/4/8, ``rgb`` FLOAT32 at 12 (PCL packing
``0x00RRGGBB``, alpha 0 so the float is never a NaN), optional ``label`` UINT32 at 16.
Reading accepts any layout: fields in any order, padding, ``count > 1``, either byte order,
organised (``height > 1``) clouds, and NaN points.
"""

from __future__ import annotations

import array
import sys
from dataclasses import dataclass
from typing import Optional

import numpy as np
from sensor_msgs.msg import PointCloud2, PointField

from goal_ros.convert.errors import MAX_FIELD_COUNT, MAX_MESSAGE_BYTES, PointCloudError
from goal_ros.convert.stamps import make_header

DATATYPES = {
    PointField.INT8: np.dtype('i1'), PointField.UINT8: np.dtype('u1'),
    PointField.INT16: np.dtype('i2'), PointField.UINT16: np.dtype('u2'),
    PointField.INT32: np.dtype('i4'), PointField.UINT32: np.dtype('u4'),
    PointField.FLOAT32: np.dtype('f4'), PointField.FLOAT64: np.dtype('f8'),
}
_DATATYPE_OF = {v: k for k, v in DATATYPES.items()}
HOST_BIG_ENDIAN = sys.byteorder == 'big'
NO_LABEL = 0xFFFFFFFF  # `label` value of an unlabelled point (-1 in numpy)


@dataclass
class CloudArrays:
    """A point cloud as plain arrays (NaN points already dropped).

    Attributes:
        points: (N, 3) float32 metres in the message frame.
        colors: (N, 3) uint8 RGB, or None without an ``rgb``/``rgba`` field.
        labels: (N,) int64, or None without a ``label`` field.
    """

    points: np.ndarray
    colors: Optional[np.ndarray] = None
    labels: Optional[np.ndarray] = None


def cloud_dtype(fields, point_step: int, is_bigendian: bool) -> np.dtype:
    """Structured dtype with the fields at their offsets and ``itemsize = point_step``."""
    names, formats, offsets = [], [], []
    order = '>' if is_bigendian else '<'
    for i, f in enumerate(fields):
        if f.datatype not in DATATYPES:
            raise PointCloudError(f'field {f.name!r}: unknown datatype {f.datatype}')
        base = DATATYPES[f.datatype].newbyteorder(order)
        count = max(int(f.count), 1)
        if count > MAX_FIELD_COUNT:
            raise PointCloudError(f'field {f.name!r}: count {f.count} > {MAX_FIELD_COUNT}')
        name = f.name or f'unnamed_field_{i}'
        subnames = [name] if count == 1 else [f'{name}_{k}' for k in range(count)]
        for k, sub in enumerate(subnames):
            if sub in names:
                raise PointCloudError(f'duplicate field name {sub!r}')
            names.append(sub)
            formats.append(base)
            offsets.append(int(f.offset) + k * base.itemsize)
            if offsets[-1] + base.itemsize > point_step:
                raise PointCloudError(
                    f'field {sub!r} at offset {offsets[-1]} ({base.itemsize} bytes) does not '
                    f'fit in point_step {point_step}')
    try:
        return np.dtype({'names': names, 'formats': formats, 'offsets': offsets,
                         'itemsize': point_step})
    except ValueError as exc:
        raise PointCloudError(f'overlapping or invalid fields: {exc}') from None


def cloud_to_array(msg: PointCloud2) -> np.ndarray:
    """Structured array of shape (height, width) (organised) or (width,) (height 1).

    ``row_step`` 0 means unpadded rows (``point_step * width``, as sensor_msgs_py reads
    them); a larger ``row_step`` is row padding (the last row may omit it).
    """
    h, w, step = int(msg.height), int(msg.width), int(msg.point_step)
    if step <= 0 and h * w > 0:
        raise PointCloudError(f'point_step is {step}')
    if len(msg.fields) > MAX_FIELD_COUNT:
        raise PointCloudError(f'{len(msg.fields)} fields (more than {MAX_FIELD_COUNT})')
    if h * w * max(step, 1) > MAX_MESSAGE_BYTES:
        raise PointCloudError(f'absurd cloud size {h}x{w} points x {step} bytes')
    row = step * w
    row_step = int(msg.row_step) or row
    if row_step < row:
        raise PointCloudError(f'row_step {msg.row_step} < point_step {step} * width {w}: '
                              'point_step mismatch')
    if h * row_step > MAX_MESSAGE_BYTES:
        raise PointCloudError(f'absurd cloud size: row_step {row_step} x height {h}')
    full, tight = h * row_step, max(h - 1, 0) * row_step + row
    n = len(msg.data)
    if n not in (full, tight):
        kind = 'truncated data' if n < tight else 'too much data'
        raise PointCloudError(f'{kind}: {n} bytes, {h} rows of {row_step} bytes ({w} points '
                              f'of {step}) need {full}: point_step mismatch')
    dt = cloud_dtype(msg.fields, max(step, 1), bool(msg.is_bigendian))
    buf = memoryview(msg.data).cast('B') if not isinstance(msg.data, bytes) else msg.data
    if row_step == row:
        arr = np.frombuffer(buf, dtype=dt, count=h * w)
        return arr.reshape(h, w) if h > 1 else arr
    raw = np.frombuffer(buf, dtype=np.uint8, count=n)
    if n == tight:
        raw = np.concatenate([raw, np.zeros(full - tight, np.uint8)])
    rows = raw.reshape(h, row_step)[:, :row].copy()
    arr = rows.view(dt).reshape(h, w)
    return arr if h > 1 else arr.reshape(w)


def _field(arr: np.ndarray, name: str) -> np.ndarray:
    return arr[name].astype(arr.dtype[name].newbyteorder('='), copy=False)


def unpack_rgb(packed: np.ndarray) -> np.ndarray:
    """(N,) float32 (or uint32) PCL-packed colours -> (N, 3) uint8 RGB."""
    bits = np.ascontiguousarray(packed)
    bits = bits.view(np.uint32) if bits.dtype.kind == 'f' else bits.astype(np.uint32)
    return np.stack([(bits >> 16) & 255, (bits >> 8) & 255, bits & 255], -1).astype(np.uint8)


def pack_rgb(colors: np.ndarray) -> np.ndarray:
    """(N, 3) uint8 RGB -> (N,) float32 with bits ``0x00RRGGBB`` (alpha 0: never NaN)."""
    c = np.asarray(colors, dtype=np.uint32)
    return ((c[:, 0] << 16) | (c[:, 1] << 8) | c[:, 2]).astype(np.uint32).view(np.float32)


def _channel8(values: np.ndarray) -> np.ndarray:
    """One colour channel field -> uint8: integers as they are (16-bit scaled by 1/256),
    floats in 0..1 scaled by 255 (PCL's PointXYZRGB-with-separate-fields convention)."""
    if values.dtype.kind == 'f':
        v = values.astype(np.float64)
        v = v * 255.0 if np.nanmax(v, initial=0.0) <= 1.0 else v
        return np.clip(np.nan_to_num(v), 0, 255).astype(np.uint8)
    if values.dtype.itemsize > 1:
        return np.clip(values.astype(np.int64) >> 8, 0, 255).astype(np.uint8)
    return values.astype(np.uint8)


def cloud_to_arrays(msg: PointCloud2, skip_nans: bool = True) -> CloudArrays:
    """Points, colours and labels of a cloud; points with a NaN/inf coordinate are dropped."""
    arr = cloud_to_array(msg).reshape(-1)
    names = arr.dtype.names or ()
    missing = [n for n in ('x', 'y', 'z') if n not in names]
    if missing:
        raise PointCloudError(f'cloud has no {missing} field(s); fields: {list(names)}')
    pts = np.stack([_field(arr, n) for n in ('x', 'y', 'z')], -1).astype(np.float32)
    keep = np.isfinite(pts).all(axis=1) if skip_nans else np.ones(len(pts), bool)
    colors = labels = None
    for cname in ('rgb', 'rgba'):
        if cname in names:
            colors = unpack_rgb(_field(arr, cname))[keep]
            break
    if colors is None and all(c in names for c in ('r', 'g', 'b')):
        colors = np.stack([_channel8(_field(arr, c)) for c in ('r', 'g', 'b')], -1)[keep]
    if 'label' in names:
        labels = _field(arr, 'label').astype(np.int64)[keep]
        labels[labels == NO_LABEL] = -1
    return CloudArrays(points=pts[keep], colors=colors, labels=labels)


def array_to_cloud(arr: np.ndarray, frame_id: str, stamp=None,
                   is_dense: Optional[bool] = None) -> PointCloud2:
    """Structured array ((N,) or (H, W)) -> PointCloud2 with the array's exact layout."""
    if arr.dtype.names is None:
        raise PointCloudError('array_to_cloud needs a structured array')
    fields = []
    for name in arr.dtype.names:
        ft, off = arr.dtype.fields[name][:2]
        base = ft.newbyteorder('=')
        if base not in _DATATYPE_OF:
            raise PointCloudError(f'field {name!r}: dtype {ft} has no PointField datatype')
        fields.append(PointField(name=name, offset=off, datatype=_DATATYPE_OF[base], count=1))
    arr = arr.astype(arr.dtype.newbyteorder('='), copy=False) if not HOST_BIG_ENDIAN else arr
    h, w = (arr.shape if arr.ndim == 2 else (1, arr.shape[0]))
    if is_dense is None:
        is_dense = all(not np.isnan(arr[n]).any() for n in ('x', 'y', 'z') if n in arr.dtype.names)
    msg = PointCloud2(header=make_header(frame_id, stamp), height=h, width=w, fields=fields,
                      is_bigendian=HOST_BIG_ENDIAN, point_step=arr.dtype.itemsize,
                      row_step=arr.dtype.itemsize * w, is_dense=bool(is_dense))
    msg.data = array.array('B', np.ascontiguousarray(arr).tobytes())
    return msg


def points_dtype(with_rgb: bool = True, with_label: bool = False) -> np.dtype:
    names, formats = ['x', 'y', 'z'], ['<f4'] * 3
    if with_rgb:
        names.append('rgb')
        formats.append('<f4')
    if with_label:
        names.append('label')
        formats.append('<u4')
    return np.dtype({'names': names, 'formats': formats})


def arrays_to_cloud(points: np.ndarray, frame_id: str, stamp=None,
                    colors: Optional[np.ndarray] = None,
                    labels: Optional[np.ndarray] = None) -> PointCloud2:
    """(N, 3) points [+ (N, 3) uint8 colours] [+ (N,) labels] -> an unorganised PointCloud2."""
    pts = np.asarray(points, dtype=np.float32).reshape(-1, 3)
    n = len(pts)
    for what, a in (('colors', colors), ('labels', labels)):
        if a is not None and len(a) != n:
            raise PointCloudError(f'{what} has {len(a)} rows for {n} points')
    arr = np.zeros(n, dtype=points_dtype(colors is not None, labels is not None))
    arr['x'], arr['y'], arr['z'] = pts[:, 0], pts[:, 1], pts[:, 2]
    if colors is not None:
        arr['rgb'] = pack_rgb(np.asarray(colors).reshape(-1, 3))
    if labels is not None:
        lab = np.asarray(labels, dtype=np.int64)
        arr['label'] = np.where(lab < 0, NO_LABEL, lab).astype(np.uint32)
    return array_to_cloud(arr, frame_id, stamp)
