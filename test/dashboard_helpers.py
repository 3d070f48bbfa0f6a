"""Start patients + the Foxglove server (+ the monitor page) as subprocesses for dashboard tests."""
from __future__ import annotations

import collections
import contextlib
import threading

from af_hemo_ros.ros.dashboards import BRIDGE_READY, MONITOR_READY, wait_for_line
from ros_helpers import managed_process


def drain(proc) -> collections.deque:
    """Keep reading a child's stdout and stderr so it never blocks on a full pipe (the bridge
    logs every abruptly closed client); the last lines are kept for failure messages."""
    tail = collections.deque(maxlen=200)

    def pump(stream):
        for line in stream:
            tail.append(line)
    for stream in (proc.stdout, proc.stderr):
        threading.Thread(target=pump, args=(stream,), daemon=True).start()
    return tail


@contextlib.contextmanager
def patients_and_bridge(patients=(('', True),), monitor: bool = False, rtf: float | None = None):
    """Yield (bridge_url, monitor_url or None, {namespace: proc}).

    ``patients``: (namespace, publish_clock) pairs; namespace '' is /virtual_patient.
    """
    with contextlib.ExitStack() as stack:
        procs = {}
        for namespace, clock in patients:
            args = ['virtual_patient']
            if rtf is not None:
                args += ['--rtf', str(rtf)]
            args += ['--ros-args', '-p', f'publish_clock:={str(clock).lower()}']
            if namespace:
                args += ['-r', f'__ns:={namespace}']
            procs[namespace] = stack.enter_context(managed_process(args))
            drain(procs[namespace])
        bridge = stack.enter_context(managed_process(['af-hemo', 'bridge', '--port', '0',
                                                      '--discovery-period', '0.5']))
        url = wait_for_line(bridge, BRIDGE_READY)
        bridge_output = drain(bridge)
        monitor_url = None
        if monitor:
            page = stack.enter_context(managed_process(['af-hemo', 'monitor', '--port', '0',
                                                        '--bridge-url', url]))
            monitor_url = wait_for_line(page, MONITOR_READY)
            drain(page)
        procs['bridge'] = bridge
        yield url, monitor_url, procs
        # the server must have survived everything the tests threw at it
        assert bridge.poll() is None, (f'af-hemo bridge exited ({bridge.returncode}): '
                                       f'{"".join(bridge_output)[-3000:]}')
