"""Round trips and bad-input errors for every numpy <-> message conversion (no DDS)."""

import array
import math

import numpy as np
import pytest
from geometry_msgs.msg import Pose
from nav_msgs.msg import OccupancyGrid
from sensor_msgs.msg import CameraInfo, Image, PointCloud2, PointField

from goal_core.categories import get_category_set
from goal_core.geometry import CameraIntrinsics, Pose2D, camera_pose_from_base
from goal_core.maps import MapGeometry, SemanticMap
from goal_ros import convert as cv

RNG = np.random.default_rng(0)


def _cloud_from_bytes(fields, point_step, raw, width, height=1, big=False):
    msg = PointCloud2(height=height, width=width, fields=fields, point_step=point_step,
                      row_step=point_step * width, is_bigendian=big)
    msg.data = array.array('B', raw)
    return msg


# ---------------------------------------------------------------- PointCloud2

def test_cloud_round_trip_points_colors_labels():
    pts = RNG.normal(size=(50, 3)).astype(np.float32)
    colors = RNG.integers(0, 256, size=(50, 3)).astype(np.uint8)
    colors[0] = (255, 0, 0)  # R >= 128: must not turn the packed float into a NaN
    labels = RNG.integers(0, 23, size=50)
    labels[3] = -1
    msg = cv.arrays_to_cloud(pts, 'map', 7, colors=colors, labels=labels)
    assert msg.point_step == 20 and msg.row_step == 20 * 50 and msg.is_dense
    assert [f.name for f in msg.fields] == ['x', 'y', 'z', 'rgb', 'label']
    assert msg.fields[4].datatype == PointField.UINT32
    out = cv.cloud_to_arrays(msg)
    np.testing.assert_array_equal(out.points, pts)
    np.testing.assert_array_equal(out.colors, colors)
    np.testing.assert_array_equal(out.labels, labels)
    assert cv.stamp_to_ns(msg.header.stamp) == 7


def test_packed_rgb_has_alpha_zero_and_is_never_nan():
    c = np.array([[255, 255, 255], [200, 10, 3]], np.uint8)
    packed = cv.pack_rgb(c)
    assert not np.isnan(packed).any()
    assert packed.view(np.uint32)[1] == (200 << 16) | (10 << 8) | 3
    np.testing.assert_array_equal(cv.unpack_rgb(packed), c)


def test_cloud_unusual_field_order_padding_and_count():
    # label first, rgb, 4 bytes pad, then z, x, y; a 2-element 'normal' field; point_step 40.
    dt = np.dtype({'names': ['label', 'rgb', 'z', 'x', 'y', 'n0', 'n1'],
                   'formats': ['<u4', '<f4', '<f4', '<f4', '<f4', '<f4', '<f4'],
                   'offsets': [0, 4, 12, 16, 20, 24, 28], 'itemsize': 40})
    a = np.zeros(4, dt)
    a['x'], a['y'], a['z'] = [1, 2, 3, 4], [5, 6, 7, 8], [9, 10, 11, 12]
    a['rgb'] = cv.pack_rgb(np.array([[1, 2, 3]] * 4, np.uint8))
    a['label'] = [3, 2, 1, 0]
    fields = [PointField(name='label', offset=0, datatype=PointField.UINT32, count=1),
              PointField(name='rgb', offset=4, datatype=PointField.FLOAT32, count=1),
              PointField(name='z', offset=12, datatype=PointField.FLOAT32, count=1),
              PointField(name='x', offset=16, datatype=PointField.FLOAT32, count=1),
              PointField(name='y', offset=20, datatype=PointField.FLOAT32, count=1),
              PointField(name='normal', offset=24, datatype=PointField.FLOAT32, count=2)]
    msg = _cloud_from_bytes(fields, 40, a.tobytes(), 4)
    st = cv.cloud_to_array(msg)
    assert st.dtype.itemsize == 40 and 'normal_1' in st.dtype.names
    out = cv.cloud_to_arrays(msg)
    np.testing.assert_array_equal(out.points[:, 0], [1, 2, 3, 4])
    np.testing.assert_array_equal(out.points[:, 2], [9, 10, 11, 12])
    np.testing.assert_array_equal(out.labels, [3, 2, 1, 0])
    np.testing.assert_array_equal(out.colors[0], [1, 2, 3])
    # writing the structured array back keeps the exact layout
    back = cv.array_to_cloud(st, 'map')
    assert back.point_step == 40 and [f.offset for f in back.fields][:2] == [0, 4]
    np.testing.assert_array_equal(cv.cloud_to_arrays(back).points, out.points)


