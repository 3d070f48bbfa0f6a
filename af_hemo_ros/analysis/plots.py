"""The study's figures as PNG (matplotlib, Agg canvas; no display needed).

Fig 3 (``fig3_vci.png``): one panel per exercise grade, VCI of every variable, solid line at 1,
dashed at 0.85 and 1.15. VCI = |Δq_SHR| / |Δq_HHR| (never negative); the marker fill is the
direction of change from rest (analysis/vci.py): the LEFT half of the dot is the SHR direction and
the RIGHT half the HHR direction, black = rises, white = falls. So: black dot = up (rises in
both), white = down (falls in both), left black/right white = up/down (rises in SHR, falls in
HHR; the paper's three cases), and left white/right black = down/up (the case the paper does not
draw). A grey half = no change from rest in that series. Optional error bars: the range of the
VCI across structural model variants (``af-hemo study --variants``). The axis fits the data
within 0..4; VCIs beyond are drawn on its edge as a triangle with the value written beside.

Fig 4 (``fig4_co_pvn.png``): mean CO and mean P_pvn against MET for SHR and HHR (error bars =
the SD of the study tables), with their VCI_4, VCI_6, VCI_8 below.
"""
from __future__ import annotations

import math
from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from af_hemo_ros.analysis.variables import BY_KEY, EXERCISE_GRADES, MET_LEVELS, RESULT_KEYS, series_hr_bpm
from af_hemo_ros.analysis.vci import (
    DOWN, FALL_BOTH, FALL_SHR_RISE_HHR, RELEVANT_HIGH, RELEVANT_LOW, RISE_BOTH, RISE_SHR_FALL_HHR, UP,
    directions,
)

HALF_COLOUR = {UP: 'black', DOWN: 'white'}
"""Face colour of one half of a Fig 3 marker by that series' direction (grey: flat)."""


def marker_style(code: str) -> tuple[str, str, str]:
    """(fillstyle, left = SHR face colour, right = HHR face colour) of a direction code."""
    shr, _, hhr = code.partition('/')
    hhr = hhr or shr
    left, right = HALF_COLOUR.get(shr, '0.6'), HALF_COLOUR.get(hhr, '0.6')
    return ('full', left, left) if left == right else ('left', left, right)


VCI_AXIS_LIMITS = (0.0, 4.0)
"""Widest Fig 3 y range (the axis fits the data inside it); values outside are drawn at the edge
as triangles labelled with their value."""


def _save(fig: Figure, path) -> Path:
    path = Path(path)
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=120)
    return path


def _reference_lines(ax) -> None:
    ax.axhline(1.0, color='black', lw=1.0)
    for y in (RELEVANT_LOW, RELEVANT_HIGH):
        ax.axhline(y, color='black', lw=0.8, ls='--')


