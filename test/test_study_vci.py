"""VCI math, relevance marks, direction codes, headline, convergence drift — on known inputs."""
import math

import numpy as np
import pytest

from af_hemo_ros.analysis import statistics
from af_hemo_ros.analysis.variables import RESULT_KEYS, check_summary, series_hr_bpm
from af_hemo_ros.analysis.vci import (
    FALL_BOTH, FALL_SHR_RISE_HHR, RISE_BOTH, RISE_SHR_FALL_HHR, amplification, compute_vci, direction,
    directions, headline, is_relevant, vci_value,
)


def summary(value_of):
    """A summary with mean = value_of(key), sd = 1."""
    return {k: {'mean': float(value_of(k)), 'sd': 1.0} for k in RESULT_KEYS}


def make_af(shr_change, hhr_change, base=10.0):
    """AF results whose change from rest at grade g is shr_change[g] (SHR) / hhr_change[g] (HHR)."""
    af = {'SHR': {'1': summary(lambda k: base)}, 'HHR': {'1': summary(lambda k: base + 1)}}
    for g in ('4', '6', '8'):
        af['SHR'][g] = summary(lambda k: base + shr_change[g])
        af['HHR'][g] = summary(lambda k: base + 1 + hhr_change[g])
    return af


def test_vci_known_values():
    # SHR / HHR changes from rest: 4 METs +2 / +1, 6 METs -3 / +4 (mixed), 8 METs +1.2 / +1.2
    af = make_af({'4': 2.0, '6': -3.0, '8': 1.2}, {'4': 1.0, '6': 4.0, '8': 1.2})
    vci = compute_vci(af)
    dirs = directions(af)
    assert set(vci) == set(RESULT_KEYS)
    for k in RESULT_KEYS:
        assert vci[k]['4'] == pytest.approx(2.0)
        assert vci[k]['6'] == pytest.approx(0.75)        # |-3| / |4|: absolute, never negative
        assert vci[k]['8'] == pytest.approx(1.0)
        assert dirs[k] == {'4': RISE_BOTH, '6': FALL_SHR_RISE_HHR, '8': RISE_BOTH}


def test_vci_by_hand_from_constructed_means():
    """Each cell computed by hand from four means: |ex - rest|_SHR / |ex - rest|_HHR."""
    af = make_af({'4': 0.0, '6': 0.0, '8': 0.0}, {'4': 1.0, '6': 1.0, '8': 1.0})
    # SV: SHR 60 -> 72 (+12), HHR 55 -> 47 (-8): VCI 12/8 = 1.5, rises in SHR, falls in HHR
    af['SHR']['1']['SV']['mean'], af['SHR']['8']['SV']['mean'] = 60.0, 72.0
    af['HHR']['1']['SV']['mean'], af['HHR']['8']['SV']['mean'] = 55.0, 47.0
    # EF: SHR 56 -> 50 (-6), HHR 49 -> 39 (-10): VCI 0.6, falls in both
    af['SHR']['1']['EF']['mean'], af['SHR']['6']['EF']['mean'] = 56.0, 50.0
    af['HHR']['1']['EF']['mean'], af['HHR']['6']['EF']['mean'] = 49.0, 39.0
    # CO: SHR 4.9 -> 4.5 (-0.4), HHR 5.6 -> 6.1 (+0.5): VCI 0.8, falls in SHR, rises in HHR
    af['SHR']['1']['CO']['mean'], af['SHR']['4']['CO']['mean'] = 4.9, 4.5
    af['HHR']['1']['CO']['mean'], af['HHR']['4']['CO']['mean'] = 5.6, 6.1
    # P_pvn: both rise, SHR by 1.6 and HHR by 2.0: 0.8
    af['SHR']['1']['P_pvn']['mean'], af['SHR']['8']['P_pvn']['mean'] = 10.5, 12.1
    af['HHR']['1']['P_pvn']['mean'], af['HHR']['8']['P_pvn']['mean'] = 10.3, 12.3
    vci, dirs = compute_vci(af), directions(af)
    assert vci['SV']['8'] == pytest.approx(12.0 / 8.0) and dirs['SV']['8'] == 'up/down'
    assert vci['EF']['6'] == pytest.approx(6.0 / 10.0) and dirs['EF']['6'] == 'down'
    assert vci['CO']['4'] == pytest.approx(0.4 / 0.5) and dirs['CO']['4'] == 'down/up'
    assert vci['P_pvn']['8'] == pytest.approx(1.6 / 2.0) and dirs['P_pvn']['8'] == 'up'
    assert is_relevant(vci['SV']['8']) and is_relevant(vci['EF']['6']) and is_relevant(vci['CO']['4'])
    # no SHR change, HHR change 1: VCI 0 (defined, relevant), direction flat/up
    assert vci['TTI_min']['4'] == 0.0 and dirs['TTI_min']['4'] == 'flat/up'
    assert all(v >= 0 for k in RESULT_KEYS for v in vci[k].values() if math.isfinite(v))


