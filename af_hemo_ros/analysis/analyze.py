"""`af-hemo analyze`: the study's 16 variables and VCI from recorded BeatMetrics.

Reads recordings (our bags, any rosbag2 MCAP bag with af_hemo_msgs types, bag dirs or single
.mcap files; truncated files are recovered with a warning) and takes every message of type
``af_hemo_msgs/msg/BeatMetrics``, whatever its topic.

Segmentation (``analysis/segments.py``): within each stream (one recording, one topic) the
beats fall into *steady* segments (a run of consecutive beats with the same rhythm, resting HR
and MET rounded to 0.01; a beat_index going backwards — a reset — also starts a new one) and
*ramps* (chains of short runs: MET or HR changing every few beats). Ramps are reported as ramps
(from/to, duration, beats) and not analysed. The first ``--skip-beats`` beats of every steady
segment (default 50, the study's warm-up) are dropped as the transient after a change; the
skip used is printed. Steady beats are grouped by (rhythm, resting HR, MET) across segments;
``--max-beats N`` keeps at most the first N beats of each group (to match ``af-hemo study
--beats N``); groups with fewer than ``--min-beats`` kept beats are listed but not analysed.
A session with no analysable group is still reported (segments, timeline), not refused.

Per group, the 16 variables come from ``af_hemo_ros.model.metrics.summarize`` (signal SD of the
mean pressures rebuilt from the per-beat ``p_*_sd`` fields). AF groups (rhythm "af") of two
resting HRs become the series SHR (lower) and HHR (higher); sinus groups of one resting HR
become "sr". When both series have 1, 4, 6 and 8 METs, the VCI table, the headline and the
figures follow, computed by ``af_hemo_ros.analysis`` exactly as ``af-hemo study`` does. JSON:
``{"sr": {met: summary}, "af": {"SHR": {met: summary}, "HHR": ...}, "vci": {...} | null,
"vci_direction": {...} | null, "groups": [...], "runs": {...}, "convergence_drift_pct": {...}, "meta": {...}}``.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from af_hemo_ros.recording.reader import RecordingReader, RecoveryWarning
from af_hemo_ros.timebase import NS_PER_S

BEAT_TYPE = 'af_hemo_msgs/msg/BeatMetrics'
EVENT_TYPE = 'af_hemo_msgs/msg/PatientEvent'
DEFAULT_SKIP_BEATS = 50
DEFAULT_MIN_BEATS = 10
MET_LEVELS = ('1', '4', '6', '8')
# BeatMetrics fields the summary needs, plus the group key fields
GROUP_FIELDS = ('rhythm', 'resting_heart_rate_bpm', 'met')
EXTRA_FIELDS = ('mean_heart_rate_bpm', 'p_sas_syst', 'p_sas_dias')


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('recordings', nargs='+', metavar='BAG_OR_FILE',
                        help='bag directories, metadata.yaml or .mcap files')
    parser.add_argument('--json', metavar='PATH', help='write the results as JSON to PATH')
    parser.add_argument('--out', metavar='DIR', help='write results.json, tables (csv, md) and figures to DIR')
    parser.add_argument('--skip-beats', type=int, default=DEFAULT_SKIP_BEATS, metavar='K',
                        help='beats dropped at the start of every segment (after each change of '
                             'rhythm / resting HR / MET; default %(default)s)')
    parser.add_argument('--max-beats', type=int, default=None, metavar='N',
                        help='analyse at most the first N kept beats of each group, like '
                             '`af-hemo study --beats N` (default: all)')
    parser.add_argument('--min-beats', type=int, default=DEFAULT_MIN_BEATS, metavar='N',
                        help='groups with fewer kept beats are not analysed (default %(default)s)')
    parser.add_argument('--shr', type=float, default=None, metavar='BPM',
                        help='resting HR of the SHR series (default: the lowest AF resting HR)')
    parser.add_argument('--hhr', type=float, default=None, metavar='BPM',
                        help='resting HR of the HHR series (default: the highest AF resting HR)')
    parser.add_argument('--timeline', metavar='PATH', default=None,
                        help='where to write the timeline figure (PNG; default DIR/timeline.png with '
                             '--out, else ./<recording>_timeline.png)')
    parser.add_argument('--no-timeline', action='store_true', help='do not write the timeline figure')
    parser.add_argument('--quiet', action='store_true', help='print only warnings and errors')


def met_key(met: float) -> str:
    """MET as a result key: '1', '4', '2.5' (rounded to 0.01)."""
    return f'{round(float(met), 2):g}'


def hr_key(hr: float) -> str:
    return f'{round(float(hr), 2):g}'


@dataclass
class Group:
    rhythm: str
    resting_hr_bpm: float
    met: float
    columns: dict = field(default_factory=dict)    # field -> list of kept values
    kept: int = 0
    skipped: int = 0
    ignored: int = 0     # kept beats beyond max_beats
    segments: int = 0
    sources: set = field(default_factory=set)

    @property
    def name(self) -> str:
        return f'{self.rhythm} {hr_key(self.resting_hr_bpm)} bpm {met_key(self.met)} MET'


@dataclass
class BeatTable:
    """All BeatMetrics read, column-wise, in stream order, with their stream label, log time
    [ns] and the recording each came from; ``events``: recording -> [(log time ns, kind, message)]."""
    columns: dict
    stream: list
    n: int
    t_ns: list = field(default_factory=list)
    recording: list = field(default_factory=list)
    events: dict = field(default_factory=dict)


def _metric_fields() -> tuple[str, ...]:
    from af_hemo_ros.model.metrics import METRIC_NAMES
    return tuple(METRIC_NAMES)


def read_beats(paths: list[str]) -> tuple[BeatTable, dict]:
    """Decode every BeatMetrics message of the recordings; (table, source info)."""
    names = tuple(dict.fromkeys(_metric_fields() + GROUP_FIELDS + EXTRA_FIELDS))
    columns = {n: [] for n in names}
    stream: list[str] = []
    t_ns: list[int] = []
    recording: list[str] = []
    events: dict[str, list] = {}
    info = {'recordings': [], 'files': [], 'warnings': [], 'provenance': {}}
    for path in paths:
        with warnings.catch_warnings():
            warnings.simplefilter('ignore', RecoveryWarning)  # collected in reader.warnings
            reader = RecordingReader(path)
            for msg, decoded in reader.decoded(type_names=[BEAT_TYPE, EVENT_TYPE]):
                if msg.type_name == EVENT_TYPE:
                    events.setdefault(str(path), []).append((msg.log_time_ns, str(decoded.kind),
                                                             str(decoded.message)))
                    continue
                try:
                    for n in names:
                        columns[n].append(getattr(decoded, n))
                except AttributeError as exc:
                    raise ValueError(f'{msg.file}: {msg.topic} BeatMetrics lacks a field ({exc})') from None
                stream.append(f'{path}:{msg.topic}')
                t_ns.append(msg.log_time_ns)
                recording.append(str(path))
        info['recordings'].append(str(path))
        info['files'] += reader.files
        info['warnings'] += reader.warnings
        info['provenance'][str(path)] = reader.provenance()
    return BeatTable(columns, stream, len(stream), t_ns, recording, events), info


def stream_times_s(table: BeatTable) -> np.ndarray:
    """Beat end times [s] on each stream's own axis: 0 = the start of its first beat."""
    t = np.asarray(table.t_ns, dtype=np.int64)
    out = np.zeros(table.n)
    first: dict[str, int] = {}
    for i, s in enumerate(table.stream):
        if s not in first:
            first[s] = int(t[i]) - int(round(float(table.columns['rr_s'][i]) * NS_PER_S))
        out[i] = (int(t[i]) - first[s]) / NS_PER_S
    return out


