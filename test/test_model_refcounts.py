"""model/refcounts.py: numba's reference counts are plain by default and atomic on request
(AF_HEMO_ATOMIC_REFCOUNTS=1), the results bit-identical, every array the kernels allocate is
freed in both modes (numba's own non-atomic switch frees none: the probe sees that), and the
condition that makes plain counts exact (no kernel releases the GIL) holds for the whole package."""
import json
import os
import re
import subprocess
import sys
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent.parent / 'af_hemo_ros'

# numba counts allocations and frees of its arrays with NUMBA_NRT_STATS=1 (set before import)
PROBE = '''
import json, sys, numpy as np
if sys.argv[1] == 'numba-switch':        # numba's own non-atomic mode, as before this module's fix
    from numba.core.runtime import nrtdynmod
    nrtdynmod._disable_atomicity = 1
from numba.core.runtime import rtsys
from af_hemo_ros.model import Simulator
from af_hemo_ros.model.refcounts import plain_refcounts
sim = Simulator(atria_active=False)
sim.run_beats(np.array([0.8]))
before = rtsys.get_allocation_stats()
m = sim.run_beats(np.array([0.8, 0.62, 0.95] * 10))
after = rtsys.get_allocation_stats()
print(json.dumps({'plain': plain_refcounts(), 'metrics': m.tobytes().hex(),
                  'allocated': after.alloc - before.alloc, 'freed': after.free - before.free}))
'''


def _probe(mode: str) -> dict:
    env = dict(os.environ, NUMBA_NRT_STATS='1')
    env.pop('AF_HEMO_ATOMIC_REFCOUNTS', None)
    if mode != 'default':
        env['AF_HEMO_ATOMIC_REFCOUNTS'] = '1'
    out = subprocess.run([sys.executable, '-c', PROBE, mode], env=env, check=True,
                         capture_output=True, text=True, timeout=600).stdout
    return json.loads(out.splitlines()[-1])


def test_plain_refcounts_by_default_atomic_on_request_and_the_same_numbers():
    plain, atomic = _probe('default'), _probe('atomic')
    assert plain['plain'] is True and atomic['plain'] is False
    assert plain['metrics'] == atomic['metrics']


def test_every_array_the_kernels_allocate_is_freed_with_plain_counts():
    plain, atomic, numba_switch = _probe('default'), _probe('atomic'), _probe('numba-switch')
    assert plain['allocated'] > 0
    assert plain['freed'] == plain['allocated'] == atomic['allocated'] == atomic['freed']
    # the probe sees the leak it guards against: numba's own switch never frees an array
    assert numba_switch['plain'] is False and numba_switch['allocated'] == plain['allocated']
    assert numba_switch['freed'] == 0


def test_no_compiled_code_releases_the_gil():
    offenders = [f'{p.relative_to(PACKAGE_DIR)}:{n}' for p in PACKAGE_DIR.rglob('*.py')
                 for n, line in enumerate(p.read_text().splitlines(), 1)
                 if re.search(r'nogil\s*=\s*True|parallel\s*=\s*True|\bprange\b', line)]
    assert offenders == []


def test_atomic_counts_only_on_request():
    from af_hemo_ros.model.refcounts import plain_requested
    assert plain_requested({}) and plain_requested({'AF_HEMO_ATOMIC_REFCOUNTS': '0'})
    assert not plain_requested({'AF_HEMO_ATOMIC_REFCOUNTS': '1'})
