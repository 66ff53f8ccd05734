"""RawImage reads a serialized sensor_msgs/Image exactly as rclpy deserializes it."""

import numpy as np
import pytest
from rclpy.serialization import serialize_message
from sensor_msgs.msg import Image

from goal_core.categories import get_category_set
from goal_core.maps import MapGeometry, SemanticMap
from goal_ros import convert as cv
from goal_ros.convert.raw_image import parse_raw_image


def fields(m):
    return (m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id, m.height, m.width,
            m.encoding, m.is_bigendian, m.step, bytes(m.data))


def test_every_field_matches_across_alignments():
    rng = np.random.default_rng(0)
    for k in range(200):        # frame_id / encoding lengths move every later field
        m = Image(height=int(rng.integers(0, 9)), width=int(rng.integers(0, 2 ** 31)),
                  encoding=str(rng.choice(['rgb8', '32FC23', 'mono16', '8UC1', 'bgra8', ''])),
                  is_bigendian=int(rng.integers(0, 2)), step=int(rng.integers(0, 2 ** 32)))
        m.header.frame_id = 'f' * int(rng.integers(0, 12))
        m.header.stamp.sec = int(rng.integers(-2 ** 31, 2 ** 31))
        m.header.stamp.nanosec = int(rng.integers(0, 10 ** 9))
        m.data = bytes(rng.integers(0, 256, int(rng.integers(0, 50)), dtype=np.uint8))
        assert fields(parse_raw_image(serialize_message(m))) == fields(m), k


def test_semantic_map_converts_from_raw_bytes_without_a_copy():
    cats = get_category_set('mp3d21')
    geo = MapGeometry(30, 41, (1.0, -2.0), 0.05)
    sm = SemanticMap(np.random.default_rng(1).random((23, 30, 41), dtype=np.float32), geo, cats)
    raw = serialize_message(cv.semantic_map_to_image(sm, 'odom', 7_000_000_123))
    img = cv.as_image(raw)
    assert cv.stamp_to_ns(img.header.stamp) == 7_000_000_123 and img.header.frame_id == 'odom'
    assert img.data.obj is raw                                   # a view, not a copy
    assert np.array_equal(cv.image_to_semantic_map(img, geo, cats).data, sm.data)
    msg = Image()
    assert cv.as_image(msg) is msg


@pytest.mark.parametrize('cut', [0, 3, 10, 30, -1])
def test_truncated_or_foreign_bytes_are_refused(cut):
    raw = serialize_message(cv.array_to_image(np.zeros((4, 5), np.uint8), 'mono8', 'cam'))
    with pytest.raises(cv.ImageError):
        parse_raw_image(raw[:cut] if cut >= 0 else b'\x07' + raw[1:])