def stream_origins_ns(table: BeatTable) -> dict[str, int]:
    """Stream -> log time [ns] of the time axis origin (start of its first beat)."""
    origins: dict[str, int] = {}
    for i, s in enumerate(table.stream):
        origins.setdefault(s, int(table.t_ns[i]) - int(round(float(table.columns['rr_s'][i]) * NS_PER_S)))
    return origins


def group_beats(table: BeatTable, skip_beats: int, max_beats: int | None = None,
                segments: list | None = None) -> list[Group]:
    """Drop ramps and the first ``skip_beats`` of each steady segment, collect the rest by
    group key (at most ``max_beats`` per group, in recording order)."""
    from af_hemo_ros.analysis.segments import beat_key, find_segments
    if segments is None:
        segments = find_segments(table.columns, table.stream, table.n)
    position = {}          # table row -> beats into its steady segment (1-based)
    for seg in segments:
        if seg.kind == 'steady':
            position.update((i, k + 1) for k, i in enumerate(seg.indices))
    groups: dict[tuple, Group] = {}
    cols = table.columns
    for i in range(table.n):
        if i not in position:
            continue          # a ramp beat
        key = beat_key(cols, i)
        stream = table.stream[i]
        group = groups.get(key)
        if group is None:
            group = groups[key] = Group(*key, columns={n: [] for n in cols})
        in_segment = position[i]
        if in_segment == 1:
            group.segments += 1
        if in_segment <= skip_beats:
            group.skipped += 1
            continue
        if max_beats is not None and group.kept >= max_beats:
            group.ignored += 1
            continue
        for n, values in cols.items():
            group.columns[n].append(values[i])
        group.kept += 1
        group.sources.add(stream)
    return sorted(groups.values(), key=lambda g: (g.rhythm, g.resting_hr_bpm, g.met))


