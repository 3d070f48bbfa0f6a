"""The console of `af-hemo run`: the rolling mean HR, the banner (also with --quiet), the
compile notice and whether numba's cache will be hit."""
import io
import os
import subprocess
import sys
from types import SimpleNamespace

import pytest

from af_hemo_msgs.msg import BeatMetrics
from af_hemo_ros.ros.console import ConsoleSummary, RollingHeartRate, banner_text, beat_line
from ros_helpers import RosHarness, managed_process

SETTINGS = {'rhythm': 'af', 'resting_heart_rate_bpm': 70.0, 'met': 1.0, 'real_time_factor': 1.0,
            'seed': 0, 'state_rate_hz': 100.0}


def test_rolling_mean_is_beats_over_the_time_they_span():
    mean = RollingHeartRate(window_s=10.0)
    t = 0.0
    for rr in (0.5, 1.5) * 10:               # 40 and 120 bpm beats, alternating: mean 60 bpm
        t += rr
        value = mean.add(t, rr)
    assert value == pytest.approx(60.0 * 10 / (5 * 0.5 + 5 * 1.5))   # the last 10 s: 10 beats
    assert mean.add(t - 100.0, 1.0) == pytest.approx(60.0)           # time went back: restart


def test_beat_line_shows_the_rolling_mean_beside_the_beat_and_the_target():
    msg = BeatMetrics(beat_index=14, heart_rate_bpm=66.2, mean_heart_rate_bpm=70.0, met=1.0, rhythm='af',
                      rr_s=60 / 66.2)
    line = beat_line(msg, 12.4, 71.4)
    assert 'HR  66 bpm (10-s mean  71, target  70)' in line
    assert '10-s mean' not in beat_line(msg, 12.4)


def test_quiet_console_prints_the_banner_and_addresses_but_no_beats():
    out = io.StringIO()
    console = ConsoleSummary(out, beats=False, events=False, addresses=['monitor http://127.0.0.1:8080'])
    console.compiling()
    console.banner(banner_text('/bed1/virtual_patient', SETTINGS, console.addresses, header=False))
    console.beat(BeatMetrics(rr_s=0.8, heart_rate_bpm=75.0), 1.0)
    console.event('met', 'MET 1 -> 4')
    lines = out.getvalue().splitlines()
    assert lines[0].startswith('compiling the model (first start only')
    assert lines[1].startswith('compiled in ') and lines[2].startswith('virtual patient /bed1/virtual_patient:')
    assert 'monitor http://127.0.0.1:8080' in lines and len(lines) == 5


def test_cache_ready_says_whether_numba_will_compile(tmp_path):
    from af_hemo_ros.model import Simulator, default_parameters
    from af_hemo_ros.model.jit_cache import cache_ready
    Simulator(default_parameters()).run_beats([0.8])       # compiled (or loaded) and cached here
    assert cache_ready() is True
    # a fresh cache directory: nothing cached there yet, so a start would compile
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / 'empty'))
    out = subprocess.run([sys.executable, '-m', 'af_hemo_ros.model.jit_cache'], env=env,
                         capture_output=True, text=True, timeout=120)
    assert out.stdout.strip() == 'False', out.stderr


def test_af_hemo_run_quiet_prints_the_banner():
    # ports 0: the default ports may be held by a user's (or another suite's) running patient
    with RosHarness() as ros, managed_process(['af-hemo', 'run', '--quiet', '--rtf', '10', '--bridge-port', '0',
                                               '--monitor-port', '0', '--ros-args', '-r', '__ns:=/quiet']) as proc:
        beats = ros.subscribe(BeatMetrics, '/quiet/virtual_patient/beat')
        assert ros.spin_until(lambda: len(beats) >= 3 or proc.poll() is not None, 60)
        proc.send_signal(2)
        out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    assert 'virtual patient /quiet/virtual_patient: rhythm af' in out
    assert 'topics /quiet/virtual_patient/state' in out
    assert not any(line.startswith('t ') for line in out.splitlines())     # no beat lines
