"""`af-hemo study / simulate / sensitivity` end to end with few beats (model needed)."""
import contextlib
import csv
import io
import json
import math

import pytest

pytest.importorskip('af_hemo_ros.model.simulator')

from af_hemo_ros.cli import main  # noqa: E402
from af_hemo_ros.analysis.variables import RESULT_KEYS  # noqa: E402
from af_hemo_ros.analysis.vci import compute_vci  # noqa: E402

STUDY_FILES = ['results.json', 'af_table.csv', 'af_table.md', 'vci_table.csv', 'vci_table.md',
               'sr_table.csv', 'sr_table.md', 'convergence.csv', 'convergence.md',
               'sr_vs_af.csv', 'sr_vs_af.md', 'table3.csv', 'table3.md',
               'fig1_gamma.png', 'fig2_rr_density.png', 'fig3_vci.png', 'fig4_co_pvn.png']


@pytest.fixture(scope='module')
def study_run(tmp_path_factory):
    out = tmp_path_factory.mktemp('study') / 'results'
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        rc = main(['study', '--beats', '60', '--warmup', '10', '--jobs', '2', '--seed', '3',
                   '--quiet', '--out', str(out)])
    assert rc == 0
    return out, printed.getvalue()


@pytest.fixture(scope='module')
def study_dir(study_run):
    return study_run[0]


def test_study_prints_tables_headline_convergence(study_run):
    text = study_run[1]
    assert "model vs the paper's Table 2" in text and 'VCI_8' in text
    assert 'At all three grades: more with the slower resting HR' in text
    assert text.count('max |drift|') == 12
    assert '12 runs x (10 + 60) beats' in text


def test_study_writes_every_file(study_dir):
    assert sorted(p.name for p in study_dir.iterdir()) == sorted(STUDY_FILES)
    for name in ('fig1_gamma.png', 'fig2_rr_density.png', 'fig3_vci.png', 'fig4_co_pvn.png'):
        assert (study_dir / name).read_bytes()[:4] == b'\x89PNG'


def test_results_json_schema(study_dir):
    doc = json.loads((study_dir / 'results.json').read_text())
    assert set(doc['sr']) == {'1', '4', '6', '8'}
    assert set(doc['af']) == {'SHR', 'HHR'}
    for series in ('SHR', 'HHR'):
        assert set(doc['af'][series]) == {'1', '4', '6', '8'}
        for met in '1468':
            entry = doc['af'][series][met]
            assert list(entry) == list(RESULT_KEYS)
            assert all(set(v) == {'mean', 'sd'} and math.isfinite(v['mean']) and v['sd'] >= 0
                       for v in entry.values())
    assert set(doc['vci']) == set(RESULT_KEYS)
    assert all(set(v) == {'4', '6', '8'} for v in doc['vci'].values())
    # the VCI in the file is the VCI of the AF means in the file
    recomputed = compute_vci(doc['af'])
    for k in RESULT_KEYS:
        for g in '468':
            if doc['vci'][k][g] is not None:
                assert doc['vci'][k][g] == pytest.approx(recomputed[k][g], rel=1e-12)
                assert doc['vci'][k][g] >= 0.0
    # and its direction is the sign pattern of the two changes from rest
    for k in RESULT_KEYS:
        for g in '468':
            signs = ['up' if doc['af'][s][g][k]['mean'] > doc['af'][s]['1'][k]['mean'] else 'down'
                     for s in ('SHR', 'HHR')]
            assert doc['vci_direction'][k][g] == (signs[0] if signs[0] == signs[1] else '/'.join(signs))
    runs = doc['runs']
    assert len(runs) == 12 and runs['HHR 8 MET']['hr_bpm'] == 160.0
    assert runs['SHR 1 MET']['rhythm'] == 'af' and runs['SR 1 MET']['rhythm'] == 'sinus'
    assert all(r['beats'] == 60 and r['seed'] == 3 for r in runs.values())
    assert doc['meta']['beats_per_run'] == 60 and doc['meta']['wall_s'] > 0
    from af_hemo_ros.analysis.runner import STUDY_RTOL
    assert doc['meta']['rtol'] == STUDY_RTOL and doc['meta']['replicates'] == 1
    assert set(doc['convergence_drift_pct']) == set(runs)


