"""SR, SPL, DTS and their intervals on hand-made episode records."""

import math

import pytest

from goal_core.eval.metrics import (bootstrap_ci, dts, per_category_sr, spl, spl_term,
                                    success_rate, summarize, timing_breakdown)
from goal_core.eval.records import EpisodeRecord


def rec(eid, success, l_star, l, d, target='chair', steps=10, timings=None):
    return EpisodeRecord(eid, 0, target, 'p', 'gt2d', success, success, 0.0, l_star, l, d, steps,
                         timings_s=timings or {})


RECORDS = [
    rec('a', True, 4.0, 8.0, 0.0),     # SPL 0.5
    rec('b', True, 3.0, 3.0, 0.0),     # SPL 1.0
    rec('c', False, 5.0, 12.0, 2.5),   # SPL 0
    rec('d', True, 6.0, 4.0, 0.0, target='bed'),  # l < l* (cut a corner): SPL 1.0
]


def test_success_rate_spl_dts_by_hand():
    assert success_rate(RECORDS) == pytest.approx(0.75)
    assert spl(RECORDS) == pytest.approx((0.5 + 1.0 + 0.0 + 1.0) / 4)
    assert dts(RECORDS) == pytest.approx(2.5 / 4)


def test_spl_term_edge_cases():
    assert spl_term(False, 3.0, 3.0) == 0.0
    assert spl_term(True, 0.0, 0.0) == 1.0
    assert spl_term(True, 2.0, 10.0) == pytest.approx(0.2)


def test_unreachable_end_counts_as_start_distance():
    assert dts([rec('x', False, 5.0, 1.0, math.inf)]) == pytest.approx(5.0)


def test_bootstrap_ci_contains_mean_and_shrinks_with_n():
    small = bootstrap_ci([1, 0] * 5)
    big = bootstrap_ci([1, 0] * 500)
    assert small.low <= 0.5 <= small.high and big.low <= 0.5 <= big.high
    assert (big.high - big.low) < (small.high - small.low)
    assert bootstrap_ci([1.0] * 7).low == 1.0
    assert math.isnan(bootstrap_ci([]).value)


def test_summary_and_breakdowns():
    s = summarize(RECORDS)
    assert s.n == 4 and s.sr.value == pytest.approx(0.75) and s.spl.value == pytest.approx(0.625)
    assert per_category_sr(RECORDS) == {'bed': (1.0, 1), 'chair': (pytest.approx(2 / 3), 3)}
    t = timing_breakdown([rec('a', True, 1, 1, 0, steps=10, timings={'render': 1.0}),
                          rec('b', True, 1, 1, 0, steps=30, timings={'render': 1.0,
                                                                     'planning': 2.0})])
    assert t == {'planning': pytest.approx(0.05), 'render': pytest.approx(0.05)}


def test_record_round_trip_with_infinite_distance(tmp_path):
    from goal_core.eval.records import load_records, save_record
    r = rec('ep/1', False, 3.0, 1.0, math.inf)
    save_record(tmp_path, r)
    back = load_records(tmp_path)
    assert len(back) == 1 and back[0].episode_id == 'ep/1' and math.isinf(back[0].dts_m)
