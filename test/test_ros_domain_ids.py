"""Every ROS_DOMAIN_ID the project picks stays in 0..101 (accepted by Fast DDS on Linux)."""
import re
import subprocess
import sys
from pathlib import Path

import pytest

from af_hemo_ros.ros.domain_id import SAFE_DOMAIN_IDS, checked_domain_id, domain_id_for

ROOT = Path(__file__).resolve().parents[1]


def test_picked_ids_stay_in_range_for_every_key():
    picked = {domain_id_for(pid) for pid in range(0, 5000)}
    assert picked <= set(SAFE_DOMAIN_IDS) and 0 not in picked and len(picked) == 101
    assert {domain_id_for(k, first=0) for k in range(500)} == set(SAFE_DOMAIN_IDS)


@pytest.mark.parametrize('text', ['102', '150', '233', '-1', 'x', ''])
def test_out_of_range_ids_are_refused(text):
    with pytest.raises(ValueError, match='0..101'):
        checked_domain_id(text, 'AF_HEMO_TEST_DOMAIN_ID')
    assert checked_domain_id(' 35 ') == 35


def test_the_benchmark_picks_an_id_in_range():
    code = ('import os, sys; sys.argv = ["bench_node.py"]; os.environ.pop("ROS_DOMAIN_ID", None);'
            'import runpy; g = runpy.run_path("benchmarks/bench_node.py", run_name="not_main");'
            'print(os.environ["ROS_DOMAIN_ID"])')
    for _ in range(3):
        out = subprocess.run([sys.executable, '-c', code], cwd=ROOT, capture_output=True,
                             text=True, timeout=60)
        assert out.returncode == 0, out.stderr
        assert int(out.stdout.split()[-1]) in SAFE_DOMAIN_IDS


def test_the_test_run_uses_an_id_in_range():
    import os
    assert int(os.environ['ROS_DOMAIN_ID']) in SAFE_DOMAIN_IDS


def test_docs_and_examples_quote_only_ids_in_range():
    files = [ROOT / 'README.md', *ROOT.glob('docs/*.md'), *ROOT.glob('examples/*'),
             *ROOT.glob('config/**/*.yaml'), *ROOT.glob('benchmarks/*.py')]
    for path in files:
        for match in re.finditer(r'ROS_DOMAIN_ID[=:\s]+(\d+)', path.read_text(errors='replace')):
            assert int(match.group(1)) in SAFE_DOMAIN_IDS, (path, match.group(0))
