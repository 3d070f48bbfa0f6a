"""The live one-line-per-beat summary of ``af-hemo run``.

Example line (fields: simulation time, beat, instantaneous and targeted HR, systolic/diastolic
(mean) aortic pressure, stroke volume, cardiac output, pulmonary venous pressure, MET, rhythm)::

    t   12.4 s  beat   14  HR  66 bpm (target  70)  BP 118/ 76 ( 94) mmHg  SV  71 ml  CO 4.7 l/min  P_pvn 10.1 mmHg  MET 1.0 af

Faster than real time, at most ``max_lines_per_s`` lines are printed per wall-clock second
(the others are skipped) so the terminal stays readable.
"""
from __future__ import annotations

import sys
import time
from typing import TextIO

HEADER = ('columns: sim time, beat, HR (instantaneous, target mean), aortic BP systolic/diastolic '
          '(mean), stroke volume, cardiac output, pulmonary venous pressure, exercise level, rhythm')


def beat_line(msg, t_end_s: float) -> str:
    """One line from an af_hemo_msgs/BeatMetrics message."""
    return (f't {t_end_s:7.1f} s  beat {msg.beat_index:5d}  '
            f'HR {msg.heart_rate_bpm:3.0f} bpm (target {msg.mean_heart_rate_bpm:3.0f})  '
            f'BP {msg.p_sas_syst:3.0f}/{msg.p_sas_dias:3.0f} ({msg.p_sas_mean:3.0f}) mmHg  '
            f'SV {msg.sv:3.0f} ml  CO {msg.co:4.1f} l/min  P_pvn {msg.p_pvn_mean:4.1f} mmHg  '
            f'MET {msg.met:3.1f} {msg.rhythm}')


class ConsoleSummary:
    """Prints beats (throttled) and events (always) to ``stream``."""

    def __init__(self, stream: TextIO | None = None, max_lines_per_s: float = 5.0):
        self.stream = stream or sys.stdout
        self._min_gap_s = 1.0 / max_lines_per_s
        self._last_line = -float('inf')

    def _write(self, text: str) -> None:
        try:
            self.stream.write(text + '\n')
            self.stream.flush()
        except (BrokenPipeError, ValueError):
            pass        # stdout closed (e.g. piped into head): keep simulating

    def banner(self, text: str) -> None:
        self._write(text)

    def beat(self, msg, t_end_s: float) -> None:
        now = time.monotonic()
        if now - self._last_line < self._min_gap_s:
            return
        self._last_line = now
        self._write(beat_line(msg, t_end_s))

    def event(self, kind: str, message: str) -> None:
        self._write(f'  [{kind}] {message}')
