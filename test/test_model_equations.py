"""Equations of the K&S model: activation, valve law, Jacobian, linear solver, conservation."""
import math

import numpy as np
import pytest

from af_hemo_ros.model import Parameters
from af_hemo_ros.model import linsolve
from af_hemo_ros.model.circulation import (N_STATE, RING, compliances, initial_state, jacobian,
                                           jacobian_ring, pack_parameters, rhs, signals, SIGNAL_NAMES)
from af_hemo_ros.model.heart import atrial_activation, atrial_timing, ventricular_activation
from af_hemo_ros.model.valves import area_ratio, dynamic_valve_flow, leaflet_gate, orifice_valve_flow


def test_ventricular_activation_double_cosine():
    T_vcp, T_vrp = 0.3, 0.15
    assert ventricular_activation(0.0, T_vcp, T_vrp)[0] == 0.0
    assert ventricular_activation(0.15, T_vcp, T_vrp)[0] == pytest.approx(0.5)
    assert ventricular_activation(0.3, T_vcp, T_vrp)[0] == pytest.approx(1.0)
    assert ventricular_activation(0.375, T_vcp, T_vrp)[0] == pytest.approx(0.5)
    assert ventricular_activation(0.45, T_vcp, T_vrp)[0] == pytest.approx(0.0, abs=1e-12)
    assert ventricular_activation(0.7, T_vcp, T_vrp) == (0.0, 0.0)
    # the returned derivative is de/dt
    for t in (0.05, 0.2, 0.33, 0.4):
        e1, de = ventricular_activation(t, T_vcp, T_vrp)
        e2, _ = ventricular_activation(t + 1e-7, T_vcp, T_vrp)
        assert de == pytest.approx((e2 - e1) / 1e-7, rel=1e-4)


def test_atrial_p_wave_and_timing_law():
    onset, width = atrial_timing(1.0, 0.92, 0.09)
    assert (onset, width) == pytest.approx((0.92, 0.09))      # K&S at RR = 1 s
    onset, width = atrial_timing(0.64, 0.92, 0.09)            # sqrt(0.64) = 0.8
    assert onset == pytest.approx(0.64 - 0.08 * 0.8) and width == pytest.approx(0.072)
    assert atrial_activation(0.92 + 0.045, 0.92, 0.09)[0] == pytest.approx(1.0)
    assert atrial_activation(0.91, 0.92, 0.09)[0] == 0.0
    assert atrial_activation(0.92 + 0.09, 0.92, 0.09)[0] == 0.0


def test_valve_flow_law_uses_healthy_denominator():
    arden = (1 - math.cos(math.radians(75))) ** 2
    assert area_ratio(math.radians(75), arden)[0] == pytest.approx(1.0)
    assert area_ratio(math.radians(5), arden)[0] == pytest.approx(2.6e-5, rel=0.05)   # model.md §1.2
    q, dq_ddp, dq_dth = dynamic_valve_flow(16.0, math.radians(75), 350.0, arden)
    assert q == pytest.approx(350.0 * 4.0)
    assert dynamic_valve_flow(-16.0, math.radians(40), 350.0, arden)[0] == pytest.approx(
        -350.0 * 4.0 * area_ratio(math.radians(40), arden)[0])
    assert orifice_valve_flow(9.0, 400.0)[0] == pytest.approx(1200.0)
    assert orifice_valve_flow(-9.0, 400.0) == (0.0, 0.0)


def test_leaflet_gate_stops():
    tmin, tmax = math.radians(5), math.radians(75)
    assert leaflet_gate(1.0, tmax, tmin, tmax) == 0.0       # resting on the open stop
    assert leaflet_gate(-1.0, tmax, tmin, tmax) == 1.0
    assert leaflet_gate(-1.0, tmin, tmin, tmax) == 0.0      # resting closed
    assert leaflet_gate(1.0, tmin, tmin, tmax) == 1.0


