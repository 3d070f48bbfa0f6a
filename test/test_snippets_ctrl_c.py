"""What users copy stops quietly on Ctrl-C: every rclpy snippet of README.md and docs/*.md,
and examples/record_protocol.py, exit 0 after SIGINT without a traceback.

Each program is interrupted only once it is visibly running (its node is in the ROS graph, or
it printed the line that says where it is), so the test does not race the program's start-up.
"""
import re
import signal
from pathlib import Path

import pytest

from ros_helpers import RosHarness, managed_process

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / 'README.md', *sorted((ROOT / 'docs').glob('*.md'))]


def ros_snippets():
    """(id, code, node name) of the python blocks that run an rclpy node."""
    found = []
    for path in DOCS:
        blocks = path.read_text().split('```python\n')[1:]
        for i, block in enumerate(blocks):
            code = block.split('```')[0]
            if 'rclpy' not in code and 'run_controller' not in code:
                continue
            name = re.search(r"create_node\(\s*'(\w+)'", code)
            cls = re.search(r'^class (\w+)\(RateController\)', code, re.M)
            if name is None and cls is None:
                continue
            node = name.group(1) if name else re.sub(r'(?<!^)(?=[A-Z])', '_', cls.group(1)).lower()
            found.append(pytest.param(code, node, id=f'{path.name}-{i}-{node}'))
    return found


SNIPPETS = ros_snippets()


@pytest.fixture(scope='module')
def ros():
    with RosHarness('snippet_probe') as harness:
        yield harness


def test_the_docs_have_the_snippets_users_copy():
    ids = {p.id.split('-', 2)[2] for p in SNIPPETS}
    assert {'watch', 'rate_response', 'coach', 'tuner'} <= ids, ids


@pytest.mark.parametrize('code, node', SNIPPETS)
def test_snippet_exits_0_quietly_on_ctrl_c(ros, tmp_path, code, node):
    script = tmp_path / 'snippet.py'
    script.write_text(code)
    with managed_process(['python', str(script)], cwd=tmp_path) as proc:
        running = ros.spin_until(lambda: node in ros.probe.get_node_names() or proc.poll() is not None, 60)
        assert running and proc.poll() is None, proc.communicate()[1]
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    assert 'Traceback' not in err and 'KeyboardInterrupt' not in err, err
    assert 'Exception' not in err, err


def test_record_protocol_example_exits_0_quietly_on_ctrl_c(tmp_path):
    marker = 'recording '                          # "recording <bag>": the protocol is running
    with managed_process(['python', str(ROOT / 'examples' / 'record_protocol.py'), '--beats', '50',
                          '--warmup', '2', '--jobs', '2', '--rtf', '100', '--out', str(tmp_path)]) as proc:
        seen = []
        for line in proc.stdout:
            seen.append(line)
            if line.startswith(marker):
                break
        assert proc.poll() is None, ''.join(seen) + proc.communicate()[1]
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert 'Traceback' not in err and 'KeyboardInterrupt' not in err, err
    assert 'interrupted' in err
    bags = [p for p in (tmp_path / 'recordings').iterdir() if p.is_dir()]
    assert len(bags) == 1 and (bags[0] / 'metadata.yaml').is_file()    # the bag was finished
