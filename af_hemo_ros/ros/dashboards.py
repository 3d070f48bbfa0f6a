"""The live dashboards next to the node in ``af-hemo run`` (``make run``).

Starts the Foxglove WebSocket server (``af-hemo bridge``) and the bedside-monitor page
(``af-hemo monitor``) as child processes — separate processes, so serving clients never takes
CPU time or the GIL from the patient's pacing — waits until both listen, prints their two
addresses, and stops them when the node stops (they also die with it: PR_SET_PDEATHSIG).
"""
from __future__ import annotations

import argparse
import collections
import contextlib
import ctypes
import os
import selectors
import signal
import subprocess
import sys
import threading
import time

from af_hemo_ros.errors import CliError
from af_hemo_ros.ros.web_address import DEFAULT_HOST, check_bind_address

BRIDGE_PORT = 8765
MONITOR_PORT = 8080
BRIDGE_READY = 'af-hemo bridge: Foxglove WebSocket server on '
MONITOR_READY = 'af-hemo monitor: bedside monitor on '
START_TIMEOUT_S = 60.0
STOP_TIMEOUT_S = 5.0
TAIL_LINES = 50
_PR_SET_PDEATHSIG = 1


def add_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group('live dashboards')
    group.add_argument('--no-dashboards', action='store_true',
                       help='do not start the Foxglove server and the monitor page')
    group.add_argument('--host', default=DEFAULT_HOST,
                       help=f'address both listen on (default {DEFAULT_HOST}; e.g. 0.0.0.0 exposes '
                            'the patient and its controls to the network)')
    group.add_argument('--bridge-port', type=int, default=BRIDGE_PORT,
                       help=f'Foxglove WebSocket server port (default {BRIDGE_PORT})')
    group.add_argument('--monitor-port', type=int, default=MONITOR_PORT,
                       help=f'bedside-monitor page port (default {MONITOR_PORT})')


def wait_for_line(proc: subprocess.Popen, prefix: str, timeout_s: float = START_TIMEOUT_S) -> str:
    """The rest of the first stdout line of ``proc`` starting with ``prefix``.

    Reads the pipe's file descriptor directly (a buffered readline could hold the next lines
    where select() does not see them). RuntimeError (with the child's stderr when piped) if the
    child exits first, TimeoutError after ``timeout_s``. Lines after the one found are dropped.
    """
    deadline = time.monotonic() + timeout_s
    fd = proc.stdout.fileno()
    pending, seen = b'', []
    with selectors.DefaultSelector() as sel:
        sel.register(fd, selectors.EVENT_READ)
        while time.monotonic() < deadline:
            if not sel.select(timeout=max(0.0, deadline - time.monotonic())):
                continue
            chunk = os.read(fd, 65536)
            if not chunk:
                err = proc.stderr.read().strip() if proc.stderr is not None else ''
                raise RuntimeError(f'exited with status {proc.wait()} before it was ready'
                                   + (f': {err.splitlines()[-1]}' if err else ''))
            pending += chunk
            while b'\n' in pending:
                raw, pending = pending.split(b'\n', 1)
                line = raw.decode(errors='replace')
                seen.append(line)
                if line.startswith(prefix):
                    return line[len(prefix):].strip()
    raise TimeoutError(f'not ready within {timeout_s:g} s (printed {seen})')


def _die_with_parent() -> None:      # runs in the child between fork and exec
    try:
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    except (OSError, AttributeError):
        pass


def _start(argv: list[str]) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, '-m', 'af_hemo_ros.cli', *argv], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=_die_with_parent)


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


@contextlib.contextmanager
def started(args: argparse.Namespace):
    """Run the dashboards for the duration of the block (nothing with ``--no-dashboards``)."""
    if getattr(args, 'no_dashboards', True):
        yield None
        return
    check_bind_address(args.host, args.bridge_port, 'bridge-port', warn=False)   # the servers warn
    check_bind_address(args.host, args.monitor_port, 'monitor-port', warn=False)
    procs = []
    stopping = threading.Event()

    def ready(proc, prefix, what, flag) -> str:
        try:
            return wait_for_line(proc, prefix)
        except (RuntimeError, TimeoutError) as exc:
            raise CliError(f'{what} did not start ({exc}); choose another {flag} '
                           'or run with --no-dashboards') from None
    try:
        procs.append(_start(['bridge', '--host', args.host, '--port', str(args.bridge_port)]))
        bridge_url = ready(procs[0], BRIDGE_READY, 'the Foxglove server', '--bridge-port')
        bridge_port = int(bridge_url.rsplit(':', 1)[1])     # the real one when asked for port 0
        procs.append(_start(['monitor', '--host', args.host, '--port', str(args.monitor_port),
                             '--bridge-port', str(bridge_port)]))
        urls = [bridge_url, ready(procs[1], MONITOR_READY, 'the monitor page', '--monitor-port')]
        print(f'Foxglove WebSocket server: {urls[0]}  (Foxglove: Open connection > Foxglove WebSocket)\n'
              f'bedside monitor:           {urls[1]}', flush=True)
        # The console belongs to the patient: the servers' own log lines (clients coming and
        # going, refusals - which their clients get as status messages) are kept, not shown,
        # unless a server dies while the patient runs.
        for proc, what in zip(procs, ('the Foxglove server', 'the monitor page')):
            tail = collections.deque(maxlen=TAIL_LINES)
            threading.Thread(target=_drain, args=(proc.stdout, tail), daemon=True).start()
            threading.Thread(target=_drain, args=(proc.stderr, tail), daemon=True).start()
            threading.Thread(target=_report_death, args=(proc, what, tail, stopping), daemon=True).start()
        yield urls
    finally:
        stopping.set()
        for proc in procs:
            _stop(proc)


def _drain(stream, tail: collections.deque) -> None:
    for line in stream:
        tail.append(line)


def _report_death(proc: subprocess.Popen, what: str, tail: collections.deque,
                  stopping: threading.Event) -> None:
    code = proc.wait()
    if not stopping.is_set():
        last = ''.join(list(tail)[-5:]).rstrip()
        print(f'af-hemo run: {what} stopped (exit status {code}); the patient runs on'
              + (f'. Its last output:\n{last}' if last else ''), file=sys.stderr, flush=True)
