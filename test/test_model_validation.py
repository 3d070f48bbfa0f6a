"""`af-hemo validate` and `af-hemo calibrate`: output format, reproducibility, bad input."""
import json

import pytest

from af_hemo_ros.cli import main
from af_hemo_ros.model import RESULT_KEYS, default_parameters
from af_hemo_ros.model.calibration import FREE_PARAMETERS, calibrate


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
    # the calibrated resting column (the only one fitted) is within 5 % everywhere
    for key in RESULT_KEYS:
        ours, paper = data['sr']['1'][key]['mean'], data['paper']['1'][key]
        assert abs(ours / paper - 1) < 0.05, key
    # constant RR: beat quantities do not vary; the signal SD of P_sas is the pulsatility
    assert data['sr']['1']['SV']['sd'] < 0.01 * data['sr']['1']['SV']['mean']
    assert data['sr']['1']['P_sas']['sd'] > 5.0


def test_validate_bad_json_target(tmp_path, capsys):
    assert main(['validate', '--json', str(tmp_path / 'no' / 'such' / 'dir.json')]) == 2
    assert 'error' in capsys.readouterr().err


def test_calibration_reproduces_the_shipped_default(tmp_path):
    fitted, report = calibrate(verbose=False)
    shipped = default_parameters()
    for name in FREE_PARAMETERS:
        assert getattr(fitted, name) == pytest.approx(getattr(shipped, name), rel=2e-3), name
    assert report['rms_percent'] < 2.0