def test_study_physiology_sanity(study_dir):
    """Exercise raises CO and systolic pressure; SR runs have constant RR (no drift)."""
    doc = json.loads((study_dir / 'results.json').read_text())
    for series in ('SHR', 'HHR'):
        af = doc['af'][series]
        assert af['8']['CO']['mean'] > af['1']['CO']['mean']
        assert af['8']['P_sas_syst']['mean'] > af['1']['P_sas_syst']['mean']
    assert doc['runs']['SR 4 MET']['mean_rr_s'] == pytest.approx(60 / 90)
    assert doc['runs']['SR 4 MET']['rr_drift_pct'] == pytest.approx(0.0, abs=1e-9)
    # AF runs have irregular RR: beat SD of CO well above zero; SR beats identical
    assert doc['af']['SHR']['1']['CO']['sd'] > 0.1
    assert doc['sr']['1']['CO']['sd'] < 1e-3 * doc['sr']['1']['CO']['mean']


def test_study_table3_and_sr_vs_af(study_dir, study_run):
    doc = json.loads((study_dir / 'results.json').read_text())
    t3 = doc['table3']
    assert list(t3) == [f'{s} {m} MET' for s in ('SHR', 'HHR') for m in '1468']
    assert t3['SHR 1 MET']['target']['gamma_hz'] == pytest.approx(6.7143, abs=1e-4)
    assert t3['HHR 8 MET']['target']['sigma_s'] == pytest.approx(0.09, abs=1e-9)
    # the kept beats have the run's mean rate; 60 beats: mean within a few %
    for name, row in t3.items():
        assert row['achieved']['n'] == 60
        assert row['achieved']['mu_s'] == pytest.approx(row['target']['mu_s'], rel=0.1), name
    rows = list(csv.DictReader(open(study_dir / 'sr_vs_af.csv')))
    co = rows[RESULT_KEYS.index('CO')]
    assert float(co['1MET_SR_mean']) == pytest.approx(doc['sr']['1']['CO']['mean'])
    assert float(co['8MET_AF_mean']) == pytest.approx(doc['af']['SHR']['8']['CO']['mean'])
    text = study_run[1]
    assert "Table 3, target and achieved" in text and 'Sinus rhythm vs AF' in text


def test_study_tables(study_dir):
    rows = list(csv.DictReader(open(study_dir / 'vci_table.csv')))
    assert [r['variable'] for r in rows] == list(RESULT_KEYS)
    assert all(r[f'direction_{g}'] in ('up', 'down', 'up/down', 'down/up') for r in rows for g in '468')
    sr = list(csv.DictReader(open(study_dir / 'sr_table.csv')))
    assert float(sr[RESULT_KEYS.index('CO')]['1MET_paper']) == 5.20
    md = (study_dir / 'af_table.md').read_text()
    assert '8 METs HHR (160 bpm)' in md and '±' in md
    conv = list(csv.DictReader(open(study_dir / 'convergence.csv')))
    assert len(conv) == 12 and all(float(r['max_abs_drift_pct']) >= 0 for r in conv)


def test_same_seed_same_results(study_dir, tmp_path):
    """Reproducible: rerunning one AF configuration with the seed gives the study's numbers."""
    doc = json.loads((study_dir / 'results.json').read_text())
    out = tmp_path / 'one.json'
    assert main(['simulate', '--rhythm', 'af', '--met', '8', '--hr', '160', '--beats', '60',
                 '--warmup', '10', '--seed', '3', '--quiet', '--json', str(out)]) == 0
    one = json.loads(out.read_text())
    assert list(one) == list(RESULT_KEYS)
    for k in RESULT_KEYS:
        assert one[k]['mean'] == pytest.approx(doc['af']['HHR']['8'][k]['mean'], rel=1e-9)


def test_simulate_prints_16_variables(capsys, tmp_path):
    assert main(['simulate', '--rhythm', 'sinus', '--met', '1', '--hr', '70', '--beats', '20',
                 '--warmup', '5', '--quiet']) == 0
    text = capsys.readouterr().out
    for label in ('P_la,ed', 'P_sas (mean)', 'TTI/min', 'SW/min', 'signal'):
        assert label in text
    assert len([l for l in text.splitlines() if ' ± ' in l and '[' in l]) == 16


