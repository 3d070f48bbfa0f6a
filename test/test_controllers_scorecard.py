"""Score-card arithmetic on hand-made beat logs (no ROS)."""
import json
from types import SimpleNamespace

import numpy as np
import pytest

from af_hemo_ros.controllers.scorecard import BeatLog, format_card, score_run, summarize, write_json


def beats_from(rr, p_pvn, p_sas=None, co=None, met=None):
    rr = np.asarray(rr, dtype=float)
    n = rr.size
    return {
        't_start_s': np.concatenate([[0.0], np.cumsum(rr)[:-1]]),
        'rr_s': rr,
        'heart_rate_bpm': 60.0 / rr,
        'mean_heart_rate_bpm': 60.0 / rr,
        'met': np.ones(n) if met is None else np.asarray(met, float),
        'p_pvn_mean': np.asarray(p_pvn, float),
        'p_sas_mean': np.full(n, 90.0) if p_sas is None else np.asarray(p_sas, float),
        'co': np.full(n, 5.0) if co is None else np.asarray(co, float),
    }


def test_averages_are_weighted_by_beat_duration():
    # one long beat (2 s) at P_pvn 10, two short (0.5 s) at 20: time average = (20 + 20) / 3
    card = summarize(beats_from([2.0, 0.5, 0.5], [10.0, 20.0, 20.0], co=[3.0, 6.0, 6.0]), [15.0])
    assert card['P_pvn_mmhg'] == pytest.approx((2 * 10 + 0.5 * 20 * 2) / 3.0)
    assert card['CO_l_min'] == pytest.approx((2 * 3 + 0.5 * 6 * 2) / 3.0)
    assert card['duration_s'] == pytest.approx(3.0)
    # time above 15 mmHg: the two short beats
    assert card['time_above_pvn_limit'][0]['seconds'] == pytest.approx(1.0)
    assert card['time_above_pvn_limit'][0]['percent'] == pytest.approx(100.0 / 3.0)
    # HR statistics across beats of 60/rr: 30, 120, 120
    assert card['HR_bpm']['mean'] == pytest.approx(90.0)
    assert card['HR_bpm']['min'] == pytest.approx(30.0)
    assert card['HR_bpm']['max'] == pytest.approx(120.0)
    assert card['HR_bpm']['sd'] == pytest.approx(np.std([30, 120, 120], ddof=1))
    assert card['HR_bpm']['beats_per_min'] == pytest.approx(60.0)


def test_steps_and_skip_window():
    rr = np.full(40, 0.5)                       # 20 s of beats
    p = np.where(np.arange(40) < 20, 10.0, 16.0)  # P_pvn jumps at t = 10 s
    steps = [{'met': 1.0, 'duration_s': 10.0, 'ramp_s': 0.0},
             {'met': 8.0, 'duration_s': 10.0, 'ramp_s': 0.0}]
    card = score_run(beats_from(rr, p), steps, [15.0], skip_s=5.0)
    assert card['beats'] == 30                  # the first 5 s are left out
    assert card['P_pvn_mmhg'] == pytest.approx((10 * 10 + 20 * 16) / 30)
    assert [s['P_pvn_mmhg'] for s in card['steps']] == pytest.approx([10.0, 16.0])
    assert card['steps'][0]['beats'] == 10 and card['steps'][1]['beats'] == 20
    assert card['time_above_pvn_limit'][0]['seconds'] == pytest.approx(10.0)


def test_beats_outside_the_protocol_are_not_scored():
    rr = np.full(30, 0.5)                       # 15 s of beats, protocol only 10 s
    card = score_run(beats_from(rr, np.full(30, 12.0)), [{'met': 1, 'duration_s': 10.0}], [15.0])
    assert card['beats'] == 20 and card['duration_s'] == pytest.approx(10.0)


def test_empty_window_is_an_error():
    with pytest.raises(ValueError, match='no complete beat'):
        summarize(beats_from([], []), [15.0])


def test_beat_log_collects_message_fields(tmp_path):
    log = BeatLog()
    for k in range(3):
        log.append(SimpleNamespace(t_start_s=0.5 * k, rr_s=0.5, heart_rate_bpm=120.0,
                                   mean_heart_rate_bpm=120.0, met=1.0, p_pvn_mean=11.0 + k,
                                   p_sas_mean=95.0, co=6.0, sv=50.0, p_sas_syst=120.0, p_sas_dias=70.0))
    arrays = log.arrays()
    assert len(log) == 3 and arrays['p_pvn_mean'].tolist() == [11.0, 12.0, 13.0]
    card = score_run(arrays, [{'met': 1.0, 'duration_s': 1.5}], [12.5])
    text = format_card({'controlled': {'score': card, 'achieved_rtf': 42.0},
                        'uncontrolled': {'score': card}}, 'title')
    assert 'time P_pvn > 12.5 mmHg' in text and '42.0' in text and 'uncontrolled' in text
    write_json(tmp_path / 'x' / 'card.json', card)
    assert json.loads((tmp_path / 'x' / 'card.json').read_text())['beats'] == 3


def test_timeline_shows_controlled_against_uncontrolled(tmp_path):
    from af_hemo_ros.controllers.scorecard import write_timeline
    logs = {}
    for label, rate in (('controlled', 90.0), ('uncontrolled', 140.0)):
        log = BeatLog()
        t = 0.0
        for k in range(60):
            rr = 60.0 / rate
            log.append(SimpleNamespace(t_start_s=t, rr_s=rr, heart_rate_bpm=rate, mean_heart_rate_bpm=rate,
                                       met=4.0, p_pvn_mean=12.0, p_sas_mean=90.0, co=6.0,
                                       p_sas_syst=120.0, p_sas_dias=70.0))
            t += rr
        logs[label] = log
    path = write_timeline(tmp_path / 'timeline.png', logs, 2.0, 30.0,
                          {'controlled': [0.0, 10.0]}, 'score card')
    assert path.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    with pytest.raises(ValueError, match='no beats'):
        write_timeline(tmp_path / 'x.png', {'a': BeatLog()}, 0.0, 1.0)