def fig3_vci(vci: dict, af: dict, path, ranges: dict | None = None) -> Path:
    """VCI of every variable per grade, markers by direction of change (module docstring).

    ranges: optional {var: {grade: (low, high)}} drawn as error bars (the spread across model
    variants)."""
    dirs = directions(af)
    finite = [v for k in RESULT_KEYS for v in vci[k].values() if v is not None and math.isfinite(v)]
    if ranges:
        finite += [x for k in ranges for g in ranges[k] for x in ranges[k][g]
                   if x is not None and math.isfinite(x)]
    lo = max(VCI_AXIS_LIMITS[0], min([0.5] + finite) - 0.2)
    hi = min(VCI_AXIS_LIMITS[1], max([1.5] + finite) + 0.2)
    fig = Figure(figsize=(11, 9), constrained_layout=True)
    axes = fig.subplots(len(EXERCISE_GRADES), 1, sharex=True)
    x = list(range(len(RESULT_KEYS)))
    for ax, g in zip(axes, EXERCISE_GRADES):
        _reference_lines(ax)
        for i, k in enumerate(RESULT_KEYS):
            v = vci[k][g]
            fill, face, alt = marker_style(dirs[k][g])
            if v is None or not math.isfinite(v):
                ax.annotate('n/a', (i, 1.0), ha='center', va='bottom', fontsize=8, color='0.4')
                continue
            if ranges and k in ranges and g in ranges[k]:
                r_lo, r_hi = (min(max(b, lo), hi) for b in ranges[k][g])
                ax.plot([i, i], [r_lo, r_hi], color='tab:blue', lw=2.0, solid_capstyle='butt', zorder=1)
                ax.plot([i - 0.15, i + 0.15], [r_lo, r_lo], color='tab:blue', lw=1.2, zorder=1)
                ax.plot([i - 0.15, i + 0.15], [r_hi, r_hi], color='tab:blue', lw=1.2, zorder=1)
            shown, marker = v, 'o'
            if v > hi or v < lo:           # only beyond VCI_AXIS_LIMITS
                shown = hi if v > hi else lo
                marker = '^' if v > hi else 'v'
                ax.annotate(f'{v:.2f}', (i, shown), xytext=(6, 0), textcoords='offset points',
                            va='center', fontsize=8)
            ax.plot([i], [shown], marker=marker, ms=10, ls='none', mec='black', mew=1.0,
                    fillstyle=fill, mfc=face, mfcalt=alt, zorder=2)
        ax.set_ylim(lo, hi)
        ax.set_ylabel(f'VCI$_{g}$')
        ax.set_title(f'{g} METs', loc='left', fontsize=10)
        ax.grid(axis='x', color='0.9')
    from matplotlib.lines import Line2D
    legend_text = {RISE_BOTH: 'up: rises in SHR and HHR', FALL_BOTH: 'down: falls in SHR and HHR',
                   RISE_SHR_FALL_HHR: 'up/down: rises in SHR, falls in HHR',
                   FALL_SHR_RISE_HHR: 'down/up: falls in SHR, rises in HHR'}
    handles = []
    for d, t in legend_text.items():
        fill, face, alt = marker_style(d)
        handles.append(Line2D([], [], marker='o', ms=9, ls='none', mec='black', fillstyle=fill,
                              mfc=face, mfcalt=alt, label=t))
    if ranges:
        handles.append(Line2D([], [], color='tab:blue', lw=2.0, label='range across model variants'))
    fig.legend(handles=handles, loc='outside lower center', fontsize=9, ncol=3 if ranges else 4, frameon=False,
               title='marker: left half = SHR, right half = HHR; black = rises from rest, white = falls',
               title_fontsize=9)
    axes[-1].set_xticks(x)
    axes[-1].set_xticklabels([BY_KEY[k].label for k in RESULT_KEYS], rotation=45, ha='right')
    fig.suptitle('VCI = |q_ex - q_rest|_SHR / |q_ex - q_rest|_HHR;  lines at 0.85, 1, 1.15', fontsize=10)
    return _save(fig, path)


def fig4_co_pvn(vci: dict, af: dict, path) -> Path:
    """Mean CO and P_pvn vs MET for SHR and HHR, and their VCIs."""
    mets = [float(m) for m in MET_LEVELS]
    grades = [float(g) for g in EXERCISE_GRADES]
    fig = Figure(figsize=(10, 7), constrained_layout=True)
    axes = fig.subplots(2, 2, sharex='col', gridspec_kw={'height_ratios': [2, 1]})
    names = {'CO': 'CO', 'P_pvn': 'P_pvn'}
    for col, key in enumerate(('CO', 'P_pvn')):
        top, bottom = axes[0][col], axes[1][col]
        for series, style in (('SHR', dict(color='tab:blue', marker='o')),
                              ('HHR', dict(color='tab:red', marker='s'))):
            means = [float(af[series][m][key]['mean']) for m in MET_LEVELS]
            sds = [float(af[series][m][key]['sd']) for m in MET_LEVELS]
            hrs = f'{series_hr_bpm(series, MET_LEVELS[0]):g}-{series_hr_bpm(series, MET_LEVELS[-1]):g} bpm'
            top.errorbar(mets, means, yerr=sds, capsize=3, label=f'{series} ({hrs})', **style)
        top.set_ylabel(f'{names[key]} [{BY_KEY[key].unit}]')
        top.legend()
        top.set_title(f'mean {names[key]} (± SD)', fontsize=10)
        values = [vci[key][g] for g in EXERCISE_GRADES]
        finite = [(x, v) for x, v in zip(grades, values) if v is not None and math.isfinite(v)]
        _reference_lines(bottom)
        if finite:
            bottom.plot([x for x, _ in finite], [v for _, v in finite], 'ko-')
        bottom.set_ylabel(f'VCI {names[key]}')
        bottom.set_xlabel('exercise [METs]')
        bottom.set_xticks(mets)
    return _save(fig, path)


