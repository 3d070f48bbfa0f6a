"""The console of ``af-hemo run``: the start-up banner and one line per beat.

Example line (fields: simulation time, beat, this beat's HR, the mean HR of the last 10 s of
simulation time and the targeted mean HR, systolic/diastolic (mean) aortic pressure, stroke
volume, cardiac output, pulmonary venous pressure, MET, rhythm)::

    t   12.4 s  beat   14  HR  66 bpm (10-s mean  71, target  70)  BP 118/ 76 ( 94) mmHg  SV  71 ml  CO 4.7 l/min  P_pvn 10.1 mmHg  MET 1.0 af

In AF single beats range widely (40-110 bpm at a 70-bpm target), so the rolling mean is what
follows the target. Faster than real time, at most ``max_lines_per_s`` lines are printed per
wall-clock second (the others are skipped, but still count in the mean).

:func:`banner_text` is the one place the banner is composed (the node's settings, topics and
any server addresses), so ``--quiet`` runs print the same banner.
"""
from __future__ import annotations

import collections
import sys
import time
from typing import Iterable, TextIO

MEAN_WINDOW_S = 10.0    # rolling mean HR over this much simulation time
HEADER = ('columns: sim time, beat, HR (this beat; mean of the last 10 s; target mean), aortic BP '
          'systolic/diastolic (mean), stroke volume, cardiac output, pulmonary venous pressure, '
          'exercise level, rhythm')


def banner_text(node_name: str, settings: dict, addresses: Iterable[str] = (), header: bool = True) -> str:
    """The start-up banner: who runs, how, which topics, and where to watch (``addresses``:
    lines like ``Foxglove ws://127.0.0.1:8765``)."""
    v, ns = settings, node_name
    lines = [f'virtual patient {ns}: rhythm {v["rhythm"]}, resting HR {v["resting_heart_rate_bpm"]:g} bpm, '
             f'MET {v["met"]:g}, real_time_factor {v["real_time_factor"]:g}, seed {v["seed"]}',
             f'topics {ns}/state ({v["state_rate_hz"]:g} Hz), {ns}/waveforms, {ns}/beat, '
             f'{ns}/events, {ns}/info; Ctrl-C stops']
    lines += list(addresses)
    if header:
        lines.append(HEADER)
    return '\n'.join(lines)


def beat_line(msg, t_end_s: float, mean_hr_bpm: float | None = None) -> str:
    """One line from an af_hemo_msgs/BeatMetrics message (``mean_hr_bpm``: the rolling mean)."""
    mean = f'10-s mean {mean_hr_bpm:3.0f}, ' if mean_hr_bpm is not None else ''
    return (f't {t_end_s:7.1f} s  beat {msg.beat_index:5d}  '
            f'HR {msg.heart_rate_bpm:3.0f} bpm ({mean}target {msg.mean_heart_rate_bpm:3.0f})  '
            f'BP {msg.p_sas_syst:3.0f}/{msg.p_sas_dias:3.0f} ({msg.p_sas_mean:3.0f}) mmHg  '
            f'SV {msg.sv:3.0f} ml  CO {msg.co:4.1f} l/min  P_pvn {msg.p_pvn_mean:4.1f} mmHg  '
            f'MET {msg.met:3.1f} {msg.rhythm}')


class RollingHeartRate:
    """Mean heart rate of the beats that ended in the last ``window_s`` of simulation time:
    beats / time they span (60 / mean RR), so long and short beats weigh as in a pulse count."""

    def __init__(self, window_s: float = MEAN_WINDOW_S):
        self.window_s = window_s
        self._beats: collections.deque = collections.deque()   # (t_end_s, rr_s)
        self._rr_sum = 0.0

    def add(self, t_end_s: float, rr_s: float) -> float:
        if self._beats and t_end_s < self._beats[-1][0]:      # time went back (a new session)
            self._beats.clear()
            self._rr_sum = 0.0
        self._beats.append((t_end_s, rr_s))
        self._rr_sum += rr_s
        while len(self._beats) > 1 and self._beats[0][0] <= t_end_s - self.window_s:
            self._rr_sum -= self._beats.popleft()[1]
        return 60.0 * len(self._beats) / self._rr_sum


class ConsoleSummary:
    """Prints the banner, beats (throttled; ``beats=False``: none) and events to ``stream``."""

    def __init__(self, stream: TextIO | None = None, max_lines_per_s: float = 5.0,
                 beats: bool = True, events: bool = True, addresses: Iterable[str] = ()):
        self.stream = stream or sys.stdout
        self.addresses = list(addresses)     # extra banner lines (dashboard/monitor URLs)
        self._min_gap_s = 1.0 / max_lines_per_s
        self._last_line = -float('inf')
        self.show_beats = beats
        self.show_events = events
        self._mean = RollingHeartRate()

    def _write(self, text: str) -> None:
        try:
            self.stream.write(text + '\n')
            self.stream.flush()
        except (BrokenPipeError, ValueError):
            pass        # stdout closed (e.g. piped into head): keep simulating

    def compiling(self) -> None:
        """The model is about to be compiled: say so now, and how long it took with the banner."""
        self._compile_start = time.monotonic()
        self._write('compiling the model (first start only; later starts load it from the cache) ...')

    def banner(self, text: str) -> None:
        start = getattr(self, '_compile_start', None)
        if start is not None:
            self._write(f'compiled in {time.monotonic() - start:.1f} s')
            self._compile_start = None
        self._write(text)

    def notice(self, text: str) -> None:
        self._write(text)

    def beat(self, msg, t_end_s: float) -> None:
        mean = self._mean.add(t_end_s, msg.rr_s)
        if not self.show_beats:
            return
        now = time.monotonic()
        if now - self._last_line < self._min_gap_s:
            return
        self._last_line = now
        self._write(beat_line(msg, t_end_s, mean))

    def event(self, kind: str, message: str) -> None:
        if self.show_events:
            self._write(f'  [{kind}] {message}')
