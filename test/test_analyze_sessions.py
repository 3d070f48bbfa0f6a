"""`af-hemo analyze` on real-life sessions: steady stretches and ramps, the transient skip it
used, the heart-rate row, a timeline figure for every session, partial VCI figures."""
import json
import os

import numpy as np
import pytest
from rclpy.qos import QoSProfile

from af_hemo_msgs.msg import BeatMetrics, PatientEvent
from af_hemo_ros import cli
from af_hemo_ros.analysis.analyze import analyse, groups_table
from af_hemo_ros.analysis.segments import find_segments
from af_hemo_ros.recording.bag import BagRecorder

T0 = 1_765_000_000_000_000_000
PNG = b'\x89PNG\r\n\x1a\n'


def stamped(msg, t_ns):
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
    return msg


def session_bag(tmp_path, name, plan, seed=0):
    """plan: [(beats, met_from, met_to, resting_hr)]: a steady stretch when from == to, else a
    ramp changing MET every beat. One event per stretch."""
    rng = np.random.default_rng(seed)
    rec = BagRecorder(str(tmp_path), name)
    rec.add_topic('/vp/beat', BeatMetrics, QoSProfile(depth=10))
    rec.add_topic('/vp/events', PatientEvent, QoSProfile(depth=10))
    t_ns, k = T0, 0
    for beats, met_from, met_to, resting in plan:
        rec.write('/vp/events', stamped(PatientEvent(kind='met', value=float(met_to), message='x'), t_ns), t_ns)
        for j in range(beats):
            met = met_from + (met_to - met_from) * (j + 1) / beats if met_to != met_from else met_from
            hr = resting + 20.0 * (met - 1.0) / 3.0
            rr = 60.0 / hr * (1.0 + 0.2 * rng.standard_normal())
            t_ns += int(rr * 1e9)
            msg = BeatMetrics(beat_index=k, rr_s=rr, heart_rate_bpm=60.0 / rr, mean_heart_rate_bpm=hr,
                              met=float(round(met, 4)), resting_heart_rate_bpm=float(resting), rhythm='af')
            for f in ('p_laed', 'p_lved', 'v_laed', 'v_lved', 'v_lves', 'p_sas_mean', 'p_sas_syst',
                      'p_sas_dias', 'p_pas_mean', 'p_pas_syst', 'p_pas_dias', 'p_pvn_mean', 'sv', 'ef', 'co',
                      'tti_min', 'sw_min', 'p_sas_sd', 'p_pas_sd', 'p_pvn_sd'):
                setattr(msg, f, float(met * 10.0 + resting / 10.0 + rng.random()))
            rec.write('/vp/beat', stamped(msg, t_ns), t_ns)
            k += 1
    rec.close()
    return rec.path


def test_steady_stretches_and_a_ramp(tmp_path):
    bag = session_bag(tmp_path, 'walk', [(80, 1, 1, 70), (40, 1, 4, 70), (80, 4, 4, 70)])
    result = analyse([bag])
    kinds = [(s['kind'], s['beats'], s['met']) for s in result['segments']]
    # the ramp's last beat is at the target, 4 MET: it starts the steady stretch
    assert kinds[0] == ('steady', 80, [1.0, 1.0]) and kinds[2] == ('steady', 81, [4.0, 4.0])
    assert kinds[1][0] == 'ramp' and kinds[1][1] == 39 and 3.9 < kinds[1][2][1] < 4.0 and kinds[1][2][0] < 1.1
    assert result['segments'][0]['kept_beats'] == 30
    ramp = result['segments'][1]
    assert ramp['t_start_s'] == pytest.approx(result['segments'][0]['t_end_s'])
    groups = {g['name']: g for g in result['groups']}
    assert set(groups) == {'af 70 bpm 1 MET', 'af 70 bpm 4 MET'}      # ramp beats are not groups
    assert groups['af 70 bpm 4 MET']['beats'] == 31 and groups['af 70 bpm 4 MET']['skipped_beats'] == 50
    hr = groups['af 70 bpm 1 MET']['heart_rate_bpm']
    assert 55 < hr['mean'] < 90 and hr['sd'] > 0
    assert groups_table(result).rows[0][0] == 'heart rate [bpm]'
    assert result['meta']['transient_skip'].startswith('the first 50 beats')


def test_cli_prints_the_skip_and_writes_a_timeline(tmp_path, capsys):
    bag = session_bag(tmp_path, 'walk', [(80, 1, 1, 70), (40, 1, 4, 70), (80, 4, 4, 70)])
    out = tmp_path / 'report'
    assert cli.main(['analyze', bag, '--out', str(out)]) == 0
    text = capsys.readouterr().out
    assert 'transient skip: the first 50 beats of every steady segment (--skip-beats) = 50 beats' in text
    assert '2 ramp' in text and 'heart rate [bpm]' in text
    assert (out / 'timeline.png').read_bytes()[:8] == PNG
    saved = json.loads((out / 'results.json').read_text())
    assert [s['kind'] for s in saved['segments']] == ['steady', 'ramp', 'steady']
    assert 'heart_rate' in (out / 'groups.csv').read_text().splitlines()[1]


def test_a_ramp_only_session_is_reported_not_refused(tmp_path, capsys, monkeypatch):
    bag = session_bag(tmp_path, 'short', [(20, 1, 1, 70), (30, 1, 3, 70), (15, 3, 3, 70)])
    monkeypatch.chdir(tmp_path)
    assert cli.main(['analyze', bag]) == 0
    captured = capsys.readouterr()
    assert 'no steady stretch has 10 or more beats after the transient skip of 50 beats' in captured.out
    assert 'ramp' in captured.out
    assert (tmp_path / 'short_timeline.png').read_bytes()[:8] == PNG     # default path: ./<bag>_timeline.png
    assert cli.main(['analyze', bag, '--timeline', str(tmp_path / 't.png'), '--skip-beats', '5']) == 0
    assert (tmp_path / 't.png').exists() and 'af 70 bpm 1 MET (n=15)' in capsys.readouterr().out


def test_two_resting_hrs_give_vci_figures_for_the_grades_recorded(tmp_path, capsys):
    a = session_bag(tmp_path, 'shr', [(70, 1, 1, 70), (70, 4, 4, 70)], seed=1)
    b = session_bag(tmp_path, 'hhr', [(70, 1, 1, 100), (70, 4, 4, 100)], seed=2)
    out = tmp_path / 'rep'
    assert cli.main(['analyze', a, b, '--out', str(out), '--skip-beats', '10']) == 0
    text = capsys.readouterr().out
    assert 'partial VCI at 4 METs' in text
    saved = json.loads((out / 'results.json').read_text())
    assert saved['vci'] is None and saved['vci_partial']['grades'] == ['4']
    assert saved['vci_partial']['vci']['CO']['6'] is None          # not recorded: undefined
    assert (out / 'fig3_vci.png').read_bytes()[:8] == PNG
    assert (out / 'timeline_1.png').exists() and (out / 'timeline_2.png').exists()


def test_find_segments_on_interleaved_streams():
    cols = {'rhythm': ['af'] * 6, 'resting_heart_rate_bpm': [70.0] * 6, 'met': [1, 1, 1, 1, 1, 1],
            'beat_index': [0, 0, 1, 1, 2, 0]}
    segs = find_segments(cols, ['a', 'b', 'a', 'b', 'a', 'a'], 6)
    assert [(s.stream, s.kind, s.indices) for s in segs] == [
        ('a', 'steady', [0, 2, 4]), ('b', 'steady', [1, 3]), ('a', 'steady', [5])]   # reset in a
