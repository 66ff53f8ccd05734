"""Conversions accept what sensor_msgs_py and image_encodings accept (or say why not)."""

import array

import numpy as np
import pytest
from sensor_msgs.msg import CameraInfo, PointCloud2, PointField

from goal_ros import convert as cv


def _img(a, enc):
    m = cv.array_to_image(a, {1: '8UC1', 2: '8UC2', 3: '8UC3'}.get(
        a.shape[2] if a.ndim == 3 else 1) if a.dtype == np.uint8 else
        ('16UC1' if a.ndim == 2 else '16UC3'), 'cam')
    m.encoding = enc
    return m


def test_colour_encodings():
    rgb = np.random.default_rng(1).integers(0, 255, (4, 6, 3), dtype=np.uint8)
    assert (cv.image_to_rgb(_img(rgb[:, :, ::-1].copy(), '8UC3')) == rgb).all()   # OpenCV BGR
    grey16 = (np.arange(24, dtype=np.uint16).reshape(4, 6) * 2000)
    assert (cv.image_to_rgb(_img(grey16, 'mono16'))[..., 0] == grey16 >> 8).all()
    uyvy = np.zeros((2, 4, 2), np.uint8)
    uyvy[..., 0] = 128                                   # U, V neutral
    uyvy[..., 1] = 235                                   # Y white
    assert (cv.image_to_rgb(_img(uyvy, 'yuv422')) == 255).all()
    yuyv = uyvy[..., ::-1].copy()
    assert (cv.image_to_rgb(_img(yuyv, 'yuv422_yuy2')) == 255).all()
    raw = np.zeros((4, 6), np.uint8)
    raw[0::2, 0::2], raw[0::2, 1::2], raw[1::2, 0::2], raw[1::2, 1::2] = 200, 100, 100, 50
    assert (cv.image_to_rgb(_img(raw, 'bayer_rggb8')) == [200, 100, 50]).all()
    assert (cv.image_to_rgb(_img(raw, 'bayer_bggr8')) == [50, 100, 200]).all()
    with pytest.raises(cv.ImageError, match='depth here'):
        cv.image_to_rgb(_img(grey16, '16UC1'))
    with pytest.raises(cv.ImageError, match='even width'):
        cv.image_to_rgb(_img(np.zeros((2, 3, 2), np.uint8), 'yuv422'))


def test_depth_mono16_and_padded_rows():
    mm = np.array([[0, 1500], [2000, 65535]], np.uint16)
    m = _img(mm, 'mono16')
    assert np.allclose(cv.image_to_depth_m(m), mm / 1000.0)
    m = cv.array_to_image(np.full((3, 5), 2.0, np.float32), '32FC1', 'cam')
    padded = np.zeros((3, m.step + 8), np.uint8)
    padded[:, :m.step] = np.frombuffer(bytes(m.data), np.uint8).reshape(3, m.step)
    m.step += 8
    m.data = array.array('B', padded.tobytes())
    assert np.allclose(cv.image_to_depth_m(m), 2.0)


def _cloud(fields, point_step, rows, row_step, height=1, width=None):
    m = PointCloud2(height=height, width=width or len(rows[0]) // point_step,
                    fields=fields, point_step=point_step, row_step=row_step, is_dense=True)
    m.data = array.array('B', b''.join(rows))
    return m


def test_cloud_row_step_zero_padded_rows_and_separate_rgb_fields():
    f = [PointField(name=n, offset=4 * i, datatype=PointField.FLOAT32, count=1)
         for i, n in enumerate('xyz')]
    f += [PointField(name=c, offset=12 + i, datatype=PointField.UINT8, count=1)
          for i, c in enumerate('rgb')]
    pts = np.zeros(2, np.dtype({'names': list('xyzrgb'), 'formats': ['<f4'] * 3 + ['u1'] * 3,
                                'offsets': [0, 4, 8, 12, 13, 14], 'itemsize': 16}))
    pts['x'] = [1, 2]
    pts['r'], pts['g'], pts['b'] = [255, 10], [0, 20], [7, 30]
    row = pts.tobytes()
    c = cv.cloud_to_arrays(_cloud(f, 16, [row], 0))                     # row_step 0
    assert np.allclose(c.points[:, 0], [1, 2])
    assert c.colors.tolist() == [[255, 0, 7], [10, 20, 30]]
    c = cv.cloud_to_arrays(_cloud(f, 16, [row + b'\0' * 4, row + b'\0' * 4], 36, height=2,
                                  width=2))                             # padded rows
    assert len(c.points) == 4 and np.allclose(c.points[:, 0], [1, 2, 1, 2])
    c = cv.cloud_to_arrays(_cloud(f, 16, [row + b'\0' * 4, row], 36, height=2, width=2))
    assert len(c.points) == 4                                           # last row unpadded
    big = [PointField(name='x', offset=0, datatype=PointField.FLOAT32, count=10 ** 6)]
    with pytest.raises(cv.PointCloudError, match='count'):
        cv.cloud_to_arrays(_cloud(big, 4, [b'\0' * 4], 4))


def test_camera_info_distortion_projection_and_binning():
    intr = cv.camera_info_to_intrinsics(cv.intrinsics_to_camera_info(
        cv.camera_info_to_intrinsics(_info()), 'cam'))
    assert (intr.fx, intr.cx) == (500.0, 320.0)
    m = _info()
    m.d = [0.1, 0.0, 0.0, 0.0, 0.0]
    m.p = [480.0, 0, 310.0, 0, 0, 470.0, 230.0, 0, 0, 0, 1, 0]
    intr = cv.camera_info_to_intrinsics(m)                             # rectified: p
    assert (intr.fx, intr.fy, intr.cx, intr.cy) == (480.0, 470.0, 310.0, 230.0)
    m.p = [0.0] * 12
    with pytest.raises(cv.CameraInfoError, match='rectify'):
        cv.camera_info_to_intrinsics(m)
    m = _info()
    m.binning_x = m.binning_y = 2
    intr = cv.camera_info_to_intrinsics(m)
    assert (intr.width, intr.height, intr.fx, intr.cx) == (320, 240, 250.0, 160.0)


def _info():
    m = CameraInfo(width=640, height=480, distortion_model='plumb_bob')
    m.k = [500.0, 0, 320.0, 0, 500.0, 240.0, 0, 0, 1]
    m.d = [0.0] * 5
    return m
