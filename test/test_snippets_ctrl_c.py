"""What users copy stops quietly on Ctrl-C: every rclpy snippet of README.md and docs/*.md,
and examples/record_protocol.py, exit 0 after SIGINT without a traceback.

Each program is interrupted only once it is visibly running (its node's subscription to the
patient's beats, or the service client it waits on, is in the ROS graph — its last set-up step
before spinning or waiting —, or it printed the line that says where it is), so the test does not race the program's start-up: a SIGINT between
create_node and create_subscription makes rclpy's handler shut the context down under the
program (seen once under load: RCLError "context is invalid").
"""
import re
import select
import signal
from pathlib import Path

import pytest
from af_hemo_msgs.msg import BeatMetrics
from std_msgs.msg import Float64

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
    # each has the set-up step the Ctrl-C test waits for
    assert all(f"'{BEATS}'" in p.values[0] or f"'{SET_EXERCISE}'" in p.values[0]
               or 'AsyncParameterClient' in p.values[0] or 'RateController' in p.values[0]
               for p in SNIPPETS)
    assert {'watch', 'rate_response', 'coach', 'tuner'} <= ids, ids


BEATS, SET_EXERCISE = '/virtual_patient/beat', '/virtual_patient/set_exercise'
RATE_COMMAND = '/virtual_patient/heart_rate_command'
LAST_PARAMETER_CLIENT = '/virtual_patient/set_parameters_atomically'   # AsyncParameterClient's last


def set_up(probe, node: str) -> bool:
    """Has ``node`` made its last set-up step before spinning or waiting: its subscription to
    the beats, or its set_exercise client (coach), or its parameter clients (tuner)? No patient
    runs here, so the client snippets are interrupted inside wait_for_service(s)."""
    if node not in probe.get_node_names():
        return False
    try:
        topics = probe.get_subscriber_names_and_types_by_node(node, '/')
        clients = probe.get_client_names_and_types_by_node(node, '/')
    except Exception:          # the node left the graph between the calls
        return False
    return (any(name == BEATS for name, _ in topics)
            or any(name in (SET_EXERCISE, LAST_PARAMETER_CLIENT) for name, _ in clients))


def ignore_sigint():
    """The child starts with SIGINT ignored, as a program started with ``&`` from a shell script
    does: Python then installs no KeyboardInterrupt handler, so the SIGINT only reaches rclpy's
    own handler, which shuts the context down under whatever call is running (the path a
    terminal's Ctrl-C also takes when it lands inside an rclpy call)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


# 'background' only for the snippets that wait on a service, the call rclpy's shutdown lands in
# deterministically there. A subscription snippet's SIGINT lands in the first milliseconds of
# rclpy.spin, where rclpy's own executor start-up races the shutdown when Python ignores SIGINT
# (seen under load, 2 of ~60 runs: a hang, an error from wait_for_ready_callbacks) — outside the
# snippet's code; with a terminal's handler those snippets are tested above.
WAITING = [p for p in SNIPPETS if 'wait_for_service' in p.values[0]]


def spin_until_it_handled_a_beat(ros, proc, code: str) -> bool:
    """For a snippet that spins on the beats (``rclpy.spin(node)``): publish beats until it has
    visibly handled one (printed a line, or published a rate command), i.e. it is inside
    rclpy.spin's wait. A SIGINT in spin's first milliseconds instead can hit a race inside
    rclpy's executor start-up (its wake-up is registered after the signal was handled: the wait
    never returns; seen once in a clean-clone run) — not the snippet's code, and not what a
    user's Ctrl-C meets. Other snippets: True at once."""
    if 'rclpy.spin(node)' not in code:
        return True
    commands = []
    beats = ros.probe.create_publisher(BeatMetrics, BEATS, 10)
    listener = ros.probe.create_subscription(Float64, RATE_COMMAND, commands.append, 10)
    out = proc.stdout.fileno()

    def handled() -> bool:
        if commands or select.select([out], [], [], 0)[0] or proc.poll() is not None:
            return True
        beats.publish(BeatMetrics(heart_rate_bpm=70.0, met=1.0))
        return False
    try:
        return ros.spin_until(handled, 60)
    finally:
        ros.probe.destroy_publisher(beats)
        ros.probe.destroy_subscription(listener)


def interrupt_once_running(ros, tmp_path, code: str, node: str, **popen_kwargs):
    """Run the snippet, SIGINT it once it is set up; it must exit 0 without a traceback."""
    script = tmp_path / 'snippet.py'
    script.write_text(code)
    with managed_process(['python', str(script)], cwd=tmp_path, **popen_kwargs) as proc:
        running = ros.spin_until(lambda: set_up(ros.probe, node) or proc.poll() is not None, 60)
        if running and proc.poll() is None:
            running = spin_until_it_handled_a_beat(ros, proc, code)
        if not running or proc.poll() is not None:
            proc.kill()
            pytest.fail(f'{node} did not get going: {proc.communicate(timeout=30)[1]}')
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    assert 'Traceback' not in err and 'KeyboardInterrupt' not in err, err
    assert 'Exception' not in err, err


@pytest.mark.parametrize('code, node', SNIPPETS)
def test_snippet_exits_0_quietly_on_ctrl_c(ros, tmp_path, code, node):
    interrupt_once_running(ros, tmp_path, code, node)


@pytest.mark.parametrize('code, node', WAITING)
def test_waiting_snippet_exits_0_quietly_when_rclpy_shuts_down_under_it(ros, tmp_path, code, node):
    interrupt_once_running(ros, tmp_path, code, node, preexec_fn=ignore_sigint)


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