def test_cloud_big_endian():
    dt = np.dtype({'names': ['x', 'y', 'z', 'intensity'],
                   'formats': ['>f4', '>f4', '>f4', '>u2'], 'offsets': [0, 4, 8, 12],
                   'itemsize': 16})
    a = np.zeros(3, dt)
    a['x'] = [1.5, -2.0, 3.25]
    a['intensity'] = [1, 256, 65535]
    fields = [PointField(name=n, offset=o, datatype=t, count=1) for n, o, t in
              (('x', 0, 7), ('y', 4, 7), ('z', 8, 7), ('intensity', 12, 4))]
    msg = _cloud_from_bytes(fields, 16, a.tobytes(), 3, big=True)
    out = cv.cloud_to_arrays(msg)
    np.testing.assert_array_equal(out.points[:, 0], [1.5, -2.0, 3.25])
    np.testing.assert_array_equal(cv.cloud_to_array(msg)['intensity'], [1, 256, 65535])


def test_cloud_nans_dropped_and_organised_shape():
    pts = np.arange(2 * 3 * 3, dtype=np.float32).reshape(6, 3)
    pts[4, 1] = np.nan
    arr = np.zeros(6, cv.pointcloud.points_dtype(with_rgb=False))
    arr['x'], arr['y'], arr['z'] = pts.T
    msg = cv.array_to_cloud(arr.reshape(2, 3), 'camera_optical_frame')
    assert msg.height == 2 and msg.width == 3 and msg.row_step == 36 and not msg.is_dense
    assert cv.cloud_to_array(msg).shape == (2, 3)
    out = cv.cloud_to_arrays(msg)
    assert len(out.points) == 5 and out.colors is None and out.labels is None
    assert len(cv.cloud_to_arrays(msg, skip_nans=False).points) == 6


@pytest.mark.parametrize('mutate, match', [
    (lambda m: setattr(m, 'point_step', 12), 'point_step'),
    (lambda m: setattr(m, 'data', array.array('B', bytes(m.data)[:-5])), 'truncated'),
    (lambda m: (setattr(m, 'width', 10 ** 9), setattr(m, 'row_step', 16 * 10 ** 9)), 'absurd'),
    (lambda m: m.fields.pop(0), r"no \['x'\]"),
    (lambda m: setattr(m.fields[1], 'datatype', 42), 'unknown datatype'),
    (lambda m: setattr(m.fields[1], 'offset', 14), 'does not fit'),
])
def test_cloud_bad_input(mutate, match):
    msg = cv.arrays_to_cloud(np.zeros((4, 3)), 'map', colors=np.zeros((4, 3), np.uint8))
    mutate(msg)
    with pytest.raises(cv.PointCloudError, match=match):
        cv.cloud_to_arrays(msg)


# ---------------------------------------------------------------- Image

@pytest.mark.parametrize('encoding, shape, dtype', [
    ('rgb8', (5, 7, 3), np.uint8), ('bgr8', (5, 7, 3), np.uint8), ('mono8', (5, 7), np.uint8),
    ('16UC1', (5, 7), np.uint16), ('32FC1', (5, 7), np.float32),
    ('32FC23', (4, 6, 23), np.float32), ('8SC2', (3, 3, 2), np.int8),
])
def test_image_round_trip(encoding, shape, dtype):
    a = (RNG.random(shape) * 100).astype(dtype)
    msg = cv.array_to_image(a, encoding, 'cam', 5)
    np.testing.assert_array_equal(cv.image_to_array(msg), a)


def test_image_step_padding_and_big_endian():
    a = np.arange(12, dtype=np.uint16).reshape(3, 4) * 300
    padded = np.zeros((3, 6), '>u2')
    padded[:, :4] = a
    msg = Image(height=3, width=4, encoding='16UC1', is_bigendian=True, step=12)
    msg.data = array.array('B', padded.tobytes())
    np.testing.assert_array_equal(cv.image_to_array(msg), a)
    np.testing.assert_allclose(cv.image_to_depth_m(msg), a * 0.001, rtol=1e-6)