def test_amplification_by_hand_and_as_a_bound():
    af = make_af({'4': 2.0, '6': 0.01, '8': 0.0}, {'4': 1.0, '6': 1.0, '8': 1.0})
    # 4 METs: SHR 10 -> 12 (20 / 2 = 11), HHR 11 -> 12 (23 / 1 = 23)
    assert amplification(af, 'SV', '4') == pytest.approx(22.0 / 2.0 + 23.0 / 1.0)
    # 6 METs: a 0.01 change on 10 is ill conditioned: (10 + 10.01) / 0.01 + 23
    assert amplification(af, 'SV', '6') == pytest.approx(20.01 / 0.01 + 23.0)
    assert amplification(af, 'SV', '8') == math.inf          # no SHR change at all
    # every mean off by at most e (relative): the VCI moves by at most VCI * e * amplification
    e = 1e-4
    rng = np.random.default_rng(2)
    for _ in range(20):
        moved = {s: {m: {k: {'mean': v['mean'] * (1 + e * rng.uniform(-1, 1)), 'sd': 1.0}
                         for k, v in run.items()} for m, run in series.items()} for s, series in af.items()}
        a, b = compute_vci(af)['SV'], compute_vci(moved)['SV']
        for g in ('4', '6'):
            assert abs(b[g] - a[g]) <= a[g] * e * amplification(af, 'SV', g) * 1.01


def test_vci_per_variable_and_zero_denominator():
    af = make_af({'4': 1.0, '6': 1.0, '8': 1.0}, {'4': 1.0, '6': 1.0, '8': 1.0})
    af['SHR']['8']['CO']['mean'] = af['SHR']['1']['CO']['mean'] + 3.0
    af['HHR']['8']['CO']['mean'] = af['HHR']['1']['CO']['mean'] + 2.0
    af['HHR']['4']['EF']['mean'] = af['HHR']['1']['EF']['mean']      # no HHR change: undefined
    # an HHR change at the last digits of the mean (1e-12 relative) is no change either
    af['HHR']['6']['SV']['mean'] = af['HHR']['1']['SV']['mean'] * (1 + 1e-12)
    vci, dirs = compute_vci(af), directions(af)
    assert vci['CO']['8'] == pytest.approx(1.5)
    assert vci['SW_min']['8'] == pytest.approx(1.0)
    assert math.isnan(vci['EF']['4']) and dirs['EF']['4'] == 'up/flat'
    assert math.isnan(vci['SV']['6']) and not is_relevant(vci['SV']['6'])
    assert vci_value(1.0, 0.0) != vci_value(1.0, 0.0)       # NaN
    assert math.isnan(vci_value(math.nan, 1.0))
    assert vci_value(-2.0, 4.0) == 0.5
    assert math.isnan(vci_value(1.0, 1e-9, scale_hhr=100.0))  # 1e-11 relative: numerically zero
    assert vci_value(1.0, 1e-3, scale_hhr=100.0) == pytest.approx(1000.0)


