"""Metric definitions: per-beat values against the sampled signals, and summarize()."""
import numpy as np
import pytest

from af_hemo_ros.model import (RESULT_KEYS, SIGNAL_NAMES, BeatMetrics, Simulator, default_parameters,
                               summarize)
from af_hemo_ros.model.metrics import METRIC_NAMES

MMHG_ML_J = 1.33322e-4


def _sig(res, name):
    return res.samples[:, SIGNAL_NAMES.index(name)]


@pytest.fixture(scope='module')
def sampled_beat():
    sim = Simulator(default_parameters(), atria_active=True, rtol=1e-5)
    sim.run_beats([0.75] * 30)
    return sim.step_beat(0.75, sample_rate_hz=20000.0)


def test_beat_metrics_match_their_definitions_on_samples(sampled_beat):
    r = sampled_beat
    m = r.metrics
    rr = m.rr_s
    hr = 60.0 / rr
    t = r.t
    assert m.heart_rate_bpm == pytest.approx(80.0)
    p_sas = _sig(r, 'p_sas')
    assert m.p_sas_mean == pytest.approx(np.trapezoid(p_sas, t) / (t[-1] - t[0]), rel=2e-3)
    assert m.p_sas_syst == pytest.approx(p_sas.max(), rel=1e-4)
    assert m.p_sas_dias == pytest.approx(p_sas.min(), rel=1e-4)
    p_pas = _sig(r, 'p_pas')
    assert m.p_pas_syst == pytest.approx(p_pas.max(), rel=1e-4)
    assert m.p_pas_dias == pytest.approx(p_pas.min(), rel=1e-4)
    assert m.p_pvn_mean == pytest.approx(_sig(r, 'p_pvn').mean(), rel=1e-3)
    assert m.p_sas_sd == pytest.approx(p_sas.std(), rel=5e-3)
    assert m.p_pvn_sd == pytest.approx(_sig(r, 'p_pvn').std(), rel=2e-2)
    # TTI/min: whole-beat integral of p_lv times HR; SW/min: PV-loop area times HR, in J/min
    p_lv, v_lv = _sig(r, 'p_lv'), _sig(r, 'v_lv')
    assert m.tti_min == pytest.approx(p_lv.mean() * rr * hr, rel=2e-3)
    loop = -np.sum(0.5 * (p_lv[1:] + p_lv[:-1]) * np.diff(v_lv))
    assert m.sw_min == pytest.approx(loop * MMHG_ML_J * hr, rel=1e-2)
    # end-diastole = mitral closure before the aortic opening; end-systole = aortic closure
    th_mi, th_ao = _sig(r, 'theta_mi'), _sig(r, 'theta_ao')
    closed = 5.0 + 1e-9
    i_open_ao = np.argmax(th_ao > closed)
    i_ed = np.flatnonzero((th_mi[:i_open_ao] > closed))[-1] + 1
    assert m.v_lved == pytest.approx(v_lv[i_ed], abs=0.05)
    assert m.p_lved == pytest.approx(p_lv[i_ed], abs=0.05)
    assert m.v_laed == pytest.approx(_sig(r, 'v_la')[i_ed], abs=0.05)
    assert m.p_laed == pytest.approx(_sig(r, 'p_la')[i_ed], abs=0.02)
    i_es = i_open_ao + np.argmax(th_ao[i_open_ao:] <= closed)
    assert m.v_lves == pytest.approx(v_lv[i_es], abs=0.05)
    # derived quantities
    assert m.sv == pytest.approx(m.v_lved - m.v_lves)
    assert m.ef == pytest.approx(100 * m.sv / m.v_lved)
    assert m.co == pytest.approx(m.sv * hr / 1000)
    # the atrium is relaxed at end-diastole: P_laed = p0 + E_la,min (V_laed - V0_la) (model.md §10)
    p = default_parameters()
    assert m.p_laed == pytest.approx(p.p0 + p.E_la_min * (m.v_laed - p.V0_la), rel=1e-9)


def _record(k, rr, **values):
    base = {name: 0.0 for name in METRIC_NAMES}
    base.update(beat_index=k, rr_s=rr, heart_rate_bpm=60 / rr, **values)
    return BeatMetrics(**base)


def test_summarize_rebuilds_the_run_signal_sd_from_beats():
    rng = np.random.default_rng(2)
    rrs = rng.uniform(0.4, 1.1, 40)
    fs = 2000.0
    records, whole = [], []
    for k, rr in enumerate(rrs):
        tt = np.arange(int(round(rr * fs))) / fs
        x = 90 + 5 * rng.normal() + 15 * np.sin(2 * np.pi * tt / rr) ** 2
        whole.append(x)
        records.append(_record(k, len(tt) / fs, p_sas_mean=x.mean(), p_sas_sd=x.std(),
                               sv=70 + k, p_sas_syst=x.max()))
    whole = np.concatenate(whole)
    s = summarize(records)
    assert set(s) == set(RESULT_KEYS)
    assert s['P_sas']['mean'] == pytest.approx(whole.mean(), rel=1e-12)
    assert s['P_sas']['sd'] == pytest.approx(whole.std(), rel=1e-9)
    svs = 70 + np.arange(40)
    assert s['SV'] == {'mean': pytest.approx(svs.mean()), 'sd': pytest.approx(svs.std())}
    # the same from the structured array of run_beats and from a dict of arrays
    arr = Simulator(default_parameters()).run_beats([0.8] * 4)
    s1 = summarize(arr)
    s2 = summarize({n: arr[n] for n in arr.dtype.names})
    assert s1 == s2
    assert s1['CO']['mean'] == pytest.approx(np.mean(arr['co']))


def test_summarize_rejects_empty_or_incomplete():
    with pytest.raises(ValueError):
        summarize([])
    with pytest.raises(ValueError, match='lack'):
        summarize({'rr_s': np.ones(3)})
