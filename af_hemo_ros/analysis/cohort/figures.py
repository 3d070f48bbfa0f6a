"""Population figures of a cohort run (PNG, matplotlib Agg)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from af_hemo_ros.analysis.variables import BY_KEY, EXERCISE_GRADES, RESULT_KEYS
from af_hemo_ros.analysis.vci import RELEVANT_HIGH, RELEVANT_LOW, is_opposite

VCI_AXIS = (0.0, 3.0)       # VCIs are >= 0 (|dq_SHR| / |dq_HHR|); larger values sit on the edge


def _pyplot():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def vci_distributions(vrows: list[dict], path: Path, title: str) -> Path:
    """Each VCI's distribution across patients, one panel per grade, thresholds drawn."""
    plt = _pyplot()
    n_patients = len({r['patient'] for r in vrows})
    fig, axes = plt.subplots(1, len(EXERCISE_GRADES), figsize=(15, 6.5), sharey=True)
    rng = np.random.default_rng(0)     # jitter of the dots only
    for ax, g in zip(axes, EXERCISE_GRADES):
        data, opposite = [], []
        for var in RESULT_KEYS:
            cell = [r for r in vrows if r['variable'] == var and r['grade_met'] == int(g)
                    and np.isfinite(r['vci'])]
            data.append(np.array([r['vci'] for r in cell]))
            opposite.append(np.array([is_opposite(r['direction']) for r in cell], dtype=bool))
        ax.axvspan(RELEVANT_LOW, RELEVANT_HIGH, color='0.92', zorder=0)   # "not relevant" band
        for x in (RELEVANT_LOW, RELEVANT_HIGH):
            ax.axvline(x, color='tab:red', lw=1.0, ls='--', zorder=1)
        ax.axvline(1.0, color='0.5', lw=0.8, zorder=1)
        clipped = [np.clip(d, *VCI_AXIS) for d in data]
        ax.boxplot(clipped, orientation='horizontal', widths=0.6, showfliers=False, zorder=2,
                   medianprops={'color': 'black'})
        for k, d in enumerate(clipped):
            y = k + 1 + rng.uniform(-0.18, 0.18, d.size)
            colors = np.where(opposite[k], 'tab:red', 'tab:blue')
            ax.scatter(d, y, s=9, alpha=0.6, c=colors, zorder=3, lw=0)
        ax.set_yticks(range(1, len(RESULT_KEYS) + 1))
        ax.set_yticklabels([BY_KEY[k].label for k in RESULT_KEYS])
        ax.set_xlim(VCI_AXIS[0] - 0.05, VCI_AXIS[1] + 0.05)
        ax.invert_yaxis()
        ax.set_xlabel(f'VCI at {g} METs')
        ax.set_title(f'{g} METs')
        ax.grid(axis='x', color='0.85', lw=0.5)
    fig.suptitle(f'{title}: VCI across {n_patients} patients (box: quartiles; dots: patients, red = SHR and '
                 f'HHR move in opposite directions; dashed: {RELEVANT_LOW} / {RELEVANT_HIGH}; '
                 f'values above {VCI_AXIS[1]:g} on the edge)',
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


SCORE_PANELS = (('P_pvn_mmhg', 'time-averaged P_pvn [mmHg]'), ('MAP_mmhg', 'MAP [mmHg]'),
                ('CO_l_min', 'CO [l/min]'), ('HR_mean_bpm', 'HR mean [bpm]'),
                ('pvn_above_first_limit_pct', 'time P_pvn above the first limit [%]'))


def scorecard_distributions(rows: list[dict], path: Path, title: str) -> Path:
    """Score-card numbers across patients, uncontrolled vs controlled (a line joins a patient)."""
    plt = _pyplot()
    labels = [l for l in ('uncontrolled', 'controlled') if any(r['run'] == l for r in rows)]
    fig, axes = plt.subplots(1, len(SCORE_PANELS), figsize=(16, 4.6))
    by = {(r['patient'], r['run']): r for r in rows}
    patients = sorted({r['patient'] for r in rows})
    for ax, (key, label) in zip(axes, SCORE_PANELS):
        data = [np.array([by[(p, l)][key] for p in patients if (p, l) in by], dtype=float)
                for l in labels]
        if len(labels) == 2:
            for p in patients:
                if (p, labels[0]) in by and (p, labels[1]) in by:
                    ax.plot([1, 2], [by[(p, labels[0])][key], by[(p, labels[1])][key]],
                            color='0.7', lw=0.6, zorder=1)
        ax.boxplot(data, widths=0.5, showfliers=False, medianprops={'color': 'black'})
        for k, d in enumerate(data):
            ax.scatter(np.full(d.size, k + 1.0), d, s=10, alpha=0.6, zorder=3,
                       color=('tab:orange' if labels[k] == 'uncontrolled' else 'tab:blue'), lw=0)
        ax.set_xticks(range(1, len(labels) + 1))
        ax.set_xticklabels(labels)
        ax.set_title(label, fontsize=9)
        ax.grid(axis='y', color='0.85', lw=0.5)
    fig.suptitle(f'{title}: score cards of {len(patients)} patients', fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)