def summarize_group(group: Group) -> tuple[dict, dict | None]:
    """(16-variable summary, half-split drift %) of a group's kept beats."""
    from af_hemo_ros.model.metrics import summarize
    from af_hemo_ros.analysis.statistics import half_split_drift
    metrics = {n: np.asarray(v, dtype=float) for n, v in group.columns.items() if n != 'rhythm'}
    summary = summarize(metrics)
    drift = half_split_drift(metrics, summarize) if group.kept >= 4 else None
    return summary, drift


def _pick_series(af_hrs: list[float], shr: float | None, hhr: float | None) -> tuple[float, float] | None:
    hrs = sorted(set(af_hrs))
    for name, value in (('--shr', shr), ('--hhr', hhr)):
        if value is not None and round(value, 2) not in hrs:
            raise ValueError(f'{name} {value:g}: no AF beats at that resting HR '
                             f'(found {", ".join(hr_key(h) for h in hrs) or "none"})')
    low = round(shr, 2) if shr is not None else (hrs[0] if hrs else None)
    high = round(hhr, 2) if hhr is not None else (hrs[-1] if hrs else None)
    if low is None or high is None or low == high:
        return None
    if low > high:
        raise ValueError(f'SHR ({low:g} bpm) must be lower than HHR ({high:g} bpm)')
    return low, high


@dataclass
class Session:
    """What the figures need beyond the JSON result: the beats, their segments and times."""
    table: BeatTable
    segments: list
    t_s: np.ndarray


def analyse(paths: list[str], skip_beats: int = DEFAULT_SKIP_BEATS, min_beats: int = DEFAULT_MIN_BEATS,
            shr: float | None = None, hhr: float | None = None, max_beats: int | None = None) -> dict:
    """The analysis as the JSON-able result dict (module docstring)."""
    return analyse_session(paths, skip_beats, min_beats, shr, hhr, max_beats)[0]


def _padded_af(af: dict) -> dict:
    """Series with every grade: a grade not recorded takes the rest values (no change)."""
    from af_hemo_ros.analysis.variables import EXERCISE_GRADES, REST
    return {s: {m: af[s].get(m, af[s][REST]) for m in (REST,) + EXERCISE_GRADES} for s in ('SHR', 'HHR')}


def _partial_vci(af: dict):
    """VCI at the exercise grades both series have (others undefined: NaN), or None."""
    from af_hemo_ros.analysis.variables import EXERCISE_GRADES, REST
    from af_hemo_ros.analysis.vci import compute_vci, directions
    if any(REST not in af[s] for s in ('SHR', 'HHR')):
        return None, None, []
    grades = [g for g in EXERCISE_GRADES if g in af['SHR'] and g in af['HHR']]
    if not grades:
        return None, None, []
    # a grade that was not recorded counts as no change from rest: its VCI is undefined (NaN)
    padded = _padded_af(af)
    return compute_vci(padded), directions(padded), grades


