"""The study's tables, each as CSV (numbers) and Markdown / plain text (formatted).

* AF table (the paper's Table 4): mean ± SD of the 16 variables in the 8 AF runs, columns grouped
  by exercise level, SHR beside HHR.
* VCI table (Table 5): VCI_4, VCI_6, VCI_8 (absolute ratios) with the direction of the change
  (up, down, up/down, down/up; analysis/vci.py); relevant values (>= 1.15 or <= 0.85) in bold
  in Markdown, with a ``*`` in plain text, and as true/false columns in CSV.
* SR table: the model's sinus-rhythm runs beside the paper's Table 2 with the % difference.
* Convergence table: per run, the drift of every mean between the two halves of the run.
"""
from __future__ import annotations

import csv
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

from af_hemo_ros.analysis.reference import table2
from af_hemo_ros.analysis.variables import (
    BY_KEY, EXERCISE_GRADES, MET_LEVELS, RESULT_KEYS, VARIABLES, series_hr_bpm,
)
from af_hemo_ros.analysis.vci import is_relevant


@dataclass
class Table:
    title: str
    header: list[str]                 # formatted view
    rows: list[list[str]]
    csv_header: list[str]             # numeric view
    csv_rows: list[list]
    notes: list[str] = field(default_factory=list)

    def markdown(self) -> str:
        lines = [f'**{self.title}**', '', '| ' + ' | '.join(self.header) + ' |',
                 '|' + '|'.join('---' for _ in self.header) + '|']
        lines += ['| ' + ' | '.join(r) + ' |' for r in self.rows]
        if self.notes:
            lines += [''] + self.notes
        return '\n'.join(lines) + '\n'

    def text(self) -> str:
        """Aligned plain text for the terminal (Markdown bold turned into a trailing '*')."""
        rows = [[re.sub(r'\*\*(.*?)\*\*', r'\1*', c) for c in r] for r in self.rows]
        widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(self.header)]
        fmt = lambda cells: '  '.join(c.ljust(w) if i == 0 else c.rjust(w)
                                      for i, (c, w) in enumerate(zip(cells, widths)))
        out = [self.title, fmt(self.header), '  '.join('-' * w for w in widths)]
        out += [fmt(r) for r in rows]
        out += self.notes
        return '\n'.join(out) + '\n'

    def write(self, directory, stem: str) -> list[Path]:
        directory = Path(directory)
        csv_path, md_path = directory / f'{stem}.csv', directory / f'{stem}.md'
        with open(csv_path, 'w', newline='') as fh:
            w = csv.writer(fh)
            w.writerow(self.csv_header)
            w.writerows([[_csv_cell(c) for c in r] for r in self.csv_rows])
        md_path.write_text(self.markdown())
        return [csv_path, md_path]


def _csv_cell(x):
    if isinstance(x, float):
        return '' if not math.isfinite(x) else repr(round(x, 6))
    return x


def fmt_value(key: str, x: float) -> str:
    if x is None or not math.isfinite(x):
        return 'n/a'
    return f'{x:.{BY_KEY[key].decimals}f}'


def fmt_mean_sd(key: str, entry: dict) -> str:
    return f'{fmt_value(key, entry["mean"])} ± {fmt_value(key, entry["sd"])}'


def _row_label(key: str) -> str:
    v = BY_KEY[key]
    return f'{v.label} [{v.unit}]'


def _met_label(met: str) -> str:
    return '1 MET' if met == '1' else f'{met} METs'


# ---------------------------------------------------------------------------------------------

def af_table(af: dict) -> Table:
    """Mean ± SD of the 16 variables in the 8 AF runs ({"SHR": {met: summary}, "HHR": ...})."""
    cols = [(met, s) for met in MET_LEVELS for s in ('SHR', 'HHR')]
    header = ['variable'] + [f'{_met_label(m)} {s} ({series_hr_bpm(s, m):g} bpm)' for m, s in cols]
    csv_header = ['variable', 'unit'] + [f'{s}_{m}MET_{kind}' for m, s in cols for kind in ('mean', 'sd')]
    rows, csv_rows = [], []
    for k in RESULT_KEYS:
        rows.append([_row_label(k)] + [fmt_mean_sd(k, af[s][m][k]) for m, s in cols])
        csv_rows.append([k, BY_KEY[k].unit] + [float(af[s][m][k][kind]) for m, s in cols
                                               for kind in ('mean', 'sd')])
    notes = ['SD: of the continuous signal for the mean pressures P_sas, P_pas, P_pvn; '
             'across beats for everything else.']
    return Table('AF runs: mean ± SD (as the paper\'s Table 4)', header, rows, csv_header, csv_rows, notes)


