"""`af-hemo validate` and `af-hemo calibrate`: output format, reproducibility, bad input."""
import json

import pytest

from af_hemo_ros.cli import main
from af_hemo_ros.model import RESULT_KEYS, default_parameters
from af_hemo_ros.model import calibration
from af_hemo_ros.model.parameters import default_parameter_path, load_parameter_file


def test_validate_json_structure_and_resting_column(tmp_path, capsys):
    out = tmp_path / 'val.json'
    assert main(['validate', '--json', str(out)]) == 0
    text = capsys.readouterr().out
    assert 'P_lved' in text and 'entries within +/-5 %' in text
    data = json.loads(out.read_text())
    assert set(data['sr']) == {'1', '4', '6', '8'}
    for met, summary in data['sr'].items():
        assert list(summary) == list(RESULT_KEYS)
        for key, v in summary.items():
            assert set(v) == {'mean', 'sd'} and v['sd'] >= 0.0
    # the shipped fit on all of Table 2 meets the goal: >= 60/64 entries within 5 %, none beyond
    # 10 % (docs/model.md: 64/64, largest 4.5 %), and the paper's rest -> 8 METs trends within
    # 5 points (+0.2 / +2.9 / +3.8 points)
    errors = [e for col in data['percent_errors'].values() for e in col.values()]
    assert sum(abs(e) <= 5.0 for e in errors) >= 60 and max(abs(e) for e in errors) <= 10.0
    trend = data['trend_rest_to_8_met_percent']
    assert all(abs(t['ours'] - t['paper']) <= 5.0 and t['ok'] for t in trend.values()), trend
    # constant RR: beat quantities do not vary; the signal SD of P_sas is the pulsatility
    assert data['sr']['1']['SV']['sd'] < 0.01 * data['sr']['1']['SV']['mean']
    assert data['sr']['1']['P_sas']['sd'] > 5.0


def test_validate_bad_json_target(tmp_path, capsys):
    assert main(['validate', '--json', str(tmp_path / 'no' / 'such' / 'dir.json')]) == 2
    assert 'error' in capsys.readouterr().err


def test_shipped_set_is_its_variants_fit_and_its_provenance_was_measured():
    """config/resting_calibrated.yaml = the chosen variant fitted on all of Table 2: a refit from
    the shipped values stays there, and the in-sample error in its provenance is what the model
    gives (the from-scratch refit is `af-hemo calibrate`, docs/model.md)."""
    shipped, prov = load_parameter_file(default_parameter_path())
    assert shipped == default_parameters()
    assert 'no AF data' in prov['calibrated_on'] and prov['variant'] in calibration.variants()
    v = calibration.variants()[prov['variant']]
    assert v.parameters(calibration.starting_point(), [getattr(shipped, n) for n in v.free]) == shipped
    refit = calibration.fit(v, x0=[getattr(shipped, n) for n in v.free])
    for name in v.free:
        assert refit['values'][name] == pytest.approx(getattr(shipped, name), rel=2e-3, abs=1e-3), name
    stats = calibration.error_stats(refit['errors'])
    assert stats['rms_percent'] == pytest.approx(prov['in_sample_rms_percent'], abs=0.02)


def test_variants_are_declared_with_twins_and_bounded_free_parameters():
    vs = calibration.variants()
    assert set('ABCDEFGHIJKLM') <= set(vs)
    for name, v in vs.items():
        assert v.n_free <= 6, name
        assert all(lo <= start <= hi for start, lo, hi in v.free.values()), name
        if v.twin_of:
            assert v.fixed['timing_rr'] == 'running_mean' and vs[v.twin_of].free == v.free
    b = vs['B'].parameters(calibration.starting_point(), [1000.0, 0.07, 0.03, 0.9, 0.7])
    assert b.atrial_timing_exponent == b.timing_exponent == 0.7


def test_selection_rule_prefers_fewer_parameters_within_ten_percent():
    def r(rms, n, twin=None):
        return {'cv': {'rms_percent': rms}, 'n_free': n, **({'twin_of': twin} if twin else {})}
    results = {'A': r(2.0, 4), 'D': r(1.9, 6), 'D-mean': r(1.9, 6, 'D'), 'E': r(3.5, 5)}
    assert calibration.choose(results) == 'A'
    results['A'] = r(2.2, 4)
    assert calibration.choose(results) == 'D'
    assert calibration.study_variants(results) == ['A', 'D', 'D-mean']


