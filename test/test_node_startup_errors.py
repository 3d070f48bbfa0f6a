"""Start-up file errors of `virtual_patient` / `af-hemo run`: one line on stderr, exit 2."""
import pytest

from ros_helpers import managed_process


def run_to_exit(args, timeout_s=60):
    with managed_process(args) as proc:
        out, err = proc.communicate(timeout=timeout_s)
    return proc.returncode, out, err


@pytest.mark.parametrize('command', [['virtual_patient'], ['af-hemo', 'run', '--quiet']])
@pytest.mark.parametrize('ros_args, expected', [
    (['-p', 'parameters_file:=/nonexistent.yaml'], '/nonexistent.yaml'),
    (['--params-file', '/nonexistent.yaml'], '/nonexistent.yaml'),
])
def test_missing_files_are_one_line_and_exit_2(command, ros_args, expected):
    code, out, err = run_to_exit([*command, '--ros-args', *ros_args])
    assert code == 2, err
    assert 'Traceback' not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and expected in lines[0] and 'error' in lines[0], err


def test_unreadable_parameter_files_are_one_line_and_exit_2(tmp_path):
    bad_yaml = tmp_path / 'bad.yaml'
    bad_yaml.write_text('a: [1, 2\n')
    not_params = tmp_path / 'list.yaml'
    not_params.write_text('- 1\n- 2\n')
    for path in (bad_yaml, not_params, tmp_path):          # broken YAML, wrong shape, a directory
        code, _out, err = run_to_exit(['virtual_patient', '--ros-args', '-p', f'parameters_file:={path}'])
        assert code == 2 and 'Traceback' not in err, err
        lines = err.strip().splitlines()
        assert len(lines) == 1 and str(path) in lines[0], err
