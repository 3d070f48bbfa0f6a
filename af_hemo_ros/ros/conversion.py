"""Model output -> af_hemo_msgs messages. Every stamp is ``epoch + t_sim`` (integer ns).

``epoch_ns`` is the wall time (Unix ns) of t_sim = 0; sample k at rate f is stamped
``epoch_ns + round(k * 1e9 / f)``, so stamps come from sample indices, never from the time a
message happens to be sent.
"""
from __future__ import annotations

import array
import math
import struct

import numpy as np
from builtin_interfaces.msg import Time
from std_msgs.msg import Header

from af_hemo_msgs.msg import BeatMetrics, HemodynamicState, PatientEvent, PatientInfo, WaveformChunk
from af_hemo_ros import __version__
from af_hemo_ros.model import METRIC_NAMES, SIGNAL_NAMES, SIGNAL_UNITS, Parameters
from af_hemo_ros.patient.stream import BeatContext, SampleBlock
from af_hemo_ros.ros import state_cdr
from af_hemo_ros.timebase import NS_PER_S, split_ns

_SIGNAL_COLUMN = {name: i for i, name in enumerate(SIGNAL_NAMES)}
STATE_SIGNALS = tuple(n for n in SIGNAL_NAMES if n in HemodynamicState.get_fields_and_field_types())
WAVEFORM_SIGNALS = tuple(n for n in WaveformChunk.get_fields_and_field_types() if n in _SIGNAL_COLUMN)
_WAVEFORM_COLUMNS = [_SIGNAL_COLUMN[n] for n in WAVEFORM_SIGNALS]
_STATE_COLUMNS = [_SIGNAL_COLUMN[n] for n in STATE_SIGNALS]
_BEAT_FIELDS = tuple(n for n in METRIC_NAMES
                     if n in BeatMetrics.get_fields_and_field_types() and n != 'beat_index')


def time_msg(ns: int) -> Time:
    sec, nanosec = split_ns(ns)
    return Time(sec=sec, nanosec=nanosec)


def header(stamp_ns: int, frame_id: str = '') -> Header:
    return Header(stamp=time_msg(stamp_ns), frame_id=frame_id)


def state_messages(block: SampleBlock, epoch_ns: int) -> list[HemodynamicState]:
    """One HemodynamicState per state-rate sample in ``block`` (every n-th sample of the grid)."""
    ctx: BeatContext = block.beat
    dec = ctx.state_decimation
    first = block.first_index
    offset = (-first) % dec
    rows = block.samples[offset::dec, _STATE_COLUMNS]
    hr = 60.0 / ctx.rr_s
    out = []
    for j, values in enumerate(rows.tolist()):
        r = offset + j * dec
        t_ns = block.time_ns(r)
        t_s = t_ns / NS_PER_S
        msg = HemodynamicState(
            header=header(epoch_ns + t_ns), sample_index=(first + r) // dec,
            beat_index=ctx.beat_index, t_sim_s=t_s, t_in_beat_s=max(0.0, t_s - ctx.t_start_s),
            met=ctx.targets.met, heart_rate_bpm=hr,
            mean_heart_rate_bpm=ctx.targets.mean_heart_rate_bpm, rhythm=ctx.rhythm)
        for name, v in zip(STATE_SIGNALS, values):
            setattr(msg, name, v)
        out.append(msg)
    return out


_CLOCK = struct.Struct('<4siI')       # rosgraph_msgs/Clock: builtin_interfaces/Time clock


def clock_bytes(stamp_ns: int) -> bytes:
    """CDR bytes of ``rosgraph_msgs/Clock(clock=stamp)`` (published once per tick)."""
    sec, nanosec = split_ns(stamp_ns)
    return _CLOCK.pack(state_cdr.ENCAPSULATION, sec, nanosec)


def state_bytes(block: SampleBlock, epoch_ns: int):
    """(CDR bytes of each ~/state message of ``block``, their stamps [ns]): the messages of
    :func:`state_messages`, serialized in one numpy pass (ros/state_cdr.py)."""
    return state_cdr.serialized_states(block, epoch_ns, STATE_SIGNALS, _STATE_COLUMNS)