def test_bgr_and_mono_become_rgb():
    rgb = RNG.integers(0, 256, (2, 3, 3)).astype(np.uint8)
    bgr = cv.array_to_image(rgb[:, :, ::-1], 'bgr8', 'cam')
    np.testing.assert_array_equal(cv.image_to_rgb(bgr), rgb)
    mono = cv.array_to_image(rgb[:, :, 0], 'mono8', 'cam')
    assert cv.image_to_rgb(mono).shape == (2, 3, 3)


def test_depth_encodings_agree():
    d = np.array([[0.0, 1.234], [4.5, 0.0]], np.float32)
    f = cv.depth_m_to_image(d, '32FC1', 'cam')
    assert np.isnan(cv.image_to_array(f)[0, 0])
    np.testing.assert_allclose(cv.image_to_depth_m(f), d)
    mm = cv.depth_m_to_image(d, '16UC1', 'cam')
    np.testing.assert_allclose(cv.image_to_depth_m(mm), d, atol=5e-4)


@pytest.mark.parametrize('mutate, match', [
    (lambda m: setattr(m, 'encoding', 'yuv422'), 'wrong encoding'),
    (lambda m: setattr(m, 'data', array.array('B', bytes(m.data)[:-1])), 'truncated'),
    (lambda m: setattr(m, 'step', 3), 'step'),
    (lambda m: (setattr(m, 'height', 10 ** 6), setattr(m, 'width', 10 ** 6)), 'absurd'),
])
def test_image_bad_input(mutate, match):
    msg = cv.depth_m_to_image(np.ones((4, 4)), '32FC1', 'cam')
    mutate(msg)
    with pytest.raises(cv.ImageError, match=match):
        cv.image_to_depth_m(msg)


def test_unknown_encoding_is_an_image_error():
    with pytest.raises(cv.ImageError, match='unsupported'):
        cv.encoding_layout('16FC1')


# ---------------------------------------------------------------- CameraInfo

def test_camera_info_round_trip():
    intr = CameraIntrinsics.from_hfov(160, 120, 79.0)
    back = cv.camera_info_to_intrinsics(cv.intrinsics_to_camera_info(intr, 'cam'))
    assert back == intr


def test_camera_info_uncalibrated():
    with pytest.raises(cv.CameraInfoError, match='uncalibrated'):
        cv.camera_info_to_intrinsics(CameraInfo(width=4, height=4))
    msg = cv.intrinsics_to_camera_info(CameraIntrinsics(4, 4, 2, 2, 2, 2), 'cam')
    msg.k[2] = math.nan
    with pytest.raises(cv.CameraInfoError, match='finite'):
        cv.camera_info_to_intrinsics(msg)


# ---------------------------------------------------------------- OccupancyGrid

def test_grid_round_trip_and_row_order():
    geo = MapGeometry(3, 4, (-1.0, 2.5), 0.05)
    v = np.full((3, 4), -1, np.int8)
    v[0, 1] = 100  # row 0 = lowest y -> index 1 in data
    v[2, 3] = 37
    msg = cv.array_to_grid(v, geo, stamp=11)
    assert msg.data[1] == 100 and msg.data[2 * 4 + 3] == 37
    assert msg.info.origin.position.x == -1.0 and msg.info.width == 4
    back = cv.grid_to_arrays(msg)
    np.testing.assert_array_equal(back.values, v)
    assert back.geometry == geo
    # the cell at the world point of (row 0, col 1) holds 100
    x, y = geo.cell_to_world(0, 1)
    assert back.values[geo.world_to_cell(x, y)] == 100


@pytest.mark.parametrize('mutate, match', [
    (lambda m: setattr(m, 'data', array.array('b', [0] * 5)), 'cells'),
    (lambda m: setattr(m.info, 'resolution', 0.0), 'resolution'),
    (lambda m: setattr(m.info, 'width', 10 ** 8), 'absurd'),
    (lambda m: setattr(m.info.origin.orientation, 'z', 0.3), 'rotated'),
])
def test_grid_bad_input(mutate, match):
    msg = cv.array_to_grid(np.zeros((3, 4)), MapGeometry(3, 4))
    mutate(msg)
    with pytest.raises(cv.GridError, match=match):
        cv.grid_to_arrays(msg)