def test_missing_runs_are_rejected():
    af = make_af({'4': 1, '6': 1, '8': 1}, {'4': 1, '6': 1, '8': 1})
    del af['HHR']['6']
    with pytest.raises(ValueError, match='6-MET'):
        compute_vci(af)
    with pytest.raises(ValueError, match='SHR'):
        compute_vci({'HHR': af['HHR']})


@pytest.mark.parametrize('value, relevant', [
    (1.15, True), (1.1499, False), (0.85, True), (0.8501, False), (1.0, False), (0.0, True),
    (3.0, True), (math.nan, False), (None, False)])
def test_relevance(value, relevant):
    assert is_relevant(value) is relevant


def test_direction_codes():
    assert direction(1.0, 2.0) == RISE_BOTH == 'up'
    assert direction(-1.0, -2.0) == FALL_BOTH == 'down'
    assert direction(1.0, -2.0) == RISE_SHR_FALL_HHR == 'up/down'
    assert direction(-1.0, 2.0) == FALL_SHR_RISE_HHR == 'down/up'
    assert direction(0.0, 2.0) == 'flat/up'
    assert direction(0.0, 0.0) == 'flat'
    assert direction(1e-9, 1.0, scale_shr=10.0) == 'flat/up'
    af = make_af({'4': 2.0, '6': -3.0, '8': 1.0}, {'4': 1.0, '6': 4.0, '8': -1.0})
    d = directions(af)
    assert d['CO'] == {'4': RISE_BOTH, '6': FALL_SHR_RISE_HHR, '8': RISE_SHR_FALL_HHR}


def test_headline_lists_relevant_variables():
    af = make_af({'4': 1.0, '6': 1.0, '8': 1.0}, {'4': 1.0, '6': 1.0, '8': 1.0})
    for g in ('4', '6', '8'):
        af['SHR'][g]['P_pvn']['mean'] = af['SHR']['1']['P_pvn']['mean'] + 2.0   # VCI 2
        af['SHR'][g]['CO']['mean'] = af['SHR']['1']['CO']['mean'] + 0.5         # VCI 0.5
    af['SHR']['8']['SV']['mean'] = af['SHR']['1']['SV']['mean'] - 1.0           # VCI 1, down/up
    lines = headline(compute_vci(af), directions(af))
    text = '\n'.join(lines)
    assert '8 METs: changes more with the slower resting HR (VCI >= 1.15): P_pvn (mean) (2.00, up)' in text
    assert '8 METs: changes more with the higher resting HR (VCI <= 0.85): CO (0.50, up)' in text
    assert '8 METs: moves in opposite directions in SHR and HHR: SV (1.00, down/up)' in text
    assert lines[-1] == ('At all three grades: more with the slower resting HR: P_pvn (mean); '
                         'more with the higher resting HR: CO')
    assert 'opposite' not in '\n'.join(headline(compute_vci(af)))     # no directions given


def test_protocol_heart_rates():
    assert [series_hr_bpm('SHR', m) for m in '1468'] == [70, 90, 110, 130]
    assert [series_hr_bpm('HHR', m) for m in '1468'] == [100, 120, 140, 160]
    assert [series_hr_bpm('SR', m) for m in '1468'] == [70, 90, 110, 130]


def test_variables_are_the_models_result_keys_with_a_label_each():
    from af_hemo_ros.analysis import variables
    from af_hemo_ros.model.metrics import RESULT_UNITS
    assert set(variables._LABELS) == set(RESULT_KEYS)
    assert [v.key for v in variables.VARIABLES] == list(RESULT_KEYS)
    assert variables.BY_KEY['CO'].unit == RESULT_UNITS['CO'] == 'l/min'
    assert [k for k in RESULT_KEYS if variables.BY_KEY[k].sd_kind == 'signal'] == ['P_sas', 'P_pas', 'P_pvn']


def test_check_summary():
    check_summary(summary(lambda k: 1.0))
    bad = summary(lambda k: 1.0)
    del bad['CO']
    with pytest.raises(ValueError, match='CO'):
        check_summary(bad)


