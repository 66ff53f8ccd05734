"""reserve_rows: doubling row buffers keep their rows and fill the rest."""

import numpy as np

from goal_core.rows import reserve_rows


class Rows:
    def __init__(self):
        self.a = np.arange(6, dtype=np.int64).reshape(3, 2)
        self.b = np.array([7, 8, 9], np.int16)
        self.none = None


def test_buffers_grow_by_doubling_keep_their_used_rows_and_fill_the_rest():
    r = Rows()
    reserve_rows(r, ('a', 'b', 'none'), 2, 3)          # long enough: untouched
    assert len(r.a) == 3 and r.none is None
    reserve_rows(r, ('a', 'b', 'none'), 2, 5, fills={'b': -1}, minimum=4)
    assert r.a.shape == (6, 2) and r.a.dtype == np.int64 and r.b.dtype == np.int16
    np.testing.assert_array_equal(r.a[:2], [[0, 1], [2, 3]])
    assert (r.a[2:] == 0).all()                          # rows past n_used are not kept
    np.testing.assert_array_equal(r.b, [7, 8, -1, -1, -1, -1])
    reserve_rows(r, ('a', 'b'), 6, 7, minimum=1)
    assert len(r.a) == len(r.b) == 12
