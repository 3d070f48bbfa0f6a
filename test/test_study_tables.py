"""Tables (CSV/Markdown/text) and figures (PNG) from result dicts — no model needed."""
import csv
import json
import math

import numpy as np
import pytest

from af_hemo_ros.analysis import plots, tables
from af_hemo_ros.analysis.reference import table2, table2_heart_rates_bpm
from af_hemo_ros.analysis.results_io import json_safe, write_json
from af_hemo_ros.analysis.variables import RESULT_KEYS, VARIABLES
from af_hemo_ros.analysis.vci import compute_vci


def summary(mean, sd=1.0):
    return {k: {'mean': float(mean(k)) if callable(mean) else float(mean), 'sd': sd} for k in RESULT_KEYS}


@pytest.fixture
def af():
    rng = np.random.default_rng(0)
    out = {}
    for s, base in (('SHR', 50.0), ('HHR', 60.0)):
        out[s] = {}
        for m in ('1', '4', '6', '8'):
            out[s][m] = summary(lambda k, m=m, base=base: base + float(m) * rng.uniform(-2, 3), sd=2.5)
    # a variable that rises in SHR and falls in HHR, with a VCI far off the axis
    out['SHR']['8']['EF']['mean'] = out['SHR']['1']['EF']['mean'] + 10.0
    out['HHR']['8']['EF']['mean'] = out['HHR']['1']['EF']['mean'] - 0.5
    return out


def test_table2_reference_is_complete():
    TABLE2 = table2()
    assert set(TABLE2) == set(RESULT_KEYS)
    assert table2_heart_rates_bpm() == {'1': 70.0, '4': 90.0, '6': 110.0, '8': 130.0}
    # spot checks against study.md Table 2
    assert TABLE2['P_laed']['1'] == 9.13 and TABLE2['SW_min']['8'] == 293.11
    assert TABLE2['V_lved']['4'] == 125.29 and TABLE2['P_pvn']['6'] == 12.08
    assert all(set(TABLE2[k]) == {'1', '4', '6', '8'} for k in RESULT_KEYS)
    assert TABLE2['CO']['8'] == 13.50 and TABLE2['TTI_min']['1'] == 2615.0


def test_vci_table_marks_relevant(af, tmp_path):
    from af_hemo_ros.analysis.vci import directions
    vci = compute_vci(af)
    vci['CO'] = {'4': 1.0, '6': 1.2, '8': 0.85}
    vci['SV'] = {'4': math.nan, '6': 1.14, '8': 0.3}
    t = tables.vci_table(vci)
    md = t.markdown()
    assert '| CO [l/min] | 1.00 | **1.20** | **0.85** |' in md
    assert '| SV [ml] | n/a | 1.14 | **0.30** |' in md
    txt = t.text()
    assert '1.20*' in txt and '**' not in txt
    dirs = directions(af)
    with_dirs = tables.vci_table(vci, dirs)
    assert dirs['EF']['8'] == 'up/down'
    assert f'**{vci["EF"]["8"]:.2f}** up/down' in with_dirs.markdown()
    assert f'{vci["EF"]["8"]:.2f}* up/down' in with_dirs.text()
    drow = list(csv.DictReader(open(with_dirs.write(tmp_path, 'vci_dirs')[0])))[RESULT_KEYS.index('EF')]
    assert drow['direction_8'] == 'up/down' and float(drow['VCI_8']) == pytest.approx(vci['EF']['8'], rel=1e-5)
    paths = t.write(tmp_path, 'vci')
    rows = list(csv.DictReader(open(paths[0])))
    assert [r['variable'] for r in rows] == list(RESULT_KEYS)
    co = rows[RESULT_KEYS.index('CO')]
    assert float(co['VCI_6']) == 1.2 and co['relevant_6'] == 'true' and co['relevant_4'] == 'false'
    sv = rows[RESULT_KEYS.index('SV')]
    assert sv['VCI_4'] == '' and sv['relevant_4'] == 'false'
    assert (tmp_path / 'vci.md').read_text() == md