def test_grid_values_out_of_range():
    with pytest.raises(cv.GridError, match='-1..100'):
        cv.array_to_grid(np.full((2, 2), 101), MapGeometry(2, 2))


def test_probability_and_occupancy_values():
    np.testing.assert_array_equal(
        cv.probability_to_grid_values(np.array([[0.0, 0.504, 1.0, np.nan]])), [[0, 50, 100, -1]])
    cats = get_category_set('hm3d6')
    sm = SemanticMap.empty(MapGeometry(1, 3), cats)
    sm.data[0, 0, 0] = 1.0
    sm.data[1, 0, 1] = 1.0
    np.testing.assert_array_equal(cv.semantic_to_occupancy(sm), [[0, 100, -1]])


# ---------------------------------------------------------------- semantic map

def test_semantic_map_image_round_trip_and_layout():
    cats = get_category_set('hm3d6')
    geo = MapGeometry(3, 5, (0.5, -0.5), 0.05)
    sm = SemanticMap(RNG.random((8, 3, 5)).astype(np.float32), geo, cats)
    msg = cv.semantic_map_to_image(sm, stamp=3)
    assert msg.encoding == '32FC8' and msg.height == 3 and msg.width == 5
    flat = np.frombuffer(bytes(msg.data), '<f4')
    r, c, ch = 2, 1, 5
    assert flat[(r * 5 + c) * 8 + ch] == sm.data[ch, r, c]
    back = cv.image_to_semantic_map(msg, geo, cats)
    np.testing.assert_array_equal(back.data, sm.data)


def test_semantic_map_8bit_round_trip_within_half_a_step():
    cats = get_category_set('hm3d6')
    geo = MapGeometry(37, 5, (0.5, -0.5), 0.05)        # more rows than one copy block
    data = RNG.random((8, 37, 5)).astype(np.float32)
    data[0, 0, 0], data[1, 0, 0], data[2, 0, 0] = 0.0, 1.0, 1.7     # 1.7: clipped to 1
    data[3, 0, 0], data[4, 0, 0] = -0.2, np.nan                       # clipped, NaN -> 0
    sm = SemanticMap(data, geo, cats)
    msg = cv.semantic_map_to_image(sm, 'odom', 3, kind='8UC')
    assert msg.encoding == '8UC8' and msg.step == 5 * 8 and len(msg.data) == 37 * 5 * 8
    flat = np.frombuffer(bytes(msg.data), np.uint8)
    r, c, ch = 20, 1, 5
    assert flat[(r * 5 + c) * 8 + ch] == round(float(data[ch, r, c]) * 255)
    back = cv.image_to_semantic_map(msg, geo, cats)
    assert back.data.dtype == np.float32
    err = np.abs(back.data - np.clip(np.nan_to_num(data), 0, 1))
    assert err.max() <= 0.5 / 255 + 1e-6
    assert list(back.data[:5, 0, 0]) == [0.0, 1.0, 1.0, 0.0, 0.0]
    with pytest.raises(cv.GridError, match="kind must be one of"):
        cv.semantic_map_to_image(sm, kind='16UC')


def test_semantic_encoding_check_names_both_encodings():
    cats = get_category_set('mp3d21')
    cv.check_semantic_encoding('8UC23', cats)
    cv.check_semantic_encoding('32FC23', cats)
    for bad in ('32FC5', '8UC8', '16UC23', 'rgb8'):
        with pytest.raises(cv.GridError, match="expected 8UC23 or 32FC23 for mp3d21"):
            cv.check_semantic_encoding(bad, cats)