def vci_table(vci: dict, dirs: dict | None = None) -> Table:
    """VCI_4, VCI_6, VCI_8 of every variable with its direction (``dirs``, analysis/vci.py
    ``directions``); relevant entries marked."""
    header = ['variable'] + [f'VCI_{g}' for g in EXERCISE_GRADES]
    csv_header = (['variable'] + [f'VCI_{g}' for g in EXERCISE_GRADES]
                  + [f'relevant_{g}' for g in EXERCISE_GRADES]
                  + ([f'direction_{g}' for g in EXERCISE_GRADES] if dirs else []))
    rows, csv_rows = [], []
    for k in RESULT_KEYS:
        cells = []
        for g in EXERCISE_GRADES:
            x = vci[k][g]
            s = 'n/a' if x is None or not math.isfinite(x) else f'{x:.2f}'
            s = f'**{s}**' if is_relevant(x) else s
            cells.append(f'{s} {dirs[k][g]}' if dirs else s)
        rows.append([_row_label(k)] + cells)
        csv_rows.append([k] + [math.nan if vci[k][g] is None else float(vci[k][g]) for g in EXERCISE_GRADES]
                        + [str(is_relevant(vci[k][g])).lower() for g in EXERCISE_GRADES]
                        + ([dirs[k][g] for g in EXERCISE_GRADES] if dirs else []))
    notes = ['VCI_ex = |q_ex - q_1MET|_SHR / |q_ex - q_1MET|_HHR on the run means (never negative); '
             'relevant (bold, * in text) when VCI >= 1.15 or <= 0.85; n/a: no HHR change.']
    if dirs:
        notes.append('direction of the change from rest: up = rises in SHR and HHR, down = falls in both, '
                     'up/down = rises in SHR and falls in HHR, down/up = the reverse; flat = no change.')
    return Table('Variation comparative index (as the paper\'s Table 5)', header, rows, csv_header, csv_rows, notes)


def sr_table(sr: dict, reference: dict | None = None) -> Table:
    """The model's SR runs ({met: summary}) beside the paper's Table 2 (or ``reference``)."""
    reference = table2() if reference is None else reference
    header = ['variable']
    csv_header = ['variable', 'unit']
    for m in MET_LEVELS:
        hr = series_hr_bpm('SR', m)
        header += [f'{_met_label(m)} ({hr:g}) model', 'paper', 'diff %']
        csv_header += [f'{m}MET_model_mean', f'{m}MET_model_sd', f'{m}MET_paper', f'{m}MET_diff_pct']
    rows, csv_rows = [], []
    for k in RESULT_KEYS:
        row, crow = [_row_label(k)], [k, BY_KEY[k].unit]
        for m in MET_LEVELS:
            model = float(sr[m][k]['mean'])
            paper = float(reference[k][m])
            diff = 100.0 * (model - paper) / paper
            row += [fmt_value(k, model), fmt_value(k, paper), f'{diff:+.1f}']
            crow += [model, float(sr[m][k]['sd']), paper, diff]
        rows.append(row)
        csv_rows.append(crow)
    return Table('Sinus rhythm (constant RR): model vs the paper\'s Table 2', header, rows,
                 csv_header, csv_rows)


def convergence_table(drifts: dict[str, dict[str, float]], rr_drifts: dict[str, float] | None = None) -> Table:
    """Rows = runs, columns = max |drift|, its variable, the RR drift and every variable's drift."""
    from af_hemo_ros.analysis.statistics import worst_drift
    rr_drifts = rr_drifts or {}
    header = ['run', 'max abs drift %', 'worst variable', 'mean RR drift %'] + [BY_KEY[k].label for k in RESULT_KEYS]
    csv_header = (['run', 'max_abs_drift_pct', 'worst_variable', 'rr_drift_pct']
                  + [f'{k}_drift_pct' for k in RESULT_KEYS])
    rows, csv_rows = [], []
    for run, d in drifts.items():
        var, worst = worst_drift(d)
        rr = rr_drifts.get(run, math.nan)
        rows.append([run, f'{abs(worst):.2f}', BY_KEY[var].label,
                     'n/a' if not math.isfinite(rr) else f'{rr:+.2f}'] + [f'{d[k]:+.2f}' for k in RESULT_KEYS])
        csv_rows.append([run, abs(worst), var, float(rr)] + [float(d[k]) for k in RESULT_KEYS])
    notes = ['drift % = 100 (mean of 2nd half - mean of 1st half) / |mean of the run|, per variable; '
             'mean RR drift % = the same for the RR intervals (AF: the 1/f Gaussian part wanders, '
             'so the two halves of one run differ in mean rate).']
    return Table('Convergence: how much each mean moves between the two halves of a run',
                 header, rows, csv_header, csv_rows, notes)