@pytest.mark.parametrize('argv, message', [
    (['simulate', '--met', '-3'], 'MET must be in [1, 8]'),
    (['simulate', '--hr', '0'], 'heart rate must be in (0, 250]'),
    (['simulate', '--hr', 'nan'], 'heart rate must be finite'),
    (['simulate', '--beats', '0'], 'beats must be an integer >= 10'),
    (['simulate', '--rtol', '1'], 'rtol must be in'),
    (['study', '--beats', '0', '--out', '{tmp}/never'], 'beats must be'),
    (['study', '--met', '2', '--out', '{tmp}/never'], None),          # unknown option: argparse exit 2
    (['study', '--jobs', '0', '--out', '{tmp}/never'], 'jobs must be a positive integer'),
    (['study', '--out', '{tmp}/file.txt/sub'], 'cannot create output directory'),
    (['study', '--out', '{tmp}/file.txt'], 'exists and is not a directory'),
    (['sensitivity', '--parameters', 'C_xyz'], 'unknown Table 1 parameter'),
    (['sensitivity', '--delta', '-5'], '--delta must be in'),
    (['simulate', '--json', '{tmp}/nodir/x.json'], 'does not exist'),
])
def test_bad_input_exit_2_and_nothing_written(argv, message, tmp_path, capsys):
    (tmp_path / 'file.txt').write_text('x')
    before = sorted(p.name for p in tmp_path.rglob('*'))
    argv = [a.replace('{tmp}', str(tmp_path)) for a in argv]
    if message is None:
        with pytest.raises(SystemExit) as exc:
            main(argv)
        assert exc.value.code == 2
    else:
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert message in err and err.count('\n') == 1         # one clean line
    assert sorted(p.name for p in tmp_path.rglob('*')) == before


def test_sensitivity_subset(tmp_path, capsys):
    out = tmp_path / 'sens'
    assert main(['sensitivity', '--parameters', 'C_svn', '--beats', '20', '--warmup', '5',
                 '--jobs', '2', '--quiet', '--out', str(out)]) == 0
    text = capsys.readouterr().out
    assert 'C_svn +5%' in text and 'C_svn -5%' in text and 'atrial compliance -10%' in text
    rows = list(csv.DictReader(open(out / 'sensitivity.csv')))
    assert [r['parameter'] for r in rows] == ['C_svn +5%', 'C_svn -5%', 'atrial compliance -10%']
    # a larger venous compliance lowers the mean pressures (less stressed volume elsewhere)
    assert float(rows[0]['P_sas_1MET_pct']) < 0 < float(rows[1]['P_sas_1MET_pct'])
    doc = json.loads((out / 'sensitivity.json').read_text())
    assert set(doc['pct_change']['C_svn +5%']) == {'1', '8'}


def test_worker_failure_is_reported_and_workers_stop():
    from af_hemo_ros.analysis.runner import RunFailed, RunSpec, run_many
    good = RunSpec('good', 'af', 1.0, 70.0, beats=10, warmup=2)
    bad = RunSpec('bad', 'af', 1.0, 70.0, beats=10, warmup=2, overrides=(('no_such_parameter', 1.05),))
    with pytest.raises(RunFailed, match="run 'bad' failed"):
        run_many([good, bad], jobs=2)
    # the conftest session fixture fails the run if a worker process were left behind


def test_study_variants_report_vci_ranges(tmp_path):
    """--variants: the AF runs again with every study variant of the fitted-variants file; each VCI
    gets its range, which contains every variant's VCI, and Fig 3 gets error bars."""
    from af_hemo_ros.model.calibration import load_fitted_variants
    fitted = load_fitted_variants()
    out = tmp_path / 'variants'
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        assert main(['study', '--beats', '30', '--warmup', '5', '--jobs', '2', '--quiet', '--variants',
                     '--out', str(out)]) == 0
    doc = json.loads((out / 'results.json').read_text())
    names = doc['variants']['variants']
    assert names[0] == doc['meta']['model_variant'] and set(names[1:]) <= set(fitted['study_variants'])
    assert len(names) == len(set(fitted['study_variants']) | {names[0]})
    for k in RESULT_KEYS:
        for g in '468':
            cell = doc['variants']['vci'][k][g]
            values = [v for v in cell['values'].values() if v is not None]
            assert cell['min'] == pytest.approx(min(values)) and cell['max'] == pytest.approx(max(values))
            assert cell['min'] <= doc['vci'][k][g] <= cell['max']
    assert (out / 'vci_variants.md').exists() and 'VCI across structural model variants' in printed.getvalue()
    assert len(doc['runs']) == 12 + 8 * (len(names) - 1)