def test_semantic_map_wrong_channels_or_size():
    cats = get_category_set('hm3d6')
    sm = SemanticMap.empty(MapGeometry(3, 5), cats)
    msg = cv.semantic_map_to_image(sm)
    with pytest.raises(cv.GridError, match='32FC23'):
        cv.image_to_semantic_map(msg, MapGeometry(3, 5), get_category_set('mp3d21'))
    with pytest.raises(cv.GridError, match='geometry'):
        cv.image_to_semantic_map(msg, MapGeometry(4, 5), cats)
    sm.data[0, 0, 0] = np.nan
    with pytest.raises(cv.GridError, match='NaN'):
        cv.image_to_semantic_map(cv.semantic_map_to_image(sm), MapGeometry(3, 5), cats)


# ---------------------------------------------------------------- poses and paths

def test_pose_matrix_round_trip():
    t = camera_pose_from_base(Pose2D(1.0, -2.0, 2.5), 0.88, 0.3)
    back = cv.pose_to_matrix(cv.matrix_to_pose(t))
    np.testing.assert_allclose(back, t, atol=1e-12)


@pytest.mark.parametrize('yaw', [0.0, 1.0, -3.0, math.pi])
def test_pose2d_odometry_round_trip(yaw):
    p = Pose2D(0.5, 1.5, yaw)
    o = cv.pose2d_to_odometry(p, stamp=9)
    assert o.header.frame_id == 'odom' and o.child_frame_id == 'base_link'
    back = cv.odometry_to_pose2d(o)
    assert back.x == p.x and back.y == p.y
    assert abs(math.remainder(back.yaw - yaw, 2 * math.pi)) < 1e-12
    ps = cv.pose2d_to_pose_stamped(p)
    assert cv.pose_to_pose2d(ps.pose).x == 0.5


def test_bad_pose():
    zero = Pose()
    zero.orientation.w = 0.0
    with pytest.raises(cv.PoseError, match='zero quaternion'):
        cv.pose_to_pose2d(zero)
    p = Pose()
    p.position.x = math.nan
    with pytest.raises(cv.PoseError, match='finite'):
        cv.pose_to_matrix(p)


def test_path_round_trip_with_headings():
    xy = np.array([[0, 0], [1, 0], [1, 1]], float)
    msg = cv.xy_to_path(xy, stamp=4)
    np.testing.assert_array_equal(cv.path_to_xy(msg), xy)
    yaws = [cv.pose_to_pose2d(p.pose).yaw for p in msg.poses]
    np.testing.assert_allclose(yaws, [0, math.pi / 2, math.pi / 2], atol=1e-12)
    assert all(p.header.frame_id == 'map' for p in msg.poses)


def test_check_frame():
    cv.check_frame('map', ('map', 'odom'), 'odom')
    with pytest.raises(cv.FrameError, match="'world'"):
        cv.check_frame('world', ('map',), 'cloud')


def test_occupancy_msg_data_type():
    # the fast path leaves an int8 array.array behind
    msg = cv.array_to_grid(np.zeros((2, 2)), MapGeometry(2, 2))
    assert isinstance(msg, OccupancyGrid) and msg.data.typecode == 'b'


def test_path_headings_match_the_pose_by_pose_rule():
    """Each pose heads to the next point; a repeated point keeps the heading before it."""
    rng = np.random.default_rng(5)
    xy = np.round(rng.normal(size=(40, 2)), 1)
    xy[[3, 4, 10, 20, 21, 22, 39]] = xy[[2, 3, 9, 19, 20, 21, 38]]     # repeats
    xy[0:2] = xy[0]                                   # a repeat before any move: heading 0
    msg = cv.xy_to_path(xy, 'odom', stamp=7)
    expect, yaw = [], 0.0
    for i in range(len(xy)):
        if i + 1 < len(xy) and (xy[i + 1] != xy[i]).any():
            yaw = math.atan2(*(xy[i + 1] - xy[i])[::-1])
        expect.append(yaw)
    got = [cv.pose_to_pose2d(p.pose).yaw for p in msg.poses]
    np.testing.assert_allclose(got, expect, atol=1e-12)
    np.testing.assert_array_equal(cv.path_to_xy(msg), xy)
    assert all(p.header.frame_id == 'odom' and p.header.stamp == msg.header.stamp
               for p in msg.poses)
    assert len(cv.xy_to_path(np.zeros((0, 2))).poses) == 0
    assert len(cv.xy_to_path([[1.0, 2.0]]).poses) == 1