def analyse_session(paths: list[str], skip_beats: int = DEFAULT_SKIP_BEATS, min_beats: int = DEFAULT_MIN_BEATS,
                    shr: float | None = None, hhr: float | None = None,
                    max_beats: int | None = None) -> tuple[dict, Session]:
    """(result dict, Session) — the Session feeds the timeline figure."""
    from af_hemo_ros.analysis.segments import find_segments
    from af_hemo_ros.analysis.vci import compute_vci, directions
    if isinstance(skip_beats, bool) or not isinstance(skip_beats, int) or skip_beats < 0:
        raise ValueError(f'--skip-beats must be a non-negative integer, got {skip_beats!r}')
    if isinstance(min_beats, bool) or not isinstance(min_beats, int) or min_beats < 1:
        raise ValueError(f'--min-beats must be a positive integer, got {min_beats!r}')
    if max_beats is not None and (isinstance(max_beats, bool) or not isinstance(max_beats, int) or max_beats < 1):
        raise ValueError(f'--max-beats must be a positive integer, got {max_beats!r}')
    t0 = time.perf_counter()
    table, info = read_beats(paths)
    read_s = time.perf_counter() - t0
    if table.n == 0:
        # say why, when the files themselves are the reason (truncated, damaged)
        findings = ''.join(f'; {text}' for text in info['warnings'])
        raise ValueError(f'no {BEAT_TYPE} messages in {", ".join(map(str, paths))}{findings}')
    segments = find_segments(table.columns, table.stream, table.n)
    t_s = stream_times_s(table)
    groups = group_beats(table, skip_beats, max_beats, segments)
    result = {'sr': {}, 'af': {}, 'vci': None, 'vci_direction': None, 'groups': [], 'runs': {},
              'convergence_drift_pct': {}, 'segments': [], 'vci_partial': None}
    for seg in segments:
        entry = seg.describe(table.columns, t_s)
        if seg.kind == 'steady':
            entry['kept_beats'] = max(0, len(seg.indices) - skip_beats)
        result['segments'].append(entry)
    usable = {}
    for g in groups:
        entry = {'name': g.name, 'rhythm': g.rhythm, 'resting_heart_rate_bpm': g.resting_hr_bpm,
                 'met': g.met, 'beats': g.kept, 'skipped_beats': g.skipped, 'ignored_beats': g.ignored,
                 'segments': g.segments,
                 'sources': sorted(g.sources)}
        if g.kept >= min_beats:
            summary, drift = summarize_group(g)
            hr = np.asarray(g.columns['heart_rate_bpm'], dtype=float)
            rr = np.asarray(g.columns['rr_s'], dtype=float)
            entry.update(mean_heart_rate_bpm=float(60.0 / np.mean(rr)), mean_beat_hr_bpm=float(np.mean(hr)),
                         mean_rr_s=float(np.mean(rr)), summary=summary, drift_pct=drift,
                         heart_rate_bpm={'mean': float(60.0 / np.mean(rr)),
                                         'sd': float(np.std(hr, ddof=1)) if len(hr) > 1 else 0.0})
            usable[(g.rhythm, g.resting_hr_bpm, g.met)] = entry
        else:
            entry['summary'] = None
            entry['note'] = f'fewer than {min_beats} beats kept after skipping {skip_beats} per segment'
        result['groups'].append(entry)
    notes = []
    if not usable:
        notes.append(f'no steady stretch has {min_beats} or more beats after the transient skip of '
                     f'{skip_beats} beats ({table.n} beats read): segments and timeline only '
                     '(a smaller --skip-beats keeps more, transient included)')
    sinus_hrs = sorted({hr for (rhythm, hr, _m) in usable if rhythm == 'sinus'})
    if sinus_hrs:
        result['sr'] = {met_key(m): e['summary'] for (r, hr, m), e in usable.items()
                        if r == 'sinus' and hr == sinus_hrs[0]}
        if len(sinus_hrs) > 1:
            notes.append(f'"sr" holds the sinus groups at {hr_key(sinus_hrs[0])} bpm; '
                         f'others are in "groups" only')
    series = _pick_series([hr for (r, hr, _m) in usable if r == 'af'], shr, hhr)
    if series is None:
        notes.append('no VCI: AF groups at two resting heart rates are needed')
    else:
        for label, rest in zip(('SHR', 'HHR'), series):
            result['af'][label] = {met_key(m): e['summary'] for (r, hr, m), e in usable.items()
                                   if r == 'af' and hr == rest}
        missing = [f'{label} {m} MET' for label in ('SHR', 'HHR') for m in MET_LEVELS
                   if m not in result['af'][label]]
        if missing:
            notes.append(f'no full VCI: missing {", ".join(missing)} (need 1, 4, 6 and 8 METs in both series)')
            vci, dirs, grades = _partial_vci(result['af'])
            if vci is not None:
                result['vci_partial'] = {'grades': grades, 'vci': vci, 'vci_direction': dirs}
                notes.append(f'partial VCI at {", ".join(grades)} METs (the others undefined)')
        else:
            result['vci'] = compute_vci(result['af'])
            result['vci_direction'] = directions(result['af'])
    for (r, hr, m), e in usable.items():
        label = {'sinus': 'SR'}.get(r, r)
        if series is not None and r == 'af' and hr in series:
            label = 'SHR' if hr == series[0] else 'HHR'
        run_name = f'{label} {met_key(m)} MET' if label in ('SR', 'SHR', 'HHR') else e['name']
        result['runs'][run_name] = {'rhythm': r, 'met': m, 'hr_bpm': e['mean_heart_rate_bpm'],
                                    'resting_heart_rate_bpm': hr, 'beats': e['beats'],
                                    'warmup': skip_beats, 'segments': e['segments']}
        if e['drift_pct'] is not None:
            result['convergence_drift_pct'][run_name] = e['drift_pct']
    total_s = time.perf_counter() - t0
    result['meta'] = dict(info, beats_read=table.n, skip_beats=skip_beats, min_beats=min_beats, max_beats=max_beats,
                          series_resting_hr_bpm=({'SHR': series[0], 'HHR': series[1]} if series else None),
                          notes=notes, read_s=read_s, beats_per_s_read=table.n / read_s if read_s > 0 else None,
                          wall_s=total_s, ramps=sum(1 for g in result['segments'] if g['kind'] == 'ramp'),
                          transient_skip=f'the first {skip_beats} beats of every steady segment (--skip-beats)')
    return result, Session(table, segments, t_s)