def vci_spread_table(replicates: dict) -> Table:
    """VCI mean ± SD across seeds, [min, max] and how many seeds call it relevant."""
    spread, seeds = replicates['vci'], replicates['seeds']
    n = len(seeds)
    header = ['variable'] + [f'VCI_{g} mean ± SD [min, max] (relevant)' for g in EXERCISE_GRADES]
    csv_header = ['variable'] + [f'VCI_{g}_{s}' for g in EXERCISE_GRADES
                                 for s in ('mean', 'sd', 'min', 'max', 'relevant_count')]
    rows, csv_rows = [], []
    f2 = lambda x: 'n/a' if x is None or not math.isfinite(x) else f'{x:.2f}'
    for k in RESULT_KEYS:
        cells, crow = [], [k]
        for g in EXERCISE_GRADES:
            e = spread[k][g]
            cells.append(f'{f2(e["mean"])} ± {f2(e["sd"])} [{f2(e["min"])}, {f2(e["max"])}] ({e["relevant_count"]}/{n})')
            crow += [float(e['mean']), float(e['sd']), float(e['min']), float(e['max']), int(e['relevant_count'])]
        rows.append([_row_label(k)] + cells)
        csv_rows.append(crow)
    notes = [f'{n} realizations of the AF RR series (seeds {", ".join(map(str, seeds))}), the same seed '
             'in all AF runs of one realization; (k/n) = in how many realizations the VCI is relevant.']
    return Table('VCI across seeds (seed-to-seed uncertainty of one realization)',
                 header, rows, csv_header, csv_rows, notes)


def summary_table(summary: dict, title: str) -> Table:
    """The 16 variables of one configuration as mean ± SD (for `af-hemo simulate`)."""
    header = ['variable', 'mean ± SD', 'SD kind']
    csv_header = ['variable', 'unit', 'mean', 'sd', 'sd_kind']
    rows = [[_row_label(v.key), fmt_mean_sd(v.key, summary[v.key]), v.sd_kind] for v in VARIABLES]
    csv_rows = [[v.key, v.unit, float(summary[v.key]['mean']), float(summary[v.key]['sd']), v.sd_kind]
                for v in VARIABLES]
    return Table(title, header, rows, csv_header, csv_rows)


def table3_table(rows: dict[str, dict]) -> Table:
    """The paper's Table 3 as realised: target and achieved mu, sigma, gamma of every AF run
    (analysis/rr_stats.py: achieved gamma by the EMG method of moments)."""
    header = ['run', 'HR [bpm]', 'mu [s] target', 'achieved', 'sigma [s] target', 'achieved',
              'gamma [Hz] target', 'achieved', 'beats']
    csv_header = ['run', 'hr_bpm', 'mu_target_s', 'mu_achieved_s', 'sigma_target_s', 'sigma_achieved_s',
                  'gamma_target_hz', 'gamma_achieved_hz', 'skewness_achieved', 'beats']
    out, csv_rows = [], []
    f4 = lambda x: 'n/a' if not math.isfinite(x) else f'{x:.4f}'
    for name, r in rows.items():
        t, a = r['target'], r['achieved']
        out.append([name, f'{r["hr_bpm"]:g}', f4(t['mu_s']), f4(a['mu_s']), f4(t['sigma_s']), f4(a['sigma_s']),
                    f4(t['gamma_hz']), f4(a['gamma_hz']), str(a['n'])])
        csv_rows.append([name, r['hr_bpm'], t['mu_s'], a['mu_s'], t['sigma_s'], a['sigma_s'], t['gamma_hz'],
                         a['gamma_hz'], a['skewness'], a['n']])
    notes = ['target: mu = 60/HR, sigma = 0.24 mu, gamma = -9.2 mu + 14.6 Hz (the paper\'s Table 3); '
             'achieved: over the kept beats of the run; gamma from the sample skewness '
             '(EMG method of moments: gamma = 1 / (sd (skew/2)^(1/3))).']
    return Table('AF RR intervals: the paper\'s Table 3, target and achieved', header, out, csv_header, csv_rows, notes)


