"""Each example controller closes the loop with the real virtual_patient node, at 20x.

Runs go through ``scenario.run_once`` (patient, controller and protocol driver in lockstep in
one thread, fresh context per run, everything destroyed afterwards), with fixed seeds. 20x, not
50x: after a stall of this process on a shared 2-core machine the patient catches up in a step
of (stall x factor) simulated seconds, and these assertions are about what the loop does, not
how fast it runs (the scenario runs in docs/controllers.md show 50x and 100x).
"""
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from af_hemo_ros import cli
from af_hemo_ros.controllers.fixed_rate import FixedRateController
from af_hemo_ros.controllers.scenario import LOCKSTEP_BEATS_AHEAD, parse_scenario, run_once

RTF = 20.0
SEED = 11


def run(tmp_path, controller, protocol, patient=None, with_controller=True, record=False):
    scenario = parse_scenario({
        'name': 'loop_test', 'seed': SEED,
        'patient': {'rhythm': 'af', 'resting_heart_rate_bpm': 100.0, **(patient or {})},
        'controller': controller, 'protocol': protocol})
    res = run_once(scenario, label='controlled' if with_controller else 'uncontrolled',
                   with_controller=with_controller, rtf=RTF, out_dir=tmp_path, record=record)
    return res, res.beats.arrays()


def window(beats, t0, t1):
    keep = (beats['t_start_s'] >= t0) & (beats['t_start_s'] + beats['rr_s'] <= t1)
    return {k: v[keep] for k, v in beats.items()}


def time_mean(b, key):
    return float(np.sum(b['rr_s'] * b[key]) / np.sum(b['rr_s']))


def effective_rate_bpm(b):
    return 60.0 * b['rr_s'].size / float(np.sum(b['rr_s']))


def test_fixed_rate_sets_the_patients_mean_rate(tmp_path):
    res, beats = run(tmp_path, {'type': 'fixed_rate', 'parameters': {'target_bpm': 85}},
                     [{'met': 1, 'duration_s': 40}])
    assert res.commands_sent > 0
    late = window(beats, 5.0, 40.0)
    assert late['rr_s'].size > 40
    # the patient targets exactly the commanded rate (its own rule would give 100 bpm) ...
    np.testing.assert_allclose(late['mean_heart_rate_bpm'], 85.0)
    # ... and the irregular AF beats average to it within the AF variability (cv 0.24)
    cv_of_mean = 0.24 / np.sqrt(late['rr_s'].size)
    assert abs(effective_rate_bpm(late) - 85.0) < 85.0 * 4 * cv_of_mean
    assert np.std(60.0 / late['rr_s']) > 5.0      # still AF: irregular


def test_shr_rule_follows_the_met(tmp_path):
    res, beats = run(tmp_path, {'type': 'shr_rule'},
                     [{'met': 1, 'duration_s': 20}, {'met': 8, 'duration_s': 30}])
    rest, ex = window(beats, 4.0, 20.0), window(beats, 30.0, 50.0)
    np.testing.assert_allclose(rest['mean_heart_rate_bpm'], 70.0)   # HHR patient driven to SHR
    np.testing.assert_allclose(ex['mean_heart_rate_bpm'], 130.0)    # 70 + 60 at 8 METs
    assert abs(effective_rate_bpm(ex) - 130.0) < 130.0 * 4 * 0.24 / np.sqrt(ex['rr_s'].size)
    np.testing.assert_allclose(ex['met'], 8.0)


def model_pvn_at_8_mets(mean_hr_bpm, beats=300):
    """Time-averaged beat-mean P_pvn of the AF patient at 8 METs and a fixed mean rate (model only)."""
    from af_hemo_ros.model import Simulator, default_parameters, parameters_at_met
    from af_hemo_ros.patient.rhythm import make_rhythm
    sim = Simulator(parameters_at_met(default_parameters(), 8.0), atria_active=False)
    sim.run_beats(np.full(100, 60.0 / mean_hr_bpm))                 # settle
    rr = make_rhythm('af', seed=SEED).rr_series(mean_hr_bpm, beats)
    m = sim.run_beats(rr)
    return float(np.sum(rr * m['p_pvn_mean']) / np.sum(rr))