def _random_state(rng, p):
    y = initial_state(p)
    y[:4] = rng.uniform(30, 150, 4)
    y[4:10] = rng.uniform(2, 120, 6)
    y[10:14] = rng.normal(0, 80, 4)
    y[14:18] = rng.uniform(0.1, 1.25, 4)
    y[18:22] = rng.normal(0, 30, 4)
    return y


@pytest.mark.parametrize('valve_model, mitral', [('dynamic', {}), ('orifice', {}),
                                                 ('dynamic', {'K_p_mi': 4000.0, 'K_f_mi': 97.0})])
def test_jacobian_matches_finite_differences(valve_model, mitral):
    rng = np.random.default_rng(3)
    p = Parameters(valve_model=valve_model, **mitral)
    prm = pack_parameters(p)
    for _ in range(4):
        y = _random_state(rng, p)
        E = rng.uniform(0.1, 2.0, 4)
        dE = rng.normal(0, 3, 4)
        J = np.empty((N_STATE, N_STATE))
        ft = np.empty(N_STATE)
        jacobian(y, E, dE, prm, J, ft)
        f0 = np.empty(N_STATE)
        f1 = np.empty(N_STATE)
        rhs(y, E, prm, f0)
        for j in range(N_STATE):
            h = 1e-6 * max(1.0, abs(y[j]))
            yp = y.copy()
            yp[j] += h
            rhs(yp, E, prm, f1)
            col = (f1 - f0) / h
            np.testing.assert_allclose(J[:, j], col, rtol=1e-3, atol=1e-3 * (1 + np.abs(col).max()))
        # explicit time dependence through the elastances
        rhs(y, E + 1e-7 * dE, prm, f1)
        np.testing.assert_allclose(ft, (f1 - f0) / 1e-7, rtol=1e-3, atol=1e-3 * (1 + np.abs(ft).max()))


def test_mitral_leaflet_coefficients_act_on_the_mitral_valve_only():
    """K_p_mi / K_f_mi change dω_mi/dt (by exactly the pressure and friction terms) and nothing else."""
    rng = np.random.default_rng(5)
    base = Parameters()
    y = _random_state(rng, base)
    E = rng.uniform(0.1, 2.0, 4)
    f0, f1 = np.empty(N_STATE), np.empty(N_STATE)
    rhs(y, E, pack_parameters(base), f0)
    rhs(y, E, pack_parameters(base.replace(K_f_mi=2.0 * base.K_f, K_p_mi=base.K_p)), f1)
    changed = np.flatnonzero(f1 != f0)
    assert changed.tolist() in ([18], [])      # omega_mi only (or nothing if its gate is shut)
    if changed.size:
        assert f1[18] - f0[18] == pytest.approx(-base.K_f * y[18])
    rhs(y, E, pack_parameters(base.replace(K_f=2.0 * base.K_f, K_f_mi=base.K_f)), f1)
    assert f1[18] == f0[18] and not np.array_equal(f1[19:22], f0[19:22])


def test_structured_solver_equals_dense_solve():
    rng = np.random.default_rng(5)
    p = Parameters()
    prm = pack_parameters(p)
    for hd in (1e-5, 3e-4, 2e-3):
        y = _random_state(rng, p)
        E = rng.uniform(0.1, 2.0, 4)
        dE = rng.normal(0, 3, 4)
        J = np.empty((N_STATE, N_STATE))
        ft = np.empty(N_STATE)
        jacobian(y, E, dE, prm, J, ft)
        Jc = np.empty((14, 14))
        jv = np.empty((4, 6))
        ft2 = np.empty(N_STATE)
        jacobian_ring(y, E, dE, prm, Jc, jv, ft2)
        np.testing.assert_allclose(Jc, J[np.ix_(RING, RING)], atol=1e-12)
        np.testing.assert_allclose(ft2, ft, rtol=1e-12, atol=1e-9)
        Wc = np.empty((14, 14))
        vc = np.empty((4, linsolve.N_VC))
        assert linsolve.factor(Jc, jv, hd, True, Wc, vc)
        b = rng.normal(size=N_STATE)
        x = np.empty(N_STATE)
        linsolve.solve(Wc, vc, jv, hd, b, x, np.empty(14))
        np.testing.assert_allclose((np.eye(N_STATE) - hd * J) @ x, b, atol=1e-9)


