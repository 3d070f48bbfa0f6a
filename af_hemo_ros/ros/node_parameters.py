"""The virtual_patient's ROS parameters as data: names, defaults, ranges, meaning, effect.

``PARAMETERS`` is the single table the node declares from, validates with and docs/node.md
documents. Each row says how the node applies a change (``effect``, a key of the node's effect
handlers, see ``VirtualPatientNode._effects``):

* ``read`` (default): read where it is used (e.g. ``recording_dir`` when a recording starts);
  a change only emits a ``parameter`` event. Adding such a parameter is this one row.
* ``met``, ``resting_heart_rate``: new targets for the next beat (Setpoints);
* ``rr_sequence``: rhythm, seed and block length restart the RR sequence together;
* ``pacing``, ``rates``, ``waveform_chunk``, ``command_timeout``, ``recording``, ``console``.

``restart_on_set``: setting the parameter acts even when the value is unchanged (seed).
``in_info``: the value is part of the latched ~/info, which is republished after a change.
Validation lives here too: :meth:`ParamSpec.check` (type, range, choices) per value and
:func:`check_together` across values. Floats are declared as DOUBLE; an INTEGER value given for
one (``met:=4``) is converted by :func:`integers_to_doubles`, a pre-set callback (ros.md §3.2).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                ParameterType)
from rclpy.parameter import Parameter

from af_hemo_ros.errors import short_repr
from af_hemo_ros.model.exercise import MET_RANGE
from af_hemo_ros.model.simulator import DEFAULT_RTOL, RTOL_RANGE
from af_hemo_ros.patient.rhythm import DEFAULT_BLOCK_BEATS, RHYTHM_KINDS
from af_hemo_ros.patient.pacing import RTF_RANGE
from af_hemo_ros.patient.setpoints import RESTING_HR_RANGE_BPM
from af_hemo_ros.patient.stream import MAX_RR_BLOCK_BEATS, MIN_RR_BLOCK_BEATS, check_rates


_TYPES = {bool: ParameterType.PARAMETER_BOOL, int: ParameterType.PARAMETER_INTEGER,
          float: ParameterType.PARAMETER_DOUBLE, str: ParameterType.PARAMETER_STRING}


@dataclass(frozen=True)
class ParamSpec:
    name: str
    default: object
    description: str
    unit: str = ''
    low: float | None = None
    high: float | None = None
    choices: tuple = ()
    read_only: bool = False
    effect: str = 'read'
    restart_on_set: bool = False
    in_info: bool = False

    @property
    def type(self) -> int:
        return _TYPES[type(self.default)]

    def descriptor(self) -> ParameterDescriptor:
        text = f'{self.description} [{self.unit}]' if self.unit else self.description
        d = ParameterDescriptor(name=self.name, type=self.type, description=text,
                                read_only=self.read_only)
        if self.low is not None and self.type == ParameterType.PARAMETER_DOUBLE:
            d.floating_point_range = [FloatingPointRange(from_value=float(self.low),
                                                         to_value=float(self.high), step=0.0)]
        elif self.low is not None and self.type == ParameterType.PARAMETER_INTEGER:
            d.integer_range = [IntegerRange(from_value=int(self.low), to_value=int(self.high), step=1)]
        if self.choices:
            d.additional_constraints = 'one of: ' + ', '.join(self.choices)
        return d

    def check(self, value) -> str | None:
        """Why ``value`` is unacceptable (None if it is fine). Ranges are also enforced by rclpy."""
        if self.type == ParameterType.PARAMETER_DOUBLE:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                return f'{self.name} must be a number, got {short_repr(value)}'
            if not math.isfinite(value):
                return f'{self.name} must be finite, got {short_repr(value)}'
        if self.low is not None and not (self.low <= value <= self.high):
            unit = f' {self.unit}' if self.unit else ''
            return f'{self.name} must be in [{self.low:g}, {self.high:g}]{unit}, got {short_repr(value)}'
        if self.choices and value not in self.choices:
            return f'{self.name} must be one of {", ".join(self.choices)}, got {short_repr(value)}'
        return None


PARAMETERS: tuple[ParamSpec, ...] = (
    ParamSpec('met', 1.0, 'exercise level; a change is a step at the next beat '
              '(~/set_exercise ramps)', 'MET', *MET_RANGE, effect='met'),
    ParamSpec('resting_heart_rate_bpm', 70.0, 'mean ventricular rate at rest (1 MET); the exercise '
              'rule adds +20/+40/+60 bpm at 4/6/8 METs', 'bpm', *RESTING_HR_RANGE_BPM,
              effect='resting_heart_rate'),
    ParamSpec('rhythm', 'af', "'af' (irregular EMG RR, passive atria), 'sinus' (regular RR, active "
              "atria) or 'paced' (regular RR at the target rate, passive atria)",
              choices=tuple(RHYTHM_KINDS), effect='rr_sequence', in_info=True),
    ParamSpec('seed', 0, 'seed of the RR-interval generator; setting it (even to its current '
              'value) restarts the RR sequence from that seed at the next beat', '', 0, 2 ** 32 - 1,
              effect='rr_sequence', restart_on_set=True, in_info=True),
    ParamSpec('rr_block_beats', DEFAULT_BLOCK_BEATS, 'FFT block length of the AF (and sinus) '
              'pink-noise RR generator; setting it restarts the RR sequence from seed at the next '
              'beat. Set it to the run length (warm-up + beats) to draw exactly the RR series of '
              'an `af-hemo study` run', 'beats', MIN_RR_BLOCK_BEATS, MAX_RR_BLOCK_BEATS,
              effect='rr_sequence', restart_on_set=True, in_info=True),
    ParamSpec('real_time_factor', 1.0, 'simulated seconds per wall-clock second', '', *RTF_RANGE,
              effect='pacing', in_info=True),
    ParamSpec('state_rate_hz', 100.0, 'rate of ~/state (sample_rate_hz must be an integer multiple)',
              'Hz', 1.0, 1000.0, effect='rates', in_info=True),
    ParamSpec('sample_rate_hz', 500.0, 'sample rate of ~/waveforms', 'Hz', 1.0, 5000.0,
              effect='rates', in_info=True),
    ParamSpec('waveform_chunk_s', 0.05, 'duration of one ~/waveforms message', 's', 0.001, 1.0,
              effect='waveform_chunk', in_info=True),
    ParamSpec('publish_clock', True, 'publish /clock (epoch + t_sim) also at real_time_factor 1, '
              'for use_sim_time consumers; always published at other factors. Set false when '
              'several patients share a domain at 1x (only one node should own /clock)'),
    ParamSpec('heart_rate_command_timeout_s', 5.0, 'simulation time after the last '
              '~/heart_rate_command before the exercise rule takes over again', 's', 0.1, 3600.0,
              effect='command_timeout'),
    ParamSpec('record', False, 'record ~/state, ~/beat, ~/events, ~/info to an MCAP bag '
              '(true at start-up: record from the first sample)', effect='recording'),
    ParamSpec('recording_dir', './recordings', 'directory for bags started by record or '
              '~/start_recording'),
    ParamSpec('max_bag_duration_s', 0.0, 'split the recording into a new file every this many '
              'seconds of simulation time (0: one file, like ros2 bag record); read at the start '
              'of a recording', 's', 0.0, 86400.0),
    ParamSpec('max_bag_size_mb', 0.0, 'split the recording into a new file every this many MiB '
              'of message data (0: one file); read at the start of a recording', 'MiB', 0.0, 1.0e6),
    ParamSpec('flush_interval_s', 1.0, 'write and fsync the recording at least this often (wall '
              'time): a killed node loses at most about this much; read at the start of a recording',
              's', 0.01, 60.0),
    ParamSpec('console', False, 'print a one-line summary per beat on stdout', effect='console'),
    ParamSpec('rtol', DEFAULT_RTOL, 'relative tolerance of the adaptive integrator (the model '
              'default, tuned for real time; `af-hemo study` uses it too)', '', *RTOL_RANGE,
              read_only=True),
    ParamSpec('parameters_file', '', 'model parameter YAML (empty: the shipped calibrated resting '
              'set)', read_only=True),
)
SPECS = {s.name: s for s in PARAMETERS}
EFFECTS = frozenset(s.effect for s in PARAMETERS)


def check_together(values: dict) -> str | None:
    """Why a complete set of values is unacceptable as a whole (None if fine)."""
    try:
        check_rates(values['state_rate_hz'], values['sample_rate_hz'])
    except ValueError as exc:
        return str(exc)
    return None


def integers_to_doubles(parameters: list[Parameter]) -> list[Parameter]:
    """Pre-set callback: accept ``met:=4`` for a DOUBLE parameter by converting it to 4.0."""
    out = []
    for p in parameters:
        spec = SPECS.get(p.name)
        if (spec is not None and spec.type == ParameterType.PARAMETER_DOUBLE
                and p.type_ == Parameter.Type.INTEGER):
            p = Parameter(p.name, Parameter.Type.DOUBLE, float(p.value))
        out.append(p)
    return out
