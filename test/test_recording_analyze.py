"""`af-hemo analyze` on recorded BeatMetrics: grouping, the 16 variables, the VCI of the study."""
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest
from rclpy.qos import QoSProfile

from af_hemo_msgs.msg import BeatMetrics

from af_hemo_ros.model import Simulator
from af_hemo_ros.model.metrics import METRIC_NAMES, summarize
from af_hemo_ros.analysis.analyze import analyse, group_beats, read_beats
from af_hemo_ros.recording.bag import BagRecorder
from af_hemo_ros.analysis.runner import RunSpec, build_parameters, rr_series_for
from af_hemo_ros.analysis.variables import RESULT_KEYS, series_hr_bpm
from af_hemo_ros.analysis.vci import compute_vci

T0 = 1_765_000_000_000_000_000
BEATS, WARMUP, SEED = 20, 4, 3
MET_LEVELS = ('1', '4', '6', '8')


def beat_message(row, met, resting, rhythm, t_end_ns):
    msg = BeatMetrics(rhythm=rhythm, met=float(met), resting_heart_rate_bpm=float(resting),
                      mean_heart_rate_bpm=60.0 / float(row['rr_s']))
    for name in METRIC_NAMES:
        setattr(msg, name, int(row[name]) if name == 'beat_index' else float(row[name]))
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t_end_ns, 1_000_000_000)
    return msg


def specs():
    return [RunSpec(f'{series} {met} MET', 'af', float(met), series_hr_bpm(series, met), BEATS, WARMUP, SEED)
            for series in ('SHR', 'HHR') for met in MET_LEVELS]


def simulate_protocol_bag(tmp_path, name='protocol', runs=None, split_recordings=False, kept=None):
    """The 8 AF runs of the study, each from steady state with the study's RR series.

    ``kept`` (a dict) receives {run name: structured array of the beats after the warm-up}.
    """
    paths = []
    rec = None
    t_ns = T0
    for spec in runs or specs():
        if rec is None or split_recordings:
            if rec is not None:
                rec.close()
            rec = BagRecorder(str(tmp_path), f'{name}_{len(paths)}' if split_recordings else name)
            rec.add_topic('/virtual_patient/beat', BeatMetrics, QoSProfile(depth=10))
            paths.append(rec.path)
        sim = Simulator(build_parameters(spec), atria_active=spec.rhythm == 'sinus')
        try:
            sim.reset_to_steady_state(rr_s=60.0 / spec.hr_bpm, max_beats=300)
        except RuntimeError:  # close enough for these tests (the study goes on the same way)
            pass
        resting = 70 if spec.name.startswith('SHR') else 100
        metrics = sim.run_beats(rr_series_for(spec))
        if kept is not None:
            kept[spec.name] = metrics[spec.warmup:]
        for row in metrics:
            t_ns += int(row['rr_s'] * 1e9)
            rec.write('/virtual_patient/beat',
                      beat_message(row, spec.met, resting, spec.rhythm, t_ns), t_ns)
    rec.close()
    return paths


