"""`af-hemo scenario` input that used to end in a traceback: one line naming the cause, exit 2."""
import pytest

from af_hemo_ros import cli

GOOD = """
name: t
seed: 3
controller: {type: fixed_rate, parameters: {target_bpm: 90}}
protocol:
  - {met: 1, duration_s: 10}
"""


def run_cli(tmp_path, capsys, text=None, data=None, *extra):
    path = tmp_path / 'bad.yaml'
    if data is not None:
        path.write_bytes(data)
    else:
        path.write_text(text)
    status = cli.main(['scenario', str(path), '--out', str(tmp_path / 'out'), *extra])
    return status, capsys.readouterr().err, path


@pytest.mark.parametrize('text, expected', [
    (GOOD.replace('name: t', 'name: ' + 'n' * 300), 'name too long'),
    (GOOD.replace('fixed_rate, parameters: {target_bpm: 90}', '"collections:OrderedDict"'),
     'collections:OrderedDict is not a ROS node class'),
    (GOOD.replace('fixed_rate, parameters: {target_bpm: 90}',
                  '"af_hemo_ros.controllers.base:RateController"'),
     'does not implement compute_rate_bpm'),
])
def test_bad_names_and_controller_classes_are_one_line(tmp_path, capsys, text, expected):
    status, err, _ = run_cli(tmp_path, capsys, text)
    assert status == 2, err
    assert expected in err and 'Traceback' not in err and err.count('\n') == 1, err


def test_non_utf8_scenario_names_the_file(tmp_path, capsys):
    status, err, path = run_cli(tmp_path, capsys, data=GOOD.encode().replace(b'name: t', b'name: \xff\xfe'))
    assert status == 2 and str(path) in err and 'UTF-8' in err and err.count('\n') == 1, err


def test_the_rhythm_refusal_does_not_echo_a_huge_value(tmp_path, capsys):
    text = GOOD.replace('seed: 3', 'seed: 3\npatient: {rhythm: ' + 'x' * 10_000 + '}')
    status, err, _ = run_cli(tmp_path, capsys, text, None, '--no-controller-baseline')
    assert status == 2 and 'rhythm must be one of' in err and 'Traceback' not in err, err[:500]
    assert len(err) < 500 and '…' in err and err.count('\n') == 1, err[:500]
