"""Start patients + the Foxglove server (+ the monitor page) as subprocesses for dashboard tests."""
from __future__ import annotations

import contextlib

from af_hemo_ros.ros.dashboards import BRIDGE_READY, MONITOR_READY, wait_for_line
from ros_helpers import managed_process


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
        bridge = stack.enter_context(managed_process(['af-hemo', 'bridge', '--port', '0',
                                                      '--discovery-period', '0.5']))
        url = wait_for_line(bridge, BRIDGE_READY)
        monitor_url = None
        if monitor:
            page = stack.enter_context(managed_process(['af-hemo', 'monitor', '--port', '0',
                                                        '--bridge-url', url]))
            monitor_url = wait_for_line(page, MONITOR_READY)
        procs['bridge'] = bridge
        yield url, monitor_url, procs