def test_calibrate_refuses_bad_input(tmp_path, capsys):
    assert main(['calibrate', '--variant', 'Z']) == 2
    assert 'unknown variant' in capsys.readouterr().err
    assert main(['calibrate', '--out', str(tmp_path / 'no' / 'dir.yaml')]) == 2
    assert main(['calibrate', '--variants', '--jobs', '0']) == 2
    assert main(['calibrate', '--only', 'J']) == 2
    assert '--only needs --variants' in capsys.readouterr().err
    assert main(['calibrate', '--variants', '--only', 'J,Z']) == 2
    assert 'unknown variant(s) Z' in capsys.readouterr().err
    assert main(['calibrate', '--variants', '--only', 'J-mean']) == 2


def test_partial_refit_replaces_only_the_refitted_variants():
    earlier = {'C': {'cv': {'rms_percent': 4.1}, 'n_free': 5}, 'J': {'cv': {'rms_percent': 9.0}, 'n_free': 6},
               'Z': {'cv': {'rms_percent': 1.0}, 'n_free': 4}}
    fresh = {'J': {'variant': 'J', 'cv': {'rms_percent': 2.0}, 'n_free': 6},
             'J-mean': {'variant': 'J-mean', 'cv': {'rms_percent': 2.0}, 'n_free': 6, 'twin_of': 'J'}}
    merged = calibration.merge_results(earlier, fresh)
    assert list(merged) == ['C', 'J', 'J-mean']     # declaration order; Z is not declared
    assert merged['J'] is fresh['J'] and merged['C']['variant'] == 'C'
    assert calibration.choose(merged) == 'J'


def test_validate_prints_the_goal_and_the_papers_trend_check(capsys):
    assert main(['validate']) == 0
    text = capsys.readouterr().out
    assert 'goal (>= 60/64 within +/-5 %, none beyond +/-10 %)' in text
    for name, paper in (('systolic P_sas', '+43.0'), ('diastolic P_sas', '+19.0'), ('cardiac output', '+160.0')):
        line = next(l for l in text.splitlines() if l.strip().startswith(name))
        assert line.split('paper')[1].split()[0] == paper and ('ok' in line.split() or 'OFF' in line.split())


def test_calibration_objective_weighs_the_papers_trends_like_entries():
    """Residuals: 16 relative differences per fitted column, plus the three rest -> 8 METs trends
    when both end columns are fitted, a trend off by 5 points weighing as an entry off by 5 %."""
    from af_hemo_ros.model.validation import paper_value

    class Constructed(calibration.Table2Objective):
        def summaries(self, values):      # every entry 2 % above the paper, CO at 8 METs 10 % above
            out = {m: {k: {'mean': 1.02 * paper_value(k, m)} for k in RESULT_KEYS} for m in self.columns}
            if 8 in out:
                out[8]['CO'] = {'mean': 1.10 * paper_value('CO', 8)}
            return out

    v = calibration.variants()['J']
    x = list(v.free)
    r = Constructed(v)(x)
    assert r.size == 64 + 3
    assert r[:64][list(RESULT_KEYS).index('CO') + 48] == pytest.approx(0.10)
    assert r[:64].sum() == pytest.approx(63 * 0.02 + 0.10)
    # trends by hand: systolic and diastolic as Table 2 (+43.4 / +19.0 %), CO 1.10/1.02 x Table 2's
    co = 100.0 * (1.10 * 13.50 / (1.02 * 5.20) - 1.0)
    syst = 100.0 * (172.60 / 120.39 - 1.0)
    dias = 100.0 * (88.58 / 74.44 - 1.0)
    assert r[64:] == pytest.approx([0.01 * (syst - 43.0), 0.01 * (dias - 19.0), 0.01 * (co - 160.0)])
    # a fold without the 1- or the 8-MET column has no trend residuals
    assert Constructed(v, columns=(4, 6, 8))(x).size == 48
    assert Constructed(v, columns=(1, 4, 8))(x).size == 51
