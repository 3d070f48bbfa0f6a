"""Regression against the CirculatorySystemModels.jl reference trajectories (model.md §7)."""
import csv
from pathlib import Path

import numpy as np
import pytest

from af_hemo_ros.model import SIGNAL_NAMES, Simulator
from af_hemo_ros.model.parameters import ks_parameters

# A copy of ../shared/data/csm (MIT, CirculatorySystemModels.jl) ships with the tests so the
# regression never depends on the checkout's surroundings.
CSM_DIR = Path(__file__).resolve().parent / 'data' / 'csm'
COLUMNS = {'LV_V': 'v_lv', 'RV_V': 'v_rv', 'LA_V': 'v_la', 'RA_V': 'v_ra', 'SAS_S_p': 'p_sas',
           'SAS_L_q': 'q_sas', 'SAT_S_p': 'p_sat', 'SAT_L_q': 'q_sat', 'SVN_C_p': 'p_svn',
           'PAS_S_p': 'p_pas', 'PAS_L_q': 'q_pas', 'PAT_S_p': 'p_pat', 'PAT_L_q': 'q_pat',
           'PVN_C_p': 'p_pvn'}


def _load(name):
    path = CSM_DIR / name
    if not path.is_file():
        pytest.fail(f'CSM reference data missing: {path}')
    with open(path) as f:
        rows = list(csv.reader(f))
    return rows[0], np.array(rows[1:], dtype=float)


def _simulate_t19_to_20(p):
    """K&S at 60 bpm from the K&S initial state, sampled at 100 Hz over t = 19..20 s."""
    sim = Simulator(p, atria_active=True, rtol=1e-6)
    sim.run_beats([1.0] * 19)
    return sim.step_beat(1.0, sample_rate_hz=100.0)


@pytest.mark.parametrize('case', ['simple', 'complex'])
def test_reference_trajectory(case):
    ks = ks_parameters()
    if case == 'simple':
        header, data = _load('ShiSimple.csv')
        p = ks.replace(valve_model='orifice')
    else:
        header, data = _load('ShiComplex.csv')
        p = ks.replace(theta_max_ao_deg=40.0, K_b=0.0, K_v_ao=3.5)
        assert np.allclose(data[:, 0], 19.0 + 0.01 * np.arange(len(data)))
    res = _simulate_t19_to_20(p)
    assert res.first_sample_index == 1900 and len(res.t) == 100
    for col, sig in COLUMNS.items():
        ref = data[:100, header.index(col)]
        ours = res.samples[:, SIGNAL_NAMES.index(sig)]
        scale = np.abs(ref).max()
        err = np.abs(ours - ref).max() / scale
        assert err < 2e-3, f'{case} {col}: max deviation {err:.2e} of its peak'
    # published summary figures (model.md §7)
    v_lv = res.samples[:, SIGNAL_NAMES.index('v_lv')]
    if case == 'simple':
        assert v_lv.min() == pytest.approx(55.84, abs=0.1) and v_lv.max() == pytest.approx(141.71, abs=0.1)
    else:
        assert v_lv.min() == pytest.approx(66.4, abs=0.3) and v_lv.max() == pytest.approx(149.2, abs=0.3)
