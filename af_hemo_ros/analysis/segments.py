"""Split a session's beats into steady stretches and ramps (``af-hemo analyze``). ROS-free.

Within one stream (one recording, one topic), a *run* is a maximal sequence of consecutive
beats with the same (rhythm, resting HR, MET rounded to 0.01) — a ``beat_index`` going
backwards (a reset) ends a run too. A ramp changes MET or the resting HR every beat or every
few beats, so it shows up as a chain of short runs: two or more consecutive runs, each shorter
than ``RAMP_MAX_RUN_BEATS``, of the same rhythm and each with another MET or resting HR than
the one before, form one **ramp** segment. Every other run is
a **steady** segment (a single short run between two steady ones is a brief step, not a ramp).
Steady segments are what the study's analysis uses, after a transient skip at their start.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

RAMP_MAX_RUN_BEATS = 10   # runs shorter than this, chained, are a ramp (1-4 beats per 0.01 MET)


def beat_key(columns: dict, i: int) -> tuple:
    return (str(columns['rhythm'][i]), round(float(columns['resting_heart_rate_bpm'][i]), 2),
            round(float(columns['met'][i]), 2))


@dataclass
class Segment:
    kind: str                   # 'steady' or 'ramp'
    stream: str
    indices: list = field(default_factory=list)   # rows of the beat table, in order

    def describe(self, columns: dict, t_s) -> dict:
        """JSON-able summary: times [s], rhythm, resting HR and MET at both ends, beat HR."""
        first, last = self.indices[0], self.indices[-1]
        hr = np.asarray([columns['heart_rate_bpm'][i] for i in self.indices], dtype=float)
        rr = np.asarray([columns['rr_s'][i] for i in self.indices], dtype=float)
        return {
            'kind': self.kind, 'stream': self.stream, 'beats': len(self.indices),
            't_start_s': float(t_s[first] - rr[0]), 't_end_s': float(t_s[last]),
            'rhythm': str(columns['rhythm'][first]),
            'resting_heart_rate_bpm': [float(columns['resting_heart_rate_bpm'][first]),
                                       float(columns['resting_heart_rate_bpm'][last])],
            'met': [float(columns['met'][first]), float(columns['met'][last])],
            'heart_rate_bpm': {'mean': float(60.0 / rr.mean()), 'sd': float(hr.std(ddof=1)) if len(hr) > 1 else 0.0},
        }


def find_segments(columns: dict, streams: list[str], n: int) -> list[Segment]:
    """Steady and ramp segments of every stream, in order of their first beat."""
    runs_by_stream: dict[str, list[tuple[tuple, list[int]]]] = {}
    last_index: dict[str, int] = {}
    for i in range(n):
        stream = streams[i]
        key = beat_key(columns, i)
        beat_index = int(columns['beat_index'][i])
        runs = runs_by_stream.setdefault(stream, [])
        if runs and runs[-1][0] == key and beat_index > last_index[stream]:
            runs[-1][1].append(i)
        else:
            runs.append((key, [i]))
        last_index[stream] = beat_index
    segments: list[Segment] = []
    for stream, runs in runs_by_stream.items():
        k = 0
        while k < len(runs):
            chain = k
            while (chain < len(runs) and len(runs[chain][1]) < RAMP_MAX_RUN_BEATS
                   and runs[chain][0][0] == runs[k][0][0]
                   and (chain == k or runs[chain][0] != runs[chain - 1][0])):   # a reset is no ramp
                chain += 1
            if chain - k >= 2:          # two or more short runs in a row: a ramp
                segments.append(Segment('ramp', stream, [i for _, idx in runs[k:chain] for i in idx]))
                k = chain
            else:
                segments.append(Segment('steady', stream, list(runs[k][1])))
                k += 1
    return sorted(segments, key=lambda s: s.indices[0])
