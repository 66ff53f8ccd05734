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


def test_success_within_k_steps_and_first_sighting():
    from goal_core.eval.metrics import first_sighting, success_within
    recs = [rec('a', True, 4, 5, 0, steps=80), rec('b', True, 4, 5, 0, steps=250),
            rec('c', False, 4, 5, 2, steps=500), rec('d', True, 4, 5, 0, steps=300)]
    recs[0].first_seen_step, recs[1].first_seen_step, recs[3].first_seen_step = 60, 200, 100
    assert success_within(recs, 100) == pytest.approx(0.25)
    assert success_within(recs, 200) == pytest.approx(0.25)
    assert success_within(recs, 300) == pytest.approx(0.75)
    assert success_within(recs, 500) == pytest.approx(0.75)
    assert first_sighting(recs) == (pytest.approx(100.0), pytest.approx(0.75))


def test_paired_bootstrap_of_a_difference():
    import numpy as np
    from goal_core.eval.metrics import paired_difference, paired_vs
    a = [1, 1, 0, 1, 1, 0, 1, 1]
    b = [0, 1, 0, 1, 0, 0, 1, 1]
    est = paired_difference(a, b, n_boot=4000)
    assert est.value == pytest.approx(0.25)
    assert 0.0 <= est.low < 0.25 < est.high <= 1.0   # a is never worse: no pair below 0
    same = paired_difference(a, a)
    assert same.value == same.low == same.high == 0.0
    # Correlated pairs: the paired CI is narrower than the difference of marginal CIs.
    rng = np.random.default_rng(0)
    base = rng.random(300)
    x, y = base + 0.05, base + 0.01 * rng.standard_normal(300)
    paired = paired_difference(x, y)
    mx, my = bootstrap_ci(x), bootstrap_ci(y)
    assert paired.low > 0 and (paired.high - paired.low) < (mx.high - mx.low) / 3
    assert my.high > mx.low  # the marginal intervals overlap
    with pytest.raises(ValueError, match='length'):
        paired_difference([1, 0], [1])
    # paired_vs matches episodes by id and ignores unpaired ones.
    ra = [rec('e1', True, 4, 4, 0), rec('e2', True, 4, 8, 0), rec('e3', True, 4, 4, 0)]
    rb = [rec('e2', False, 4, 4, 1), rec('e1', True, 4, 4, 0)]
    assert paired_vs(ra, rb, 'sr').value == pytest.approx(0.5)
    assert paired_vs(ra, rb, 'spl').value == pytest.approx((0 + 0.5) / 2)
