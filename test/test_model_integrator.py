"""The integrator: Rosenbrock coefficient sets (convergence order) and step-size independence."""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from af_hemo_ros.model import METRIC_NAMES, Simulator, default_parameters
from af_hemo_ros.model.rosenbrock import RODAS3, RODAS4


def _f(t, y):
    return np.array([-2 * y[0] + y[1] ** 2 + np.sin(t), y[0] - y[1] - 0.1 * y[1] ** 3])


def _jac(t, y):
    return np.array([[-2.0, 2 * y[1]], [1.0, -1 - 0.3 * y[1] ** 2]])


def _ft(t, y):
    return np.array([np.cos(t), 0.0])


def _integrate(M, n, embedded):
    """n fixed steps over [0, 2] of a non-autonomous nonlinear test problem (KPP form)."""
    t, y, h = 0.0, np.array([1.0, 0.5]), 2.0 / n
    for _ in range(n):
        G = np.eye(2) / (h * M['gamma_diag']) - _jac(t, y)
        K = []
        for i in range(len(M['m'])):
            Y = y + sum(M['a'][i, j] * K[j] for j in range(i))
            r = (_f(t + M['alpha'][i] * h, Y) + sum(M['c'][i, j] / h * K[j] for j in range(i))
                 + h * M['gamma'][i] * _ft(t, y))
            K.append(np.linalg.solve(G, r))
        ynew = y + sum(M['m'][i] * K[i] for i in range(len(K)))
        err = sum(M['e'][i] * K[i] for i in range(len(K)))
        y = ynew - err if embedded else ynew
        t += h
    return y


@pytest.mark.parametrize('M,order', [(RODAS3, 3), (RODAS4, 4)])
def test_rosenbrock_coefficients_have_their_order(M, order):
    ref = solve_ivp(_f, (0, 2), [1.0, 0.5], method='DOP853', rtol=1e-13, atol=1e-13).y[:, -1]
    for embedded, p in ((False, order), (True, order - 1)):
        e1, e2 = (np.abs(_integrate(M, n, embedded) - ref).max() for n in (40, 80))
        assert np.log2(e1 / e2) == pytest.approx(p, abs=0.25)


def test_methods_agree_on_beat_metrics():
    p = default_parameters()
    start = Simulator(p)
    start.run_beats([0.8] * 25)
    y = start.state
    ref = Simulator(p, initial_state=y, method='rodas4', rtol=1e-7).run_beats([0.8] * 2)
    # p_lved is read at mitral closure, which the shipped set (variant J, a slower-closing mitral
    # leaflet) puts on the steep early rise of the LV pressure: a small error in the closure time
    # is a larger one in p_lved. Measured against rtol 1e-7 (integrator of main 3a26bd6): 7.7e-3
    # at rodas4 rtol 1e-3, 4.4e-3 at rodas3 1e-3 (the real-time default); every other metric of
    # these runs within 1.4e-3.
    for method, rtol, tol, tol_lved in (('rodas4', 1e-3, 5e-3, 1e-2), ('rodas3', 1e-4, 2e-3, 2e-3),
                                        ('ode23s', 1e-4, 5e-3, 5e-3)):
        m = Simulator(p, initial_state=y, method=method, rtol=rtol).run_beats([0.8] * 2)
        for name in METRIC_NAMES[4:]:
            t = tol_lved if name == 'p_lved' else tol
            assert m[name] == pytest.approx(ref[name], rel=t), (method, name)
    m = Simulator(p, initial_state=y, method='rk4', dt_s=2e-5).run_beats([0.8] * 2)
    for name in METRIC_NAMES[4:]:
        assert m[name] == pytest.approx(ref[name], rel=1e-3), ('rk4', name)
