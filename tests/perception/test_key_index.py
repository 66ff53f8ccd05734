"""KeyIndex and RowIndex: the growable hash indexes under the voxel map and the ROS cloud
store."""

import numpy as np

from goal_core.perception.voxel_map import KeyIndex, RowIndex


def test_key_index_grows_and_finds_every_key():
    rng = np.random.default_rng(0)
    keys = np.unique(rng.integers(0, 2 ** 62, 20_000))
    rng.shuffle(keys)
    index = KeyIndex(16)
    start = index.capacity
    for part in np.array_split(np.arange(len(keys)), 7):     # batches, as frames arrive
        index.insert_absent(keys[part], part + 1000)
    assert index.capacity >= len(keys) > start and index.size == len(keys)
    np.testing.assert_array_equal(index.lookup(keys), np.arange(len(keys)) + 1000)
    absent = np.setdiff1d(rng.integers(0, 2 ** 62, 500), keys)
    assert (index.lookup(absent) == -1).all()
    # keys that hash to the same slot probe to distinct slots, in one batch
    small = KeyIndex(4)
    pool = np.arange(1, 200, dtype=np.int64)
    slots = small._slots(pool)
    same = pool[slots == np.bincount(slots).argmax()][:5]
    assert len(same) == 5 and len(set(small._slots(same).tolist())) == 1
    small.insert_absent(same, np.arange(5))
    np.testing.assert_array_equal(small.lookup(same[::-1]), np.arange(5)[::-1])
    index.clear()
    assert index.size == 0 and (index.lookup(keys[:10]) == -1).all()


def test_voxel_map_index_follows_the_voxels_not_max_voxels():
    from goal_core.perception.voxel_map import VoxelHashMap
    vox = VoxelHashMap(0.05, max_voxels=1_500_000)
    assert vox._index.capacity <= 8192          # not 1.5 M keys reserved up front
    rng = np.random.default_rng(1)
    cells = np.unique(rng.integers(-400, 400, (30_000, 3)), axis=0)
    pts = (cells + 0.5) * 0.05
    for k, part in enumerate(np.array_split(np.arange(len(pts)), 5)):
        vox.merge(pts[part], np.full((len(part), 3), 100.0), k)
    assert vox.n == len(cells)
    assert len(cells) <= vox._index.capacity < 4 * len(cells)
    rows = vox.lookup(vox.keys[:vox.n])
    np.testing.assert_array_equal(rows, np.arange(vox.n))
    from goal_core.perception.voxel_map import pack_keys
    found = vox.lookup(pack_keys(np.floor(pts / 0.05).astype(np.int64)))
    assert (found >= 0).all() and len(np.unique(found)) == len(pts)
    np.testing.assert_allclose(vox.xyz[found], pts, atol=1e-6)   # each point its own voxel


def test_row_index_finds_the_rows_of_an_external_key_column_as_it_grows():
    rng = np.random.default_rng(3)
    keys = np.unique(rng.integers(0, 2 ** 62, 20_000))
    rng.shuffle(keys)
    column = np.zeros(len(keys), np.int64)            # the caller's key per row
    index = RowIndex(16)
    start = index.capacity
    for part in np.array_split(np.arange(len(keys)), 7):
        column[part] = keys[part]                     # written before the rows go in
        index.insert_absent(part, column)
    assert index.capacity >= len(keys) > start and index.size == len(keys)
    assert index._table.nbytes == 4 * 2 * index.capacity   # 4 bytes a slot
    np.testing.assert_array_equal(index.lookup(keys, column), np.arange(len(keys)))
    absent = np.setdiff1d(rng.integers(0, 2 ** 62, 500), keys)
    assert (index.lookup(absent, column) == -1).all()
    # colliding keys, one batch: distinct slots, each found
    small = RowIndex(4)
    pool = np.arange(1, 200, dtype=np.int64)
    slots = small._slots(pool)
    same = pool[slots == np.bincount(slots).argmax()][:5]
    assert len(same) == 5
    small.insert_absent(np.arange(5), same)
    np.testing.assert_array_equal(small.lookup(same[::-1], same), np.arange(5)[::-1])
    index.clear()
    assert index.size == 0 and (index.lookup(keys[:10], column) == -1).all()