def test_half_split_drift():
    n = 100
    metrics = {'x': np.r_[np.full(n // 2, 1.0), np.full(n // 2, 1.1)]}

    def fake_summarize(m):
        mean = float(np.mean(m['x']))
        return {k: {'mean': mean, 'sd': 0.0} for k in RESULT_KEYS}

    drift = statistics.half_split_drift(metrics, fake_summarize)
    assert drift['CO'] == pytest.approx(100 * 0.1 / 1.05)
    assert statistics.worst_drift(drift)[1] == pytest.approx(100 * 0.1 / 1.05)
    with pytest.raises(ValueError, match='at least 4 beats'):
        statistics.half_split_drift({'x': np.ones(3)}, fake_summarize)
    structured = np.zeros(10, dtype=[('a', float)])
    assert len(statistics.slice_beats(structured, 0, 5)) == 5
    assert statistics.n_beats(structured) == 10


def test_replicate_spread_and_protocol_specs():
    from af_hemo_ros.analysis.protocol import assemble, protocol_specs, replicate_spread
    from af_hemo_ros.analysis.runner import RunResult
    from af_hemo_ros.analysis.tables import vci_spread_table

    specs = protocol_specs(beats=100, warmup=10, seed=7, replicates=3)
    assert len(specs) == 12 + 2 * 8
    assert [s.hr_bpm for s in specs[4:12]] == [70, 90, 110, 130, 100, 120, 140, 160]
    assert {s.seed for s in specs if s.rhythm == 'af'} == {7, 8, 9}
    assert all(s.rhythm == 'sinus' and s.seed == 7 for s in specs[:4])
    # fake results: the SHR change from rest = (seed - 6) x the HHR change, so VCI = 1, 2, 3
    results = []
    for s in specs:
        met = float(s.met)
        scale = (s.seed - 6) if s.name.startswith('SHR') else 1.0
        value = 10.0 + scale * (met - 1.0)
        results.append(RunResult(s, {k: {'mean': value, 'sd': 0.0} for k in RESULT_KEYS},
                                 {k: 0.0 for k in RESULT_KEYS}, 0.1, 110, 0.8))
    data = assemble(results)
    assert data['vci']['CO'] == {'4': pytest.approx(1.0), '6': pytest.approx(1.0), '8': pytest.approx(1.0)}
    spread = replicate_spread(results, 3)
    e = spread['vci']['CO']['8']
    assert spread['seeds'] == [7, 8, 9]
    assert e['values'] == pytest.approx([1.0, 2.0, 3.0])
    assert e['mean'] == pytest.approx(2.0) and e['sd'] == pytest.approx(1.0)
    assert (e['min'], e['max'], e['relevant_count']) == (pytest.approx(1.0), pytest.approx(3.0), 2)
    row = vci_spread_table(spread).rows[RESULT_KEYS.index('CO')]
    assert row[3] == '2.00 ± 1.00 [1.00, 3.00] (2/3)'


def test_replicate_mean_spread():
    from af_hemo_ros.analysis.protocol import protocol_specs, replicate_spread, worst_mean_spread
    from af_hemo_ros.analysis.runner import RunResult
    specs = protocol_specs(beats=100, warmup=10, seed=1, replicates=2)
    results = []
    for s in specs:
        value = 10.0 + (1.0 if (s.seed == 2 and s.name.startswith('HHR 6')) else 0.0) + float(s.met)
        results.append(RunResult(s, {k: {'mean': value, 'sd': 0.0} for k in RESULT_KEYS},
                                 {k: 0.0 for k in RESULT_KEYS}, 0.1, 110, 0.8))
    rep = replicate_spread(results, 2)
    assert rep['mean_sd_pct']['SHR']['4']['CO'] == pytest.approx(0.0)
    # values 16 and 17: SD 0.7071, mean 16.5
    series, met, var, sd = worst_mean_spread(rep)
    assert (series, met) == ('HHR', '6') and sd == pytest.approx(100 * 0.5 ** 0.5 / 16.5)
