"""Coefficients of the Rosenbrock methods (KPP / Hairer-Wanner form).

Stage i: Y_i = y + sum_j a_ij K_j,  F_i = f(t + alpha_i h, Y_i),
         (I/(γh) - J) K_i = F_i + sum_j (c_ij / h) K_j + h·gamma_i·∂f/∂t,
y_new = y + sum_i m_i K_i, error estimate sum_i e_i K_i (order ELO).
The test test_model_integrator.py checks the convergence order of each set numerically.
"""
import numpy as np

# RODAS3 (Sandu et al. 1997): 4 stages, order 3 (embedded 2), stiffly accurate, L-stable, γ = 1/2.
RODAS3 = dict(
    gamma_diag=0.5,
    a=np.array([[0, 0, 0, 0], [0, 0, 0, 0], [2, 0, 0, 0], [2, 0, 1, 0]], dtype=float),
    c=np.array([[0, 0, 0, 0], [4, 0, 0, 0], [1, -1, 0, 0], [1, -1, -8.0 / 3.0, 0]], dtype=float),
    m=np.array([2.0, 0.0, 1.0, 1.0]),
    e=np.array([0.0, 0.0, 0.0, 1.0]),
    alpha=np.array([0.0, 0.0, 1.0, 1.0]),
    gamma=np.array([0.5, 1.5, 0.0, 0.0]),
    elo=3.0,
)

_a7, _a8, _a9, _a10 = 0.1221224509226641e+01, 0.6019134481288629e+01, 0.1253708332932087e+02, -0.6878860361058950
# RODAS4 (Hairer & Wanner): 6 stages, order 4 (embedded 3), stiffly accurate, L-stable, γ = 1/4.
RODAS4 = dict(
    gamma_diag=0.25,
    a=np.array([
        [0, 0, 0, 0, 0, 0],
        [0.1544000000000000e+01, 0, 0, 0, 0, 0],
        [0.9466785280815826, 0.2557011698983284, 0, 0, 0, 0],
        [0.3314825187068521e+01, 0.2896124015972201e+01, 0.9986419139977817, 0, 0, 0],
        [_a7, _a8, _a9, _a10, 0, 0],
        [_a7, _a8, _a9, _a10, 1.0, 0]]),
    c=np.array([
        [0, 0, 0, 0, 0, 0],
        [-0.5668800000000000e+01, 0, 0, 0, 0, 0],
        [-0.2430093356833875e+01, -0.2063599157091915, 0, 0, 0, 0],
        [-0.1073529058151375, -0.9594562251023355e+01, -0.2047028614809616e+02, 0, 0, 0],
        [0.7496443313967647e+01, -0.1024680431464352e+02, -0.3399990352819905e+02,
         0.1170890893206160e+02, 0, 0],
        [0.8083246795921522e+01, -0.7981132988064893e+01, -0.3152159432874371e+02,
         0.1631930543123136e+02, -0.6058818238834054e+01, 0]]),
    m=np.array([_a7, _a8, _a9, _a10, 1.0, 1.0]),
    e=np.array([0.0, 0.0, 0.0, 0.0, 0.0, 1.0]),
    alpha=np.array([0.0, 0.386, 0.210, 0.630, 1.0, 1.0]),
    gamma=np.array([0.25, -0.1043, 0.1035, -0.3620000000000023e-01, 0.0, 0.0]),
    elo=4.0,
)
