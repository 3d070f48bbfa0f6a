"""Scenario files: the shipped ones are valid, bad ones fail with one clear line and exit 2."""
from pathlib import Path

import pytest

from af_hemo_ros import cli
from af_hemo_ros.controllers.scenario import CONTROLLERS, load_scenario, parse_scenario

SCENARIOS = sorted((Path(__file__).parents[1] / 'config' / 'scenarios').glob('*.yaml'))

GOOD = """
name: t
seed: 3
patient: {resting_heart_rate_bpm: 100}
controller: {type: fixed_rate, parameters: {target_bpm: 90}}
protocol:
  - {met: 1, duration_s: 10}
  - {met: 8, duration_s: 20, ramp_s: 5}
"""


def test_shipped_scenarios_are_valid():
    assert len(SCENARIOS) >= 3
    types = set()
    for path in SCENARIOS:
        scenario = load_scenario(path)
        assert scenario.name == path.stem
        assert scenario.duration_s > 0
        types.add(scenario.controller_type)
    assert set(CONTROLLERS) <= types  # every example controller has a shipped scenario


def test_defaults_and_values():
    import yaml
    s = parse_scenario(yaml.safe_load(GOOD))
    assert s.seed == 3 and s.real_time_factor == 50.0 and s.controller_type == 'fixed_rate'
    assert s.protocol[0] == {'met': 1.0, 'duration_s': 10.0, 'ramp_s': 0.0}
    assert s.duration_s == 30.0 and s.pvn_limits_mmhg == [15.0, 18.0]


def run_cli(tmp_path, text, capsys):
    path = tmp_path / 'bad.yaml'
    path.write_text(text)
    status = cli.main(['scenario', str(path), '--out', str(tmp_path / 'out')])
    return status, capsys.readouterr().err


@pytest.mark.parametrize('text, expected', [
    ('protocol: [{met: 1, duration_s: 10}\n', 'not valid YAML'),
    (GOOD.replace('duration_s: 20', 'duration_s: -20'), 'protocol step 2: duration_s must be > 0'),
    (GOOD.replace('met: 8', 'met: 9'), 'protocol step 2: met must be <= 8'),
    (GOOD.replace('met: 1,', 'met: 0.5,'), 'protocol step 1: met must be >= 1'),
    (GOOD.replace('fixed_rate', 'bang_bang'), "controller type 'bang_bang' is unknown"),
    (GOOD.replace('ramp_s: 5', 'ramp_s: 50'), 'ramp_s must be <= 20'),
    (GOOD.replace('duration_s: 10}', 'duration: 10}'), 'unknown key(s) duration'),
    (GOOD.replace('seed: 3', 'seed: -1'), 'seed must be a non-negative integer'),
    (GOOD + 'real_time_factor: 500\n', 'real_time_factor must be <= 100'),
    ('name: t\n', 'protocol must be a non-empty list'),
    ('- just\n- a list\n', 'scenario must be a mapping'),
    (GOOD.replace('{resting_heart_rate_bpm: 100}', '{seed: 4}'), 'patient: seed is set by the runner'),
    (GOOD.replace('fixed_rate', 'no_such_module_xyz:Controller'), 'cannot import no_such_module_xyz'),
])
def test_invalid_scenario_is_a_clean_error(tmp_path, capsys, text, expected):
    status, err = run_cli(tmp_path, text, capsys)
    assert status == 2
    assert expected in err, err
    assert err.count('\n') == 1 and 'Traceback' not in err
    assert not (tmp_path / 'out').exists()  # nothing was started or written


def test_missing_file(tmp_path, capsys):
    status = cli.main(['scenario', str(tmp_path / 'nope.yaml')])
    err = capsys.readouterr().err
    assert status == 2 and 'scenario file not found' in err


def test_bad_rtf_option(tmp_path, capsys):
    path = tmp_path / 'ok.yaml'
    path.write_text(GOOD)
    status = cli.main(['scenario', str(path), '--rtf', '0', '--out', str(tmp_path / 'out')])
    assert status == 2 and '--rtf must be >= 0.1' in capsys.readouterr().err
    assert not (tmp_path / 'out').exists()
