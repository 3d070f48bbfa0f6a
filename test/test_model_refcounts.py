"""model/refcounts.py: numba's reference counts are atomic by default (plain ones leak), plain
on request (AF_HEMO_PLAIN_REFCOUNTS=1, benchmarks), the results bit-identical, and the condition that makes plain counts exact
(no kernel releases the GIL) holds for the whole package."""
import json
import os
import re
import subprocess
import sys
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent.parent / 'af_hemo_ros'

PROBE = '''
import json, numpy as np
from af_hemo_ros.model import Simulator
from af_hemo_ros.model.refcounts import plain_refcounts
m = Simulator(atria_active=False).run_beats(np.array([0.8, 0.62, 0.95]))
print(json.dumps({'plain': plain_refcounts(), 'metrics': m.tobytes().hex()}))
'''


def _probe(atomic: bool) -> dict:
    env = dict(os.environ)
    env.pop('AF_HEMO_ATOMIC_REFCOUNTS', None)
    env.pop('AF_HEMO_PLAIN_REFCOUNTS', None)
    if not atomic:
        env['AF_HEMO_PLAIN_REFCOUNTS'] = '1'
    out = subprocess.run([sys.executable, '-c', PROBE], env=env, check=True, capture_output=True,
                         text=True, timeout=600).stdout
    return json.loads(out.splitlines()[-1])


def test_atomic_refcounts_by_default_plain_on_request_and_the_same_numbers():
    plain, atomic = _probe(atomic=False), _probe(atomic=True)
    assert plain['plain'] is True and atomic['plain'] is False
    assert plain['metrics'] == atomic['metrics']


def test_no_compiled_code_releases_the_gil():
    offenders = [f'{p.relative_to(PACKAGE_DIR)}:{n}' for p in PACKAGE_DIR.rglob('*.py')
                 for n, line in enumerate(p.read_text().splitlines(), 1)
                 if re.search(r'nogil\s*=\s*True|parallel\s*=\s*True|\bprange\b', line)]
    assert offenders == []