def test_pvn_pi_holds_pvn_under_the_limit_where_the_uncontrolled_patient_exceeds_it(tmp_path):
    # The limit lies halfway between what the model gives at the HHR and the SHR 8-MET rates,
    # so the uncontrolled HHR patient (160 bpm) is above it and a lower rate can meet it.
    p_hhr, p_shr = model_pvn_at_8_mets(160.0), model_pvn_at_8_mets(130.0)
    assert p_hhr > p_shr + 0.3, f'P_pvn barely depends on HR at 8 METs ({p_shr:.2f} vs {p_hhr:.2f})'
    limit = round(0.5 * (p_hhr + p_shr), 2)
    protocol = [{'met': 8, 'duration_s': 60}]
    controller = {'type': 'pvn_pi', 'parameters': {'pvn_limit_mmhg': limit}}
    _, free = run(tmp_path, controller, protocol, with_controller=False)  # 1 -> 8 METs at t = 0
    _, ctrl = run(tmp_path, controller, protocol)
    free, ctrl = window(free, 20.0, 60.0), window(ctrl, 20.0, 60.0)
    print(f'8 METs, HHR patient: model P_pvn {p_hhr:.2f} mmHg at 160 bpm, {p_shr:.2f} at 130 bpm; '
          f'limit {limit:.2f}; uncontrolled {time_mean(free, "p_pvn_mean"):.2f} mmHg at '
          f'{effective_rate_bpm(free):.1f} bpm (CO {time_mean(free, "co"):.2f}); controlled '
          f'{time_mean(ctrl, "p_pvn_mean"):.2f} mmHg at {effective_rate_bpm(ctrl):.1f} bpm '
          f'(CO {time_mean(ctrl, "co"):.2f})')
    np.testing.assert_allclose(free['mean_heart_rate_bpm'], 160.0)  # the exercise rule
    assert time_mean(free, 'p_pvn_mean') > limit
    assert time_mean(ctrl, 'p_pvn_mean') < limit
    # it backs off just enough: the rate stays well above the resting rate, CO stays up
    assert 110.0 < effective_rate_bpm(ctrl) < effective_rate_bpm(free)
    assert time_mean(ctrl, 'co') > 0.85 * time_mean(free, 'co')


def test_controller_console_script_stops_cleanly_on_ctrl_c():
    from ros_helpers import RosHarness
    proc = subprocess.Popen([sys.executable, '-m', 'af_hemo_ros.controllers.fixed_rate',
                             '--ros-args', '-p', 'target_bpm:=95'],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        # Ctrl-C once the controller is up (its node is in the graph: the signal handling is
        # installed before it), however long the imports take on a busy machine
        with RosHarness('ctrl_c_probe') as ros:
            assert ros.spin_until(lambda: 'fixed_rate_controller' in ros.probe.get_node_names()
                                  or proc.poll() is not None, 60)
        assert proc.poll() is None, proc.communicate()[1]
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=15)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, err
    assert 'Traceback' not in err


