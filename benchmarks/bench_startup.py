"""Start-up time of ``af-hemo run``: first start (numba compiles the model) vs later starts
(loaded from numba's on-disk cache, ``cache=True``).

    .venv/bin/python benchmarks/bench_startup.py [--starts 3]

Each start is ``af-hemo run --quiet`` in a subprocess with ``NUMBA_CACHE_DIR`` pointing to a
fresh temporary directory shared by all starts of this run (so the first one is a cold cache
and the project's own cache is untouched); the time is from launch to the banner line, then
the node is stopped with SIGINT. Run it on an otherwise idle ROS_DOMAIN_ID.
"""
from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time


def start_once(cache_dir: str) -> tuple[float, bool]:
    """(seconds to the banner, whether it said it was compiling)."""
    exe = os.path.join(os.path.dirname(sys.executable), 'af-hemo')
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir, PYTHONUNBUFFERED='1')
    t0 = time.monotonic()
    # the node alone: --no-dashboards (the Foxglove server and the monitor page start before it)
    proc = subprocess.Popen([exe, 'run', '--quiet', '--no-dashboards'], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                            text=True, env=env)
    compiling = False
    try:
        for line in proc.stdout:
            compiling |= line.startswith('compiling the model')
            if line.startswith('virtual patient '):
                return time.monotonic() - t0, compiling
        raise RuntimeError('af-hemo run exited before its banner')
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=30)
        proc.stdout.close()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--starts', type=int, default=3)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as cache:
        for i in range(args.starts):
            seconds, compiling = start_once(cache)
            kind = 'cold cache' if i == 0 else 'warm cache'
            print(f'start {i + 1} ({kind}): banner after {seconds:.1f} s'
                  f'{"; said compiling the model" if compiling else ""}', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