# ----------------------------------------------------------------------------- presentation
def groups_table(result: dict):
    """Mean ± SD of the 16 variables, one column per analysed group."""
    from af_hemo_ros.analysis.tables import Table, fmt_mean_sd
    from af_hemo_ros.analysis.variables import BY_KEY, RESULT_KEYS
    groups = [g for g in result['groups'] if g['summary'] is not None]
    header = ['variable'] + [f'{g["name"]} (n={g["beats"]})' for g in groups]
    csv_header = ['variable', 'unit'] + [f'{g["name"]} {kind}' for g in groups for kind in ('mean', 'sd')]
    hr_row = ['heart rate [bpm]'] + [f'{g["heart_rate_bpm"]["mean"]:.1f} ± {g["heart_rate_bpm"]["sd"]:.1f}'
                                      for g in groups]
    rows = [hr_row] + [[f'{BY_KEY[k].label} [{BY_KEY[k].unit}]'] + [fmt_mean_sd(k, g['summary'][k]) for g in groups]
                       for k in RESULT_KEYS]
    csv_rows = [['heart_rate', 'bpm'] + [float(g['heart_rate_bpm'][kind]) for g in groups for kind in ('mean', 'sd')]]
    csv_rows += [[k, BY_KEY[k].unit] + [float(g['summary'][k][kind]) for g in groups for kind in ('mean', 'sd')]
                 for k in RESULT_KEYS]
    skipped = [g['name'] for g in result['groups'] if g['summary'] is None]
    notes = [f'Steady segments grouped by (rhythm, resting HR, MET); transient skip: the first '
             f'{result["meta"]["skip_beats"]} beats of each steady segment; ramps not analysed. Heart '
             'rate: 60 / mean RR ± SD of the beat rates. SD: of the continuous signal for P_sas, '
             'P_pas, P_pvn; across beats otherwise.']
    if skipped:
        shown = ', '.join(skipped[:6]) + (f' and {len(skipped) - 6} more' if len(skipped) > 6 else '')
        notes.append(f'Not analysed (too few beats after the skip): {shown}')
    return Table('Recorded groups: mean ± SD', header, rows, csv_header, csv_rows, notes)