def test_scenario_command_scores_both_runs_and_records_them(tmp_path, capsys):
    path = tmp_path / 'e2e.yaml'
    path.write_text(f"""
name: e2e
seed: {SEED}
patient: {{resting_heart_rate_bpm: 100}}
controller: {{type: fixed_rate, parameters: {{target_bpm: 90}}}}
protocol:
  - {{met: 1, duration_s: 10}}
  - {{met: 8, duration_s: 30, ramp_s: 5}}
score: {{pvn_limits_mmhg: [15, 18], skip_s: 2}}
""")
    out = tmp_path / 'out'
    assert cli.main(['scenario', str(path), '--out', str(out), '--rtf', str(RTF)]) == 0
    text = capsys.readouterr().out
    assert 'score card: e2e' in text and 'uncontrolled' in text
    assert 'timeline (controlled, uncontrolled) written to' in text
    assert (out / 'timeline.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    card = json.loads((out / 'scorecard.json').read_text())
    runs = card['runs']
    assert set(runs) == {'controlled', 'uncontrolled'}
    for label, r in runs.items():
        assert r['simulated_s'] >= 40.0 and r['achieved_rtf'] > 0
        assert [s['step'] for s in r['score']['steps']] == [1, 2]
        assert r['steps_requested_at_s'][0] == 0.0 and 10.0 <= r['steps_requested_at_s'][1] < 20.0
        bag = Path(r['bag'])
        assert bag.parent == out and (bag / 'metadata.yaml').is_file()
        assert list(bag.glob('*.mcap'))
    ctrl, free = runs['controlled']['score'], runs['uncontrolled']['score']
    assert runs['controlled']['commands_sent'] > 0 and runs['uncontrolled']['commands_sent'] == 0
    # at 8 METs the uncontrolled HHR patient runs at 160 bpm, the controlled one at 90 bpm
    assert free['steps'][1]['HR_mean_bpm'] > ctrl['steps'][1]['HR_mean_bpm'] + 30.0
    assert free['steps'][1]['met_mean'] > 6.0 and ctrl['steps'][1]['met_mean'] > 6.0
    # the score card counts the beats the bag holds
    from af_hemo_ros.recording.reader import RecordingReader
    recorded = [m for m in RecordingReader(runs['controlled']['bag']).messages()
                if m.topic == '/virtual_patient/beat']
    assert len(recorded) >= ctrl['beats']


def docs_code_blocks():
    """The python code blocks of docs/controllers.md, keyed by their first-line file name."""
    text = (Path(__file__).parents[1] / 'docs' / 'controllers.md').read_text()
    blocks = {}
    for block in text.split('```python\n')[1:]:
        code = block.split('```')[0]
        first = code.splitlines()[0]
        if first.startswith('# ') and first.split()[1].endswith('.py'):
            blocks[first.split()[1]] = code
    return blocks


def test_documented_minimal_controller_runs_in_a_scenario(tmp_path, monkeypatch):
    (tmp_path / 'my_controller.py').write_text(docs_code_blocks()['my_controller.py'])
    monkeypatch.syspath_prepend(str(tmp_path))
    _, beats = run(tmp_path, {'type': 'my_controller:CappedRate'},
                   [{'met': 1, 'duration_s': 10}, {'met': 8, 'duration_s': 20}])
    # The cap, judged without assuming how soon the controller reacts (on a starved machine the
    # step and the controller's first capped command land later in simulation time): during the
    # 8-MET step no beat is above the cap, and the last 10 beats are exactly at it.
    t_step = float(beats['t_start_s'][np.flatnonzero(beats['met'] == 8.0)[0]])
    rest, ex = window(beats, 3.0, min(10.0, t_step)), window(beats, t_step, 30.0)
    np.testing.assert_allclose(rest['mean_heart_rate_bpm'], 100.0)   # the rule, under the cap
    assert np.all(ex['mean_heart_rate_bpm'] <= 120.0)                # never above the cap
    np.testing.assert_allclose(ex['mean_heart_rate_bpm'][-10:], 120.0)  # capped (the rule: 160)


def test_documented_external_controller_is_scored(tmp_path, capsys):
    script = tmp_path / 'rate_response.py'
    script.write_text(docs_code_blocks()['rate_response.py'])
    path = tmp_path / 'ext.yaml'
    path.write_text('name: ext\nseed: 2\npatient: {resting_heart_rate_bpm: 100}\n'
                    'protocol: [{met: 1, duration_s: 10}, {met: 5, duration_s: 15}]\n')
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        status = cli.main(['scenario', str(path), '--out', str(tmp_path / 'out'), '--no-record',
                           '--external-controller', '--rtf', str(RTF)])
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()
    assert status == 0
    card = json.loads((tmp_path / 'out' / 'scorecard.json').read_text())
    assert card['controller']['type'] == 'external'
    steps_ctrl = card['runs']['controlled']['score']['steps']
    steps_free = card['runs']['uncontrolled']['score']['steps']
    # 70 + 10 (MET - 1): 70 bpm at rest, 110 at 5 METs; the baseline keeps its rule (100 / 130)
    assert steps_ctrl[0]['HR_mean_bpm'] < steps_free[0]['HR_mean_bpm'] - 15.0
    assert steps_ctrl[1]['HR_mean_bpm'] < steps_free[1]['HR_mean_bpm'] - 10.0


class SlowFixedRate(FixedRateController):
    """A fixed-rate controller whose beat callback takes 0.3 s of wall time: at 20x that is
    6 s of simulation, what a stalled process on a busy machine looks like to the loop."""

    def on_beat(self, msg) -> None:
        time.sleep(0.3)     # not synchronisation: the stall under test


def test_a_stalled_loop_keeps_the_patient_within_two_beats(tmp_path):
    res, beats = run(tmp_path, {'type': 'test_controllers_loop:SlowFixedRate', 'parameters': {'target_bpm': 85}},
                     [{'met': 1, 'duration_s': 12}])
    assert res.commands_sent > 0 and beats['rr_s'].size > 5
    # the patient waited for the controller: never more than LOCKSTEP_BEATS_AHEAD beats past
    # what it had seen (without the hold: one stall = 6 s of simulation unseen)
    assert res.max_lag_s <= LOCKSTEP_BEATS_AHEAD * float(np.max(beats['rr_s'])) + 1e-6, res.max_lag_s