@pytest.fixture(scope='module')
def protocol(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('analyze')
    kept = {}
    return simulate_protocol_bag(tmp, kept=kept)[0], kept


def test_vci_from_recording_equals_the_study_math(protocol):
    bag, kept = protocol
    result = analyse([bag], skip_beats=WARMUP, min_beats=10)
    # the study's own functions on the same beats
    study = {'SHR': {}, 'HHR': {}}
    for run_name, beats in kept.items():
        series, met = run_name.split()[:2]
        study[series][met] = summarize(beats)
    expected = compute_vci(study)
    for series in ('SHR', 'HHR'):
        for met in MET_LEVELS:
            for k in RESULT_KEYS:
                for kind in ('mean', 'sd'):
                    assert result['af'][series][met][k][kind] == pytest.approx(
                        study[series][met][k][kind], rel=1e-12, abs=1e-12)
    for k in RESULT_KEYS:
        for g in ('4', '6', '8'):
            if math.isnan(expected[k][g]):
                assert math.isnan(result['vci'][k][g])
            else:
                assert result['vci'][k][g] == pytest.approx(expected[k][g], rel=1e-9)
    assert result['meta']['series_resting_hr_bpm'] == {'SHR': 70.0, 'HHR': 100.0}
    assert result['runs']['HHR 8 MET']['beats'] == BEATS and result['runs']['HHR 8 MET']['warmup'] == WARMUP
    assert len(result['groups']) == 8 and all(g['skipped_beats'] == WARMUP for g in result['groups'])


def test_signal_sd_rebuilt_from_per_beat_sd(protocol):
    bag, _ = protocol
    table, _ = read_beats([bag])
    group = [g for g in group_beats(table, 0) if g.resting_hr_bpm == 70 and g.met == 1.0][0]
    rr = group.columns['rr_s']
    m, sd = group.columns['p_sas_mean'], group.columns['p_sas_sd']
    mean = sum(r * x for r, x in zip(rr, m)) / sum(rr)
    var = sum(r * (s * s + x * x) for r, s, x in zip(rr, sd, m)) / sum(rr) - mean ** 2
    summary = summarize({n: group.columns[n] for n in METRIC_NAMES})
    assert summary['P_sas']['mean'] == pytest.approx(mean) and summary['P_sas']['sd'] == pytest.approx(math.sqrt(var))
    assert summary['P_sas']['sd'] > max(sd) * 0.9  # pulsatility dominates, not the beat-to-beat spread


def test_cli_json_and_out_dir(protocol, tmp_path):
    bag, _ = protocol
    out = tmp_path / 'analysis'
    res = subprocess.run([sys.executable, '-m', 'af_hemo_ros.cli', 'analyze', bag, '--json',
                          str(tmp_path / 'r.json'), '--out', str(out), '--skip-beats', str(WARMUP)],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert 'VCI_4' in res.stdout and 'Headline' in res.stdout
    doc = json.loads((tmp_path / 'r.json').read_text())
    assert set(doc) >= {'sr', 'af', 'vci'} and set(doc['af']) == {'SHR', 'HHR'}
    assert set(doc['af']['SHR']) == set(MET_LEVELS) and set(doc['vci']['CO']) == {'4', '6', '8'}
    assert {p.name for p in out.iterdir()} >= {'results.json', 'groups.csv', 'groups.md', 'af_table.md',
                                              'vci_table.csv', 'vci_table.md', 'fig3_vci.png', 'fig4_co_pvn.png'}
    assert json.loads((out / 'results.json').read_text())['vci'] == doc['vci']


def test_skip_beats_drop_the_transient_of_every_segment(tmp_path):
    # 1 MET -> 4 MET -> 1 MET -> 1 MET again after a reset (beat_index restarts): 3 rest segments
    rest, ex = (RunSpec('SHR 1 MET', 'af', 1.0, 70.0, 12, 0, SEED), RunSpec('SHR 4 MET', 'af', 4.0, 90.0, 12, 0, SEED))
    bag = simulate_protocol_bag(tmp_path, runs=[rest, ex, rest, rest])[0]
    result = analyse([bag], skip_beats=5, min_beats=5)
    groups = {g['name']: g for g in result['groups']}
    assert groups['af 70 bpm 1 MET']['segments'] == 3
    assert groups['af 70 bpm 1 MET']['skipped_beats'] == 15 and groups['af 70 bpm 1 MET']['beats'] == 21
    assert groups['af 70 bpm 4 MET']['beats'] == 7 and groups['af 70 bpm 4 MET']['segments'] == 1
    assert result['vci'] is None and any('two resting heart rates' in n for n in result['meta']['notes'])


def test_sinus_groups_fill_sr(tmp_path):
    runs = [RunSpec(f'SR {m} MET', 'sinus', float(m), series_hr_bpm('SR', m), 12, 2, SEED) for m in ('1', '4')]
    bag = simulate_protocol_bag(tmp_path, runs=runs)[0]
    result = analyse([bag], skip_beats=2)
    assert set(result['sr']) == {'1', '4'} and result['af'] == {} and result['vci'] is None
    assert result['runs']['SR 4 MET']['rhythm'] == 'sinus' and result['runs']['SR 4 MET']['beats'] == 12


def test_several_recordings_together(tmp_path):
    paths = simulate_protocol_bag(tmp_path, split_recordings=True)
    assert len(paths) == 8
    result = analyse(paths, skip_beats=WARMUP)
    assert result['vci'] is not None and len(result['meta']['recordings']) == 8


@pytest.mark.parametrize('setup, message', [
    ('missing', 'no such recording'), ('empty', 'empty'), ('garbage', 'not an MCAP file'),
    ('nobeats', 'no af_hemo_msgs/msg/BeatMetrics messages'), ('emptydir', 'no MCAP files')])
def test_bad_inputs_exit_cleanly(tmp_path, setup, message):
    target = tmp_path / 'x.mcap'
    if setup == 'empty':
        target.write_bytes(b'')
    elif setup == 'garbage':
        target.write_bytes(b'PK\x03\x04 definitely not mcap')
    elif setup == 'nobeats':
        with BagRecorder(str(tmp_path), 'nobeats') as rec:
            pass
        target = Path(rec.path)
    elif setup == 'emptydir':
        target = tmp_path / 'emptydir'
        target.mkdir()
    res = subprocess.run([sys.executable, '-m', 'af_hemo_ros.cli', 'analyze', str(target)],
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 2
    assert message in res.stderr and 'Traceback' not in res.stderr


def test_too_few_beats_and_bad_options(protocol):
    bag, _ = protocol
    too_long = analyse([bag], skip_beats=1000)     # reported, not refused (segments only)
    assert all(g['summary'] is None for g in too_long['groups']) and too_long['vci'] is None
    assert any('no steady stretch' in n for n in too_long['meta']['notes'])
    with pytest.raises(ValueError, match='skip-beats'):
        analyse([bag], skip_beats=-1)
    with pytest.raises(ValueError, match='--shr 80'):
        analyse([bag], skip_beats=WARMUP, shr=80)


def test_max_beats_caps_each_group_like_study_beats(protocol):
    bag, kept = protocol
    result = analyse([bag], skip_beats=WARMUP, max_beats=10)
    assert all(g['beats'] == 10 and g['ignored_beats'] == BEATS - 10 for g in result['groups'])
    first10 = summarize(kept['SHR 1 MET'][:10])
    assert result['af']['SHR']['1']['CO'] == pytest.approx(first10['CO'], rel=1e-12)
    with pytest.raises(ValueError, match='max-beats'):
        analyse([bag], max_beats=0)


def test_interleaved_streams_keep_their_own_segments():
    from af_hemo_ros.analysis.analyze import BeatTable
    n = 20
    cols = {'rhythm': ['af'] * n, 'resting_heart_rate_bpm': [70.0] * n, 'met': [4.0] * n,
            'beat_index': [i // 2 for i in range(n)], 'sv': [float(i) for i in range(n)]}
    table = BeatTable(cols, ['bag:/a/beat', 'bag:/b/beat'] * (n // 2), n)  # two patients, alternating
    (group,) = group_beats(table, skip_beats=3)
    assert group.segments == 2 and group.skipped == 6 and group.kept == 14
    assert group.columns['sv'][:2] == [6.0, 7.0]  # each stream's 4th beat is the first kept