def segments_table(result: dict):
    """One row per steady segment or ramp: when, what, how many beats, mean HR."""
    from af_hemo_ros.analysis.tables import Table
    header = ['segment', 'stream', 'from [s]', 'to [s]', 'beats', 'kept', 'rhythm', 'resting HR [bpm]',
              'MET', 'heart rate [bpm]']
    rows, csv_rows = [], []
    for n, seg in enumerate(result['segments'], 1):
        span = lambda pair: f'{pair[0]:.3g}' if pair[0] == pair[1] else f'{pair[0]:.3g} -> {pair[1]:.3g}'  # noqa: E731
        sec = lambda t: f'{0.0 if abs(t) < 0.05 else t:.1f}'  # noqa: E731  (no "-0.0")
        hr = seg['heart_rate_bpm']
        kept = str(seg.get('kept_beats', '-'))
        rows.append([f'{n} {seg["kind"]}', seg['stream'].rsplit(':', 1)[-1], sec(seg['t_start_s']),
                     sec(seg['t_end_s']), str(seg['beats']), kept, seg['rhythm'],
                     span(seg['resting_heart_rate_bpm']), span(seg['met']), f'{hr["mean"]:.1f} ± {hr["sd"]:.1f}'])
        csv_rows.append([n, seg['kind'], seg['stream'], seg['t_start_s'], seg['t_end_s'], seg['beats'],
                         seg.get('kept_beats', ''), seg['rhythm'], *seg['resting_heart_rate_bpm'], *seg['met'],
                         hr['mean'], hr['sd']])
    csv_header = ['segment', 'kind', 'stream', 't_start_s', 't_end_s', 'beats', 'kept_beats', 'rhythm',
                  'resting_hr_from_bpm', 'resting_hr_to_bpm', 'met_from', 'met_to', 'heart_rate_mean_bpm',
                  'heart_rate_sd_bpm']
    notes = [f'Transient skip: {result["meta"]["transient_skip"]}; ramps (MET or resting HR changing '
             'every few beats) are reported, not analysed. Heart rate: 60 / mean RR ± SD of beat rates '
             '(all beats of the segment, transient included).']
    return Table('Segments: steady stretches and ramps', header, rows, csv_header, csv_rows, notes)


def session_timelines(result: dict, session: Session) -> list:
    """One Timeline per stream (recorded patient), with its segments and events."""
    from af_hemo_ros.analysis.timeline import Timeline
    table, out = session.table, []
    origins = stream_origins_ns(table)
    for stream, origin in origins.items():
        rows = [i for i in range(table.n) if table.stream[i] == stream]
        segs = [(d, s) for d, s in zip(result['segments'], session.segments) if s.stream == stream]
        skip = result['meta']['skip_beats']
        steady = []
        for d, s in segs:
            if d['kind'] == 'steady' and len(s.indices) > skip:
                first_kept = s.indices[skip]
                t0 = session.t_s[first_kept] - float(table.columns['rr_s'][first_kept])
                steady.append((t0, d['t_end_s'], f'{d["met"][0]:g} MET'))
        ramps = [(d['t_start_s'], d['t_end_s'], 'ramp') for d, _ in segs if d['kind'] == 'ramp']
        recording = table.recording[rows[0]]
        events = [((t - origin) / NS_PER_S, kind, message) for t, kind, message in table.events.get(recording, [])]
        label = stream.rsplit(':', 1)[-1]
        out.append(Timeline.from_columns(label, session.t_s, table.columns, rows, steady=steady,
                                         ramps=ramps, events=events))
    return out


def write_timelines(result: dict, session: Session, out_dir=None, path=None) -> list:
    """timeline.png (one per recorded patient: timeline_<n>.png) into out_dir, or at path."""
    from pathlib import Path

    from af_hemo_ros.analysis.timeline import plot_timelines
    timelines = session_timelines(result, session)
    written = []
    for n, tl in enumerate(timelines, 1):
        if path is not None:
            target = Path(path) if len(timelines) == 1 else Path(path).with_name(f'{Path(path).stem}_{n}.png')
        else:
            target = Path(out_dir) / ('timeline.png' if len(timelines) == 1 else f'timeline_{n}.png')
        sources = ', '.join(sorted({str(r) for r in result['meta']['recordings']}))
        written.append(plot_timelines([tl], target, title=f'{tl.label} — {sources}'))
    return written


def _af_table_with_recorded_hrs(result: dict):
    from af_hemo_ros.analysis import tables
    table = tables.af_table(result['af'])
    hrs = {label: {m: result['runs'][f'{label} {m} MET']['hr_bpm'] for m in MET_LEVELS} for label in ('SHR', 'HHR')}
    table.header = ['variable'] + [f'{tables._met_label(m)} {s} ({hrs[s][m]:.0f} bpm)'
                                   for m in MET_LEVELS for s in ('SHR', 'HHR')]
    table.title = 'AF groups from the recording: mean ± SD (as the paper\'s Table 4)'
    return table