def sr_af_table(sr: dict, af_shr: dict) -> Table:
    """Sinus rhythm vs AF at the same mean heart rates (SR and SHR: 70/90/110/130 bpm), per MET:
    SR mean, AF mean ± SD and AF vs SR in %."""
    header = ['variable']
    csv_header = ['variable', 'unit']
    for m in MET_LEVELS:
        hr = series_hr_bpm('SR', m)
        header += [f'{_met_label(m)} ({hr:g}) SR', 'AF', 'AF vs SR %']
        csv_header += [f'{m}MET_SR_mean', f'{m}MET_AF_mean', f'{m}MET_AF_sd', f'{m}MET_AF_vs_SR_pct']
    rows, csv_rows = [], []
    for k in RESULT_KEYS:
        row, crow = [_row_label(k)], [k, BY_KEY[k].unit]
        for m in MET_LEVELS:
            s, a = float(sr[m][k]['mean']), af_shr[m][k]
            diff = 100.0 * (float(a['mean']) - s) / s if s != 0 else math.nan
            row += [fmt_value(k, s), fmt_mean_sd(k, a), 'n/a' if not math.isfinite(diff) else f'{diff:+.1f}']
            crow += [s, float(a['mean']), float(a['sd']), diff]
        rows.append(row)
        csv_rows.append(crow)
    notes = ['SR: constant RR, active atria; AF: irregular (EMG) RR at the same mean rate, passive atria '
             '(the SHR series). SD as in the AF table.']
    return Table('Sinus rhythm vs AF at the same mean heart rate, per exercise level', header, rows,
                 csv_header, csv_rows, notes)


def vci_variants_table(variants: dict, main_vci: dict) -> Table:
    """Per VCI: the shipped model's value, its range [min, max] across the structural model
    variants (``af-hemo study --variants``) and in how many variants it reads "changes more with
    the slower resting HR" (VCI >= 1.15) / "with the higher" (<= 0.85); bold where they disagree."""
    names = variants['variants']
    n = len(names)
    spread = variants['vci']
    header = ['variable'] + [f'VCI_{g} [min, max] (SHR / HHR of {n})' for g in EXERCISE_GRADES]
    csv_header = ['variable'] + [f'VCI_{g}_{s}' for g in EXERCISE_GRADES
                                 for s in ('shipped', 'min', 'max', 'more_shr_count', 'more_hhr_count')]
    csv_header += [f'VCI_{g}_{v}' for g in EXERCISE_GRADES for v in names]
    f2 = lambda x: 'n/a' if x is None or not math.isfinite(x) else f'{x:.2f}'
    rows, csv_rows = [], []
    for k in RESULT_KEYS:
        cells, crow = [], [k]
        for g in EXERCISE_GRADES:
            e = spread[k][g]
            hi, lo = e['more_shr_count'], e['more_hhr_count']
            robust = n in (hi, lo) or hi + lo == 0
            cell = f'{f2(main_vci[k][g])} [{f2(e["min"])}, {f2(e["max"])}] ({hi} / {lo})'
            cells.append(cell if robust else f'**{cell}**')
            crow += [float(main_vci[k][g]), float(e['min']), float(e['max']), int(hi), int(lo)]
        crow += [float(spread[k][g]['values'][v]) for g in EXERCISE_GRADES for v in names]
        rows.append([_row_label(k)] + cells)
        csv_rows.append(crow)
    notes = [f'{n} model variants ({", ".join(names)}; the first is the shipped set), each fitted on the '
             'SR columns of Table 2, with a cross-validated error within 1.5x of the best (docs/model.md). '
             f'(a / b) = in a of the {n} variants the VCI is >= 1.15 (changes more with the slower resting HR), '
             'in b <= 0.85 (more with the higher); bold = the variants disagree on the reading.']
    return Table('VCI across structural model variants', header, rows, csv_header, csv_rows, notes)