def test_af_table_layout(af, tmp_path):
    t = tables.af_table(af)
    assert t.header[1:3] == ['1 MET SHR (70 bpm)', '1 MET HHR (100 bpm)']
    assert t.header[-1] == '8 METs HHR (160 bpm)'
    assert len(t.rows) == 16
    co = t.rows[RESULT_KEYS.index('CO')]
    assert co[1] == f"{af['SHR']['1']['CO']['mean']:.2f} ± 2.50"
    tti = t.rows[RESULT_KEYS.index('TTI_min')]
    assert tti[2] == f"{af['HHR']['1']['TTI_min']['mean']:.0f} ± 2"       # integer format for TTI/min
    csv_path, _ = t.write(tmp_path, 'af')
    rows = list(csv.DictReader(open(csv_path)))
    assert float(rows[0]['HHR_6MET_mean']) == pytest.approx(af['HHR']['6']['P_laed']['mean'], rel=1e-6)
    assert float(rows[0]['HHR_6MET_sd']) == 2.5


def test_sr_table_against_table2(tmp_path):
    TABLE2 = table2()
    sr = {m: {k: {'mean': TABLE2[k][m] * 1.1, 'sd': 0.0} for k in RESULT_KEYS} for m in '1468'}
    t = tables.sr_table(sr)
    row = t.rows[RESULT_KEYS.index('SV')]
    assert row[1:4] == ['81.68', '74.25', '+10.0']
    csv_path, _ = t.write(tmp_path, 'sr')
    rows = list(csv.DictReader(open(csv_path)))
    assert float(rows[0]['8MET_diff_pct']) == pytest.approx(10.0)


def test_convergence_and_summary_tables(tmp_path):
    drift = {'AF SHR 1 MET': {k: 0.1 for k in RESULT_KEYS}}
    drift['AF SHR 1 MET']['P_pvn'] = -0.7
    t = tables.convergence_table(drift)
    assert t.rows[0][:3] == ['AF SHR 1 MET', '0.70', 'P_pvn (mean)']
    s = tables.summary_table(summary(3.0, 0.5), 'one run')
    assert s.rows[4] == ['P_sas (mean) [mmHg]', '3.00 ± 0.50', 'signal']
    assert [r[2] for r in s.rows].count('signal') == 3
    assert len(VARIABLES) == 16


def test_json_safe_and_write(tmp_path):
    obj = {'a': np.float64(1.5), 'b': math.nan, 'c': [np.int64(2), math.inf], 1: {'d': np.array([1.0])}}
    assert json_safe(obj) == {'a': 1.5, 'b': None, 'c': [2, None], '1': {'d': [1.0]}}
    p = write_json(tmp_path / 'x.json', obj)
    assert json.loads(p.read_text())['b'] is None


def test_figures_are_written(af, tmp_path):
    vci = compute_vci(af)
    vci['SV']['4'] = math.nan
    f3 = plots.fig3_vci(vci, af, tmp_path / 'fig3.png')
    f4 = plots.fig4_co_pvn(vci, af, tmp_path / 'fig4.png')
    ranges = {k: {g: (0.9 * v, 1.1 * v) for g, v in vci[k].items() if math.isfinite(v)} for k in vci}
    f3r = plots.fig3_vci(vci, af, tmp_path / 'fig3_ranges.png', ranges=ranges)
    assert f3r.read_bytes() != f3.read_bytes()
    for f in (f3, f4, f3r):
        data = f.read_bytes()
        assert data[:8] == b'\x89PNG\r\n\x1a\n' and len(data) > 10000


def test_fig3_marker_code():
    from af_hemo_ros.analysis.vci import RISE_BOTH, FALL_BOTH, RISE_SHR_FALL_HHR, FALL_SHR_RISE_HHR
    assert plots.marker_style(RISE_BOTH) == ('full', 'black', 'black')
    assert plots.marker_style(FALL_BOTH) == ('full', 'white', 'white')
    assert plots.marker_style(RISE_SHR_FALL_HHR) == ('left', 'black', 'white')
    assert plots.marker_style(FALL_SHR_RISE_HHR) == ('left', 'white', 'black')
    assert plots.marker_style('flat/up') == ('left', '0.6', 'black')