def write_outputs(out_dir, result: dict, session: Session | None = None) -> list:
    from af_hemo_ros.analysis import plots, tables
    from af_hemo_ros.analysis.results_io import write_json
    written = [write_json(out_dir / 'results.json', result)]
    written += segments_table(result).write(out_dir, 'segments')
    if session is not None:
        written += write_timelines(result, session, out_dir=out_dir)
    if any(g['summary'] is not None for g in result['groups']):
        written += groups_table(result).write(out_dir, 'groups')
    partial = result.get('vci_partial')
    if result['vci'] is None and partial is not None:
        written += tables.vci_table(partial['vci'], partial['vci_direction']).write(out_dir, 'vci_table')
        written.append(plots.fig3_vci(partial['vci'], _padded_af(result['af']), out_dir / 'fig3_vci.png'))
    if result['convergence_drift_pct']:
        written += tables.convergence_table(result['convergence_drift_pct']).write(out_dir, 'convergence')
    if result['vci'] is not None:
        written += _af_table_with_recorded_hrs(result).write(out_dir, 'af_table')
        written += tables.vci_table(result['vci'], result['vci_direction']).write(out_dir, 'vci_table')
        written.append(plots.fig3_vci(result['vci'], result['af'], out_dir / 'fig3_vci.png'))
        written.append(plots.fig4_co_pvn(result['vci'], result['af'], out_dir / 'fig4_co_pvn.png'))
    if all(m in result['sr'] for m in MET_LEVELS):
        written += tables.sr_table(result['sr']).write(out_dir, 'sr_table')
    return written


def run(args: argparse.Namespace) -> int:
    from af_hemo_ros.analysis.outdir import check_output_file, prepare_out_dir
    from af_hemo_ros.analysis.results_io import write_json
    from af_hemo_ros.analysis import tables
    from af_hemo_ros.analysis.vci import headline
    json_path = check_output_file(args.json) if args.json else None  # fail before reading anything
    out_dir = prepare_out_dir(args.out) if args.out else None
    timeline_path = None
    if not args.no_timeline and (args.timeline or out_dir is None):
        from pathlib import Path
        default = Path(os.path.basename(os.path.normpath(str(args.recordings[0])))).stem + '_timeline.png'
        timeline_path = check_output_file(args.timeline or default)
    result, session = analyse_session(args.recordings, args.skip_beats, args.min_beats, args.shr, args.hhr,
                                      args.max_beats)
    meta = result['meta']
    for text in meta['warnings']:
        print(f'af-hemo analyze: warning: {text}', file=sys.stderr)
    if not args.quiet:
        print(f'{meta["beats_read"]} beats from {len(meta["files"])} file(s) '
              f'({meta["beats_per_s_read"]:.0f} beats/s read); transient skip: {meta["transient_skip"]} '
              f'= {meta["skip_beats"]} beats')
        print(segments_table(result).text())
        if any(g['summary'] is not None for g in result['groups']):
            print(groups_table(result).text())
        if result['vci'] is not None:
            s = meta['series_resting_hr_bpm']
            print(f'SHR = resting {s["SHR"]:g} bpm, HHR = resting {s["HHR"]:g} bpm')
            print(tables.vci_table(result['vci'], result['vci_direction']).text())
            print('Headline:')
            for line in headline(result['vci'], result['vci_direction']):
                print('  ' + line)
        for note in meta['notes']:
            print(f'note: {note}')
    if json_path is not None:
        write_json(json_path, result)
        if not args.quiet:
            print(f'wrote {json_path}')
    if out_dir is not None:
        written = write_outputs(out_dir, result, None if args.no_timeline or args.timeline else session)
        if not args.quiet:
            print(f'wrote {len(written)} files to {out_dir}')
    if timeline_path is not None:
        for path in write_timelines(result, session, path=timeline_path):
            if not args.quiet:
                print(f'wrote {path}')
    return 0


if __name__ == '__main__':  # pragma: no cover
    parser = argparse.ArgumentParser(prog='af-hemo analyze')
    add_arguments(parser)
    sys.exit(run(parser.parse_args()))
