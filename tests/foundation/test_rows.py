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


def _rss_anon_mib() -> float:
    with open('/proc/self/status') as fh:
        for line in fh:
            if line.startswith('RssAnon:'):
                return int(line.split()[1]) / 1024
    raise AssertionError('no RssAnon in /proc/self/status')


def test_grown_buffers_live_in_their_own_maps_and_go_back_when_freed():
    """A buffer grown past MAPPED_MIN_BYTES is a zero-filled anonymous map: it is resident
    only where written, and its pages return to the system as soon as it is dropped (a
    buffer from malloc's heap may stay resident: the heap shrinks from the top only)."""
    import mmap
    from goal_core.rows import MAPPED_MIN_BYTES, mapped_zeros

    r = Rows()
    reserve_rows(r, ('a', 'b'), 3, 5, fills={'b': -1}, minimum=4 << 20)   # 4 Mi rows
    assert isinstance(r.a.base, mmap.mmap) and r.a.flags.writeable
    np.testing.assert_array_equal(r.a[:3], np.arange(6).reshape(3, 2))
    assert (r.a[3:] == 0).all() and (r.b[3:] == -1).all() and r.b[:3].tolist() == [7, 8, 9]
    small = mapped_zeros((MAPPED_MIN_BYTES // 8 - 1,), np.int64)
    assert small.base is None and not small.any()          # small ones stay on the heap
    before = _rss_anon_mib()
    big = mapped_zeros((64 << 20,), np.uint8)               # 64 MiB, untouched
    assert _rss_anon_mib() - before < 8
    big[:] = 1
    assert _rss_anon_mib() - before > 56
    del big
    assert _rss_anon_mib() - before < 8
