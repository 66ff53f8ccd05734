"""goal/map + goal/semantic_map/objects: the semantic map as a grid and sparse object cells."""

import numpy as np
import pytest

from goal_core.categories import get_category_set
from goal_core.maps import MapGeometry, SemanticMap
from goal_ros import convert as cv

CATS = get_category_set()


def _map(geo=MapGeometry(30, 40, (-1.0, 2.0), 0.05)):
    sm = SemanticMap.empty(geo, CATS)
    sm.data[0, 5:25, 5:35] = 1.0
    sm.data[0, 10, 10] = 0.0
    sm.data[1, 10, 10] = 1.0                         # an obstacle inside the free area
    sm.category('sofa')[12:15, 20:24] = 0.75
    sm.category('cushion')[13, 21] = 0.2             # a cushion on the sofa: two channels
    sm.category('tv_monitor')[29, 39] = 1.0           # the last cell
    sm.category('chair')[0, 0] = 0.5                  # the first cell, on unknown ground
    return sm


def test_grid_plus_object_cells_are_the_whole_map_losslessly():
    sm = _map()
    cells = cv.semantic_to_object_cells(sm, 'odom', 7)
    assert cells.header.frame_id == 'odom' and cells.header.stamp.nanosec == 7
    assert cells.width * cells.height == 12 + 1 + 1 + 1     # one point per (cell, category)
    assert [f.name for f in cells.fields] == ['x', 'y', 'z', 'channel', 'value']
    grid = cv.grid_to_arrays(cv.array_to_grid(cv.semantic_to_occupancy(sm), sm.geometry))
    back = cv.SemanticCells(cells, grid.values, grid.geometry, CATS)
    assert len(back) == 15
    assert np.array_equal(back.semantic_map().data, sm.data)      # float values: lossless
    assert np.array_equal(back.category('cushion'), sm.category('cushion'))
    assert np.array_equal(back.objects_max(), sm.objects.max(axis=0))
    assert np.array_equal(back.channel(1), sm.obstacle)


def test_points_lie_at_the_cell_centres_with_their_channel():
    sm = _map()
    arr = cv.cloud_to_array(cv.semantic_to_object_cells(sm))
    tv = arr[arr['channel'] == CATS.channel('tv_monitor')]
    assert len(tv) == 1
    x, y = sm.geometry.cell_to_world(29, 39)
    assert tv['x'][0] == pytest.approx(x) and tv['y'][0] == pytest.approx(y) and tv['z'][0] == 0
    assert tv['value'][0] == 1.0


def test_an_empty_object_map_is_an_empty_cloud():
    geo = MapGeometry(4, 5)
    sm = SemanticMap.empty(geo, CATS)
    sm.data[0] = 1.0
    cells = cv.semantic_to_object_cells(sm)
    assert cells.width * cells.height == 0
    back = cv.SemanticCells(cells, np.zeros(geo.shape, np.int8), geo, CATS).semantic_map()
    assert np.array_equal(back.data, sm.data)


def test_a_third_party_grid_reads_as_the_planner_reads_it():
    """Grid values other than 0/100: obstacle from 50 up, free below, -1 unknown."""
    geo = MapGeometry(1, 4)
    values = np.array([[-1, 0, 49, 50]], np.int8)
    cells = cv.semantic_to_object_cells(SemanticMap.empty(geo, CATS))
    view = cv.SemanticCells(cells, values, geo, CATS)
    assert view.channel(0).tolist() == [[0, 1, 1, 0]]
    assert view.channel(1).tolist() == [[0, 0, 0, 1]]


def _cells(**changes):
    arr = cv.cloud_to_array(cv.semantic_to_object_cells(_map())).copy()
    for name, value in changes.items():
        arr[name][0] = value
    return cv.array_to_cloud(arr, 'map')


@pytest.mark.parametrize('cells, match', [
    (_cells(channel=1), 'channel 1 is no category channel'),
    (_cells(channel=23), 'channel 23 is no category channel'),
    (_cells(value=1.5), r'in \[0, 1\]'),
    (_cells(value=np.nan), 'finite'),
    (_cells(x=np.inf), 'NaN or inf'),
])
def test_bad_cells_are_refused_not_clipped(cells, match):
    with pytest.raises(cv.GridError, match=match):
        cv.object_cells(cells, CATS)


def test_cells_outside_the_grid_of_their_stamp_and_missing_fields_are_refused():
    sm = _map()
    cells = cv.semantic_to_object_cells(sm)
    smaller = MapGeometry(20, 40, (-1.0, 2.0), 0.05)      # the tv cell (row 29) is outside
    with pytest.raises(cv.GridError, match='1 of 15 cells lie outside'):
        cv.SemanticCells(cells, np.zeros(smaller.shape, np.int8), smaller, CATS)
    bare = cv.arrays_to_cloud(np.zeros((3, 3)), 'map')
    with pytest.raises(cv.GridError, match='no field channel, value'):
        cv.object_cells(bare, CATS)
    with pytest.raises(cv.GridError, match='do not match'):
        cv.SemanticCells(cells, np.zeros((2, 2), np.int8), sm.geometry, CATS)


def test_semantic_view_reads_either_transport():
    sm = _map()
    grid = cv.grid_to_arrays(cv.array_to_grid(cv.semantic_to_occupancy(sm), sm.geometry))
    for sem in (cv.semantic_to_object_cells(sm), cv.semantic_map_to_image(sm)):
        view = cv.semantic_view(sem, grid.values, grid.geometry, CATS)
        assert np.array_equal(view.category('sofa'), sm.category('sofa'))
        assert np.array_equal(view.semantic_map().data, sm.data)
    with pytest.raises(ValueError, match='semantic_input must be one of objects, image'):
        cv.check_semantic_input('dense')


def test_object_cells_are_a_small_fraction_of_the_dense_image():
    geo = MapGeometry(369, 633)
    sm = SemanticMap.empty(geo, CATS)
    rng = np.random.default_rng(0)
    idx = rng.choice(sm.objects.size, 5000, replace=False)
    sm.objects.reshape(-1)[idx] = 1.0                 # 5,000 object cells: a busy house
    dense = cv.semantic_map_to_image(sm, kind='8UC')
    cells = cv.semantic_to_object_cells(sm)
    assert len(dense.data) == 369 * 633 * 23
    assert len(cells.data) == 5000 * 20 and len(cells.data) < len(dense.data) / 50


def test_the_wire_format_reads_back_with_plain_numpy():
    """The recipe of msgs_doc/README.md (no goal_ros): grid + object cells -> the map."""
    sm = _map()
    objects = cv.semantic_to_object_cells(sm, 'map', 3)
    grid = cv.array_to_grid(cv.semantic_to_occupancy(sm), sm.geometry, 'map', 3)
    cells = np.frombuffer(bytes(objects.data), np.dtype(
        {'names': ['x', 'y', 'z', 'channel', 'value'],
         'formats': ['<f4', '<f4', '<f4', '<u2', '<f4'], 'offsets': [0, 4, 8, 12, 16],
         'itemsize': objects.point_step}))
    info = grid.info
    col = np.floor((cells['x'] - info.origin.position.x) / info.resolution).astype(int)
    row = np.floor((cells['y'] - info.origin.position.y) / info.resolution).astype(int)
    data = np.zeros((23, info.height, info.width), np.float32)
    values = np.asarray(grid.data, np.int8).reshape(info.height, info.width)
    data[0] = (values >= 0) & (values < 50)
    data[1] = values >= 50
    data[cells['channel'], row, col] = cells['value']
    assert np.array_equal(data, sm.data)