class WaveformChunker:
    """Batches samples into WaveformChunk messages of ``chunk_s`` seconds.

    Chunks are aligned on the sample grid (each starts at an index that is a multiple of the
    chunk length), so the same run always gives the same chunks. A rate change flushes the
    partial chunk: one chunk never mixes rates.
    """

    def __init__(self, chunk_s: float):
        self.chunk_s = float(chunk_s)
        self._rate: float | None = None
        self._length = 1
        self._first: int | None = None
        self._first_ns = 0
        self._parts: list[np.ndarray] = []
        self._count = 0

    def _set_rate(self, rate_hz: float, epoch_ns: int, out: list) -> None:
        self.flush(epoch_ns, out)
        self._rate = rate_hz
        self._length = max(1, round(self.chunk_s * rate_hz))

    def set_chunk_s(self, chunk_s: float, epoch_ns: int, out: list) -> None:
        self.flush(epoch_ns, out)
        self.chunk_s = float(chunk_s)
        if self._rate is not None:
            self._length = max(1, round(self.chunk_s * self._rate))

    def add(self, block: SampleBlock, epoch_ns: int) -> list[WaveformChunk]:
        out: list[WaveformChunk] = []
        rate = block.beat.sample_rate_hz
        if rate != self._rate:
            self._set_rate(rate, epoch_ns, out)
        samples = block.samples[:, _WAVEFORM_COLUMNS]
        row = 0
        while row < len(samples):
            k = block.first_index + row
            if self._first is not None and k != self._first + self._count:
                self.flush(epoch_ns, out)        # not contiguous (cannot happen within a stream)
            if self._first is None:
                self._first, self._first_ns = k, block.time_ns(row)
            boundary = (self._first // self._length + 1) * self._length   # next aligned start
            take = min(len(samples) - row, boundary - k)
            self._parts.append(samples[row:row + take])
            self._count += take
            row += take
            if self._first + self._count >= boundary:
                self.flush(epoch_ns, out)
        return out

    def flush(self, epoch_ns: int, out: list) -> None:
        """Emit the partial chunk (if any) into ``out``."""
        if not self._count:
            return
        block = np.concatenate(self._parts) if len(self._parts) > 1 else self._parts[0]
        columns = np.ascontiguousarray(block.T)
        msg = WaveformChunk(header=header(epoch_ns + self._first_ns),
                            sample_rate_hz=self._rate, first_sample_index=self._first)
        for name, column in zip(WAVEFORM_SIGNALS, columns):
            values = array.array('d')
            values.frombytes(column.tobytes())
            setattr(msg, name, values)
        out.append(msg)
        self._parts, self._count, self._first = [], 0, None


def beat_message(ctx: BeatContext, metrics, epoch_ns: int) -> BeatMetrics:
    """BeatMetrics stamped at the end of the beat."""
    msg = BeatMetrics(header=header(epoch_ns + ctx.t_end_ns), beat_index=ctx.beat_index,
                      mean_heart_rate_bpm=ctx.targets.mean_heart_rate_bpm, met=ctx.targets.met,
                      resting_heart_rate_bpm=ctx.targets.resting_heart_rate_bpm, rhythm=ctx.rhythm)
    for name in _BEAT_FIELDS:
        setattr(msg, name, float(getattr(metrics, name)))
    # The stream's own beat clock (continuous across resets).
    msg.t_start_s = ctx.t_start_s
    msg.rr_s = ctx.rr_s
    return msg


def event_message(stamp_ns: int, kind: str, name: str, old_value='', new_value='',
                  value: float = math.nan, ramp_s: float = 0.0, message: str = '') -> PatientEvent:
    return PatientEvent(header=header(stamp_ns), kind=kind, name=name, old_value=_text(old_value),
                        new_value=_text(new_value), value=float(value), ramp_s=float(ramp_s),
                        message=message)


def _text(value) -> str:
    if isinstance(value, float):
        return f'{value:g}'
    return '' if value is None else str(value)


MODEL_NAME = 'Korakianitis-Shi lumped model (Anselmino et al. 2017 AF exercise study)'


def info_message(stamp_ns: int, epoch_ns: int, parameters: Parameters, parameters_yaml: str, *,
                 rhythm: str, seed: int, real_time_factor: float, state_rate_hz: float,
                 sample_rate_hz: float, waveform_chunk_s: float) -> PatientInfo:
    """The latched description of the stream: rates, units, model version, parameter set."""
    units = Parameters.units()
    numeric = [(k, v) for k, v in parameters.to_dict().items()
               if isinstance(v, (int, float)) and not isinstance(v, bool)]
    signal_units = [SIGNAL_UNITS[n] for n in SIGNAL_NAMES]
    return PatientInfo(
        header=header(stamp_ns), model_name=MODEL_NAME, model_version=__version__, rhythm=rhythm,
        seed=int(seed), real_time_factor=float(real_time_factor), state_rate_hz=float(state_rate_hz),
        sample_rate_hz=float(sample_rate_hz), waveform_chunk_s=float(waveform_chunk_s),
        epoch=time_msg(epoch_ns), signal_names=list(SIGNAL_NAMES), signal_units=signal_units,
        parameter_names=[k for k, _ in numeric], parameter_values=[float(v) for _, v in numeric],
        parameter_units=[units.get(k, '') for k, _ in numeric], parameters_yaml=parameters_yaml)