def test_rhs_conserves_volume_and_signals_are_consistent():
    rng = np.random.default_rng(7)
    p = Parameters()
    prm = pack_parameters(p)
    c = compliances(p)
    for _ in range(5):
        y = _random_state(rng, p)
        E = rng.uniform(0.1, 2.0, 4)
        f = np.empty(N_STATE)
        rhs(y, E, prm, f)
        assert abs(c @ f) < 1e-9 * (1 + np.abs(f).max())
        s = np.empty(len(SIGNAL_NAMES))
        signals(y, E, prm, s)
        sig = dict(zip(SIGNAL_NAMES, s))
        assert sig['p_lv'] == pytest.approx(p.p0 + E[1] * (y[1] - p.V0_lv))
        assert sig['q_svn'] == pytest.approx((y[6] - sig['p_ra']) / p.R_svn)
        # dV_lv/dt = Q_mi - Q_ao
        assert f[1] == pytest.approx(sig['q_mi'] - sig['q_ao'], abs=1e-9)


def test_initial_state_matches_ks_and_volume():
    p = Parameters(C_sas=0.08, C_sat=1.6, stressed_volume_ml=1327.4)
    y = initial_state(p)
    assert y[1] == pytest.approx(500.0) and y[3] == pytest.approx(500.0)
    assert compliances(p) @ y == pytest.approx(1327.4)
    assert compliances(Parameters()) @ initial_state(Parameters(stressed_volume_ml=1000)) == pytest.approx(1000)


def test_leaflets_on_their_stops_read_the_trigonometry_table_with_the_same_numbers():
    """valve_terms takes cos/sin of a leaflet resting exactly on a stop from pack_parameters'
    table (a speed-up): the table holds leaflet_trig's floats, and valve_terms gives bit for bit
    what the valve laws give with the trigonometry computed."""
    from af_hemo_ros.model.circulation import (I_OMEGA, I_THETA, P_ARDEN, P_CQ, P_KB, P_KF,
                                               P_KF_MI, P_KP, P_KP_MI, P_KV, P_THMAX, P_THMIN,
                                               P_TRIG_MAX, P_TRIG_MIN, VALVE_FROM, VALVE_TO,
                                               chamber_pressures, valve_terms)
    from af_hemo_ros.model.valves import leaflet_force, leaflet_trig
    p = Parameters()
    prm = pack_parameters(p)
    assert tuple(prm[P_TRIG_MIN:P_TRIG_MIN + 4]) == leaflet_trig(prm[P_THMIN])
    for k in range(4):
        j = P_TRIG_MAX + 4 * k
        assert tuple(prm[j:j + 4]) == leaflet_trig(prm[P_THMAX + k])
    y = initial_state(p)
    E = np.array([0.15, 2.0, 0.1, 0.6])
    pr = np.empty(10)
    for stops in ([prm[P_THMIN]] * 4, [prm[P_THMAX + k] for k in range(4)]):
        y[I_THETA:I_THETA + 4] = stops
        y[I_OMEGA:I_OMEGA + 4] = 0.0
        chamber_pressures(y, E, prm, pr)
        for k in range(4):
            dp = pr[VALVE_FROM[k]] - pr[VALVE_TO[k]]
            th = y[I_THETA + k]
            q, gq, qth = dynamic_valve_flow(dp, th, prm[P_CQ + k], prm[P_ARDEN])
            kp, kf = (prm[P_KP_MI], prm[P_KF_MI]) if k == 0 else (prm[P_KP], prm[P_KF])
            F, f_dp, f_q, f_th = leaflet_force(dp, q, th, 0.0, kp, kf, prm[P_KB], prm[P_KV + k])
            gate = leaflet_gate(F, th, prm[P_THMIN], prm[P_THMAX + k])
            expected = (q, gq, qth, F * gate, gate * (f_dp + f_q * gq), gate * (f_th + f_q * qth), -gate * kf)
            assert valve_terms(y, pr, prm, k) == expected
