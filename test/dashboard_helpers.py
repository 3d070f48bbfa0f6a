"""Start patients + the Foxglove server (+ the monitor page) as subprocesses for dashboard tests."""
from __future__ import annotations

import contextlib
import selectors
import time

from ros_helpers import managed_process

BRIDGE_READY = 'af-hemo bridge: Foxglove WebSocket server on '
MONITOR_READY = 'af-hemo monitor: bedside monitor on '


def wait_for_line(proc, prefix: str, timeout_s: float = 60.0) -> str:
    """The first stdout line of ``proc`` that starts with ``prefix`` (rest of it returned)."""
    deadline = time.monotonic() + timeout_s
    seen = []
    with selectors.DefaultSelector() as sel:
        sel.register(proc.stdout, selectors.EVENT_READ)
        while time.monotonic() < deadline:
            if not sel.select(timeout=max(0.0, deadline - time.monotonic())):
                continue
            line = proc.stdout.readline()
            if not line:
                raise RuntimeError(f'{proc.args[0]} exited ({proc.wait()}) before printing {prefix!r}; '
                                   f'stdout {seen}, stderr {proc.stderr.read()[-2000:]}')
            seen.append(line)
            if line.startswith(prefix):
                return line[len(prefix):].strip()
    raise TimeoutError(f'no {prefix!r} line from {proc.args[0]} within {timeout_s:g} s: {seen}')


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