def fig2_rr_density(rr_by_run: dict, rows: dict, path) -> Path:
    """Fig 2: probability density of the RR intervals of each AF run (histogram) with the EMG
    density of the run's Table 3 mu, sigma, gamma overlaid. One panel per series (SHR, HHR)."""
    import numpy as np
    from af_hemo_ros.analysis.rr_stats import emg_pdf
    fig = Figure(figsize=(11, 4.8), constrained_layout=True)
    axes = fig.subplots(1, 2, sharey=True)
    colours = ['tab:blue', 'tab:green', 'tab:orange', 'tab:red']
    for ax, series in zip(axes, ('SHR', 'HHR')):
        names = [n for n in rr_by_run if n.startswith(series)]
        for colour, name in zip(colours, names):
            hr, rr = rr_by_run[name]
            rr = np.asarray(rr, dtype=float)
            edges = np.arange(0.2, 2.0 + 1e-9, 0.02)
            dens, _ = np.histogram(rr, bins=edges, density=True)
            ax.stairs(dens, edges, color=colour, alpha=0.6, fill=True, label=f'{name} ({hr:g} bpm): simulated')
            t = rows[name]['target']
            x = np.linspace(0.2, 2.0, 600)
            ax.plot(x, emg_pdf(x, t['mu_g_s'], t['sigma_g_s'], t['gamma_hz']), color=colour, lw=1.6,
                    label=f'EMG mu={t["mu_s"]:.3f} s, sigma={t["sigma_s"]:.3f} s, gamma={t["gamma_hz"]:.2f} Hz')
        ax.set_xlim(0.2, 1.9)
        ax.set_xlabel('RR [s]')
        ax.set_title(f'AF, {series}', fontsize=10)
        ax.legend(fontsize=7)
    axes[0].set_ylabel('probability density [1/s]')
    fig.suptitle('RR probability density of each AF run (bars) and the EMG density of Table 3 (lines)',
                 fontsize=10)
    return _save(fig, path)


def fig1_gamma(rows: dict, path) -> Path:
    """The paper's Fig 1 without the long-term AF database points: gamma = -9.2 RR + 14.6 and each
    AF run's gamma, target (Table 3) and as realised."""
    import numpy as np
    from af_hemo_ros.analysis.rr_stats import gamma_law_hz
    fig = Figure(figsize=(7, 5), constrained_layout=True)
    ax = fig.subplots()
    x = np.linspace(0.3, 1.0, 50)
    ax.plot(x, gamma_law_hz(x), 'k-', label='gamma = -9.2 RR + 14.6 (paper, Fig 1)')
    for series, marker in (('SHR', 'o'), ('HHR', 's')):
        names = [n for n in rows if n.startswith(series)]
        ax.plot([rows[n]['target']['mu_s'] for n in names], [rows[n]['target']['gamma_hz'] for n in names],
                marker, mfc='none', mec='black', ms=9, ls='none', label=f'{series}: target (Table 3)')
        ax.plot([rows[n]['achieved']['mu_s'] for n in names], [rows[n]['achieved']['gamma_hz'] for n in names],
                marker, color='tab:red', ms=5, ls='none', label=f'{series}: realised (mean RR, moment gamma)')
    ax.set_xlabel('mean RR [s]')
    ax.set_ylabel('gamma [Hz]')
    ax.legend(fontsize=8)
    ax.set_title('Exponential rate of the AF RR intervals against the mean RR', fontsize=10)
    return _save(fig, path)
