"""The 22-state K&S closed-loop right-hand side, its Jacobian, and the state layout.

State vector y (model.md §1), units ml, mmHg, ml/s, rad, rad/s:

    0 V_la   1 V_lv   2 V_ra   3 V_rv                    chamber volumes
    4 p_sas  5 p_sat  6 p_svn  7 p_pas  8 p_pat  9 p_pvn  compliance pressures
    10 Q_sas 11 Q_sat 12 Q_pas 13 Q_pat                   inductor flows
    14..17 theta_mi, theta_ao, theta_ti, theta_po          leaflet angles
    18..21 omega_mi, omega_ao, omega_ti, omega_po          leaflet angular velocities

The network is written as *nodes* 0..9 (the four chambers and six compliances; node i is
state i) joined by *flows*: four valves, two resistive veins (svn -> ra, pvn -> la) and four
inductors. A flow Q from node a to node b adds -Q·s_a to dy_a/dt and +Q·s_b to dy_b/dt, with
s = 1 for a chamber and 1/C for a compliance, so sum(V) + sum(C·p) is conserved exactly — also
by the Jacobian, which is assembled from the same flow derivatives.
With the orifice valve model the angle/velocity states stay constant (14 live states).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .parameters import Parameters
from .valves import dynamic_valve_flow_trig, leaflet_force_trig, leaflet_gate, leaflet_trig, orifice_valve_flow

N_STATE = 22
STATE_NAMES = ('V_la', 'V_lv', 'V_ra', 'V_rv', 'p_sas', 'p_sat', 'p_svn', 'p_pas', 'p_pat', 'p_pvn',
               'Q_sas', 'Q_sat', 'Q_pas', 'Q_pat', 'theta_mi', 'theta_ao', 'theta_ti', 'theta_po',
               'omega_mi', 'omega_ao', 'omega_ti', 'omega_po')
I_VLA, I_VLV, I_VRA, I_VRV = 0, 1, 2, 3
I_PSAS, I_PSAT, I_PSVN, I_PPAS, I_PPAT, I_PPVN = 4, 5, 6, 7, 8, 9
I_QSAS, I_QSAT, I_QPAS, I_QPAT = 10, 11, 12, 13
I_THETA = 14  # + valve index (mi, ao, ti, po)
I_OMEGA = 18

SIGNAL_NAMES = ('p_la', 'p_lv', 'p_ra', 'p_rv', 'p_sas', 'p_sat', 'p_svn', 'p_pas', 'p_pat', 'p_pvn',
                'v_la', 'v_lv', 'v_ra', 'v_rv', 'q_mi', 'q_ao', 'q_ti', 'q_po',
                'q_sas', 'q_sat', 'q_svn', 'q_pas', 'q_pat', 'q_pvn',
                'theta_mi', 'theta_ao', 'theta_ti', 'theta_po')
SIGNAL_UNITS = dict([(n, 'mmHg') for n in SIGNAL_NAMES[:10]] + [(n, 'ml') for n in SIGNAL_NAMES[10:14]]
                    + [(n, 'ml/s') for n in SIGNAL_NAMES[14:24]] + [(n, 'deg') for n in SIGNAL_NAMES[24:]])
N_SIGNAL = len(SIGNAL_NAMES)

# --- packed parameter vector (numba sees one float64 array) ----------------------------------
P_EMIN = 0      # 0..3: E_min of la, lv, ra, rv
P_EMAX = 4      # 4..7: E_max of la, lv, ra, rv
P_V0 = 8        # 8..11: V0 of la, lv, ra, rv
P_P0 = 12
P_R_SAS, P_C_SAS, P_L_SAS, P_R_SAT, P_C_SAT, P_L_SAT, P_R_SVN, P_C_SVN = range(13, 21)
P_R_PAS, P_C_PAS, P_L_PAS, P_R_PAT, P_C_PAT, P_L_PAT, P_R_PVN, P_C_PVN = range(21, 29)
P_CQ = 29       # 29..32: CQ mi, ao, ti, po
P_KP, P_KF, P_KB = 33, 34, 35
P_KV = 36       # 36..39
P_THMAX = 40    # 40..43 [rad]
P_THMIN = 44    # [rad]
P_ARDEN = 45    # (1 - cos theta_max,healthy)^2
P_DYNAMIC = 46  # 1.0 dynamic valves, 0.0 orifice
P_KP_MI, P_KF_MI = 47, 48   # the mitral valve's own K_p, K_f (the others use P_KP, P_KF)
# valves.leaflet_trig at the stops: at theta_min (49..52), at each valve's theta_max (53..68)
P_TRIG_MIN = 49
P_TRIG_MAX = 53
N_PRM = 69

VALVE_NAMES = ('mi', 'ao', 'ti', 'po')
_CHAMBERS = ('la', 'lv', 'ra', 'rv')
# flows between nodes: valves, then resistive veins, then inductors (from node, to node)
VALVE_FROM = np.array([0, 1, 2, 3], dtype=np.int64)   # la->lv, lv->sas, ra->rv, rv->pas
VALVE_TO = np.array([1, 4, 3, 7], dtype=np.int64)
IND_FROM = np.array([4, 5, 7, 8], dtype=np.int64)     # sas->sat, sat->svn, pas->pat, pat->pvn
IND_TO = np.array([5, 6, 8, 9], dtype=np.int64)
# K&S initial state (CSM ShiParam / CellML), model.md §2.1
KS_INITIAL = dict(V_la=20.0, V_lv=500.0, V_ra=20.0, V_rv=500.0, p_sas=100.0, p_sat=100.0, p_svn=0.0,
                  p_pas=30.0, p_pat=30.0, p_pvn=0.0)


def pack_parameters(p: Parameters) -> np.ndarray:
    """Parameters -> the float64 vector the compiled core reads."""
    v = np.zeros(N_PRM)
    for i, ch in enumerate(_CHAMBERS):
        v[P_EMIN + i] = getattr(p, f'E_{ch}_min')
        v[P_EMAX + i] = getattr(p, f'E_{ch}_max')
        v[P_V0 + i] = getattr(p, f'V0_{ch}')
    v[P_P0] = p.p0
    v[P_R_SAS], v[P_C_SAS], v[P_L_SAS] = p.R_sas, p.C_sas, p.L_sas
    v[P_R_SAT], v[P_C_SAT], v[P_L_SAT] = p.R_sat + p.R_sar + p.R_scp, p.C_sat, p.L_sat
    v[P_R_SVN], v[P_C_SVN] = p.R_svn, p.C_svn
    v[P_R_PAS], v[P_C_PAS], v[P_L_PAS] = p.R_pas, p.C_pas, p.L_pas
    v[P_R_PAT], v[P_C_PAT], v[P_L_PAT] = p.R_pat + p.R_par + p.R_pcp, p.C_pat, p.L_pat
    v[P_R_PVN], v[P_C_PVN] = p.R_pvn, p.C_pvn
    for i, name in enumerate(VALVE_NAMES):
        v[P_CQ + i] = getattr(p, f'CQ_{name}')
        v[P_KV + i] = getattr(p, f'K_v_{name}')
        v[P_THMAX + i] = math.radians(getattr(p, f'theta_max_{name}_deg'))
    v[P_KP], v[P_KF], v[P_KB] = p.K_p, p.K_f, p.K_b
    v[P_KP_MI], v[P_KF_MI] = p.K_p_mi, p.K_f_mi
    v[P_THMIN] = math.radians(p.theta_min_deg)
    v[P_ARDEN] = (1.0 - math.cos(math.radians(p.theta_max_healthy_deg))) ** 2
    v[P_DYNAMIC] = 1.0 if p.valve_model == 'dynamic' else 0.0
    v[P_TRIG_MIN:P_TRIG_MIN + 4] = leaflet_trig(v[P_THMIN])
    for i in range(4):
        v[P_TRIG_MAX + 4 * i:P_TRIG_MAX + 4 * i + 4] = leaflet_trig(v[P_THMAX + i])
    return v


def compliances(p: Parameters) -> np.ndarray:
    """Weights c with c·y = circulating volume [ml] (1 for volumes, C for pressures, 0 else)."""
    c = np.zeros(N_STATE)
    c[:4] = 1.0
    c[4:10] = [p.C_sas, p.C_sat, p.C_svn, p.C_pas, p.C_pat, p.C_pvn]
    return c


def total_volume(y: np.ndarray, p: Parameters) -> float:
    """Circulating (stressed) volume sum(V_chambers) + sum(C·p) [ml]."""
    return float(compliances(p) @ np.asarray(y, dtype=float))


def initial_state(p: Parameters) -> np.ndarray:
    """K&S initial state (model.md §2.1) with the ventricular volumes shifted equally so that
    the circulating volume equals p.stressed_volume_ml; valves closed (theta_min, omega 0)."""
    y = np.zeros(N_STATE)
    for i, name in enumerate(STATE_NAMES[:10]):
        y[i] = KS_INITIAL[name]
    y[I_THETA:I_THETA + 4] = math.radians(p.theta_min_deg)
    shift = p.stressed_volume_ml - total_volume(y, p)
    y[I_VLV] += 0.5 * shift
    y[I_VRV] += 0.5 * shift
    if y[I_VLV] <= p.V0_lv or y[I_VRV] <= p.V0_rv:
        raise ValueError(f'parameter stressed_volume_ml={p.stressed_volume_ml} is too small to fill '
                         'the ventricles from the K&S initial state')
    return y


@njit(cache=True, error_model='numpy')
def chamber_pressures(y, E, prm, pr):
    """Fill pr[0..9] with the node pressures: p0 + E(V - V0) for chambers, states for compliances."""
    for i in range(4):
        pr[i] = prm[P_P0] + E[i] * (y[i] - prm[P_V0 + i])
    for i in range(4, 10):
        pr[i] = y[i]


@njit(cache=True, error_model='numpy')
def node_scales(prm, sc):
    """sc[i] = 1 for chambers, 1/C for compliance nodes (the volume-to-state factor)."""
    for i in range(4):
        sc[i] = 1.0
    sc[4] = 1.0 / prm[P_C_SAS]
    sc[5] = 1.0 / prm[P_C_SAT]
    sc[6] = 1.0 / prm[P_C_SVN]
    sc[7] = 1.0 / prm[P_C_PAS]
    sc[8] = 1.0 / prm[P_C_PAT]
    sc[9] = 1.0 / prm[P_C_PVN]


@njit(cache=True, error_model='numpy', inline='always')
def valve_terms(y, pr, prm, k):
    """The valve physics of valve k (mi, ao, ti, po), written once for the right-hand side,
    the Jacobian and the signals.

    Returns (q, dq_ddp, dq_dth, acc, dacc_ddp, dacc_dth, dacc_dom): the flow Q [ml/s] from
    VALVE_FROM[k] to VALVE_TO[k] and its slopes in Δp = p_from - p_to and θ, and the leaflet's
    angular acceleration dω/dt = F·gate [rad/s²] with its slopes in Δp, θ and ω (all 0 for
    the orifice valve, whose leaflet states stay constant).
    """
    dp = pr[VALVE_FROM[k]] - pr[VALVE_TO[k]]
    if prm[P_DYNAMIC] > 0.5:
        th = y[I_THETA + k]
        om = y[I_OMEGA + k]
        # a leaflet resting exactly on a stop (most of the time) takes its trigonometry from the
        # table pack_parameters filled with the same function: the same numbers, no sin/cos
        if th == prm[P_THMIN]:
            trig = (prm[P_TRIG_MIN], prm[P_TRIG_MIN + 1], prm[P_TRIG_MIN + 2], prm[P_TRIG_MIN + 3])
        elif th == prm[P_THMAX + k]:
            j = P_TRIG_MAX + 4 * k
            trig = (prm[j], prm[j + 1], prm[j + 2], prm[j + 3])
        else:
            trig = leaflet_trig(th)
        q, gq, qth = dynamic_valve_flow_trig(dp, trig[0], trig[1], prm[P_CQ + k], prm[P_ARDEN])
        kp = prm[P_KP_MI] if k == 0 else prm[P_KP]
        kf = prm[P_KF_MI] if k == 0 else prm[P_KF]
        F, dF_ddp, dF_dq, dF_dth = leaflet_force_trig(dp, q, trig, om, kp, kf, prm[P_KB], prm[P_KV + k])
        gate = leaflet_gate(F, th, prm[P_THMIN], prm[P_THMAX + k])
        return (q, gq, qth, F * gate, gate * (dF_ddp + dF_dq * gq), gate * (dF_dth + dF_dq * qth),
                -gate * kf)
    q, gq = orifice_valve_flow(dp, prm[P_CQ + k])
    return q, gq, 0.0, 0.0, 0.0, 0.0, 0.0


@njit(cache=True, error_model='numpy')
def valve_flows(y, pr, prm, q):
    """Valve flows q[0..3] (mi, ao, ti, po) [ml/s]."""
    for k in range(4):
        q[k] = valve_terms(y, pr, prm, k)[0]


@njit(cache=True, error_model='numpy')
def clamp_leaflets(y, prm):
    """Leaflet stops: theta limited to [theta_min, theta_max], omega reset at a stop.
    Returns True if a leaflet was moved or stopped (the caller then re-evaluates f)."""
    clamped = False
    if prm[P_DYNAMIC] < 0.5:
        return clamped
    thmin = prm[P_THMIN]
    for k in range(4):
        thmax = prm[P_THMAX + k]
        if y[I_THETA + k] >= thmax:
            if y[I_THETA + k] > thmax or y[I_OMEGA + k] != 0.0:
                clamped = True
            y[I_THETA + k] = thmax
            y[I_OMEGA + k] = 0.0
        elif y[I_THETA + k] <= thmin:
            if y[I_THETA + k] < thmin or y[I_OMEGA + k] != 0.0:
                clamped = True
            y[I_THETA + k] = thmin
            y[I_OMEGA + k] = 0.0
    return clamped


@njit(cache=True, error_model='numpy')
def rhs(y, E, prm, f):
    """dy/dt of the 22-state model for chamber elastances E = (E_la, E_lv, E_ra, E_rv)."""
    sc = np.empty(10)
    node_scales(prm, sc)
    rhs_work(y, E, prm, f, sc, np.empty(10))


@njit(cache=True, error_model='numpy')
def rhs_work(y, E, prm, f, sc, pr):
    """rhs with caller-owned work arrays: sc = node scales (node_scales), pr = 10 scratch."""
    chamber_pressures(y, E, prm, pr)
    for i in range(N_STATE):
        f[i] = 0.0
    dynamic = prm[P_DYNAMIC] > 0.5
    for k in range(4):
        a = VALVE_FROM[k]
        b = VALVE_TO[k]
        q, _gq, _qth, acc, _ap, _ath, _aom = valve_terms(y, pr, prm, k)
        if dynamic:
            f[I_THETA + k] = y[I_OMEGA + k]
            f[I_OMEGA + k] = acc
        f[a] -= q * sc[a]
        f[b] += q * sc[b]
    q = (pr[6] - pr[2]) / prm[P_R_SVN]   # systemic veins -> right atrium
    f[6] -= q * sc[6]
    f[2] += q
    q = (pr[9] - pr[0]) / prm[P_R_PVN]   # pulmonary veins -> left atrium
    f[9] -= q * sc[9]
    f[0] += q
    for j in range(4):
        s = I_QSAS + j
        a = IND_FROM[j]
        b = IND_TO[j]
        R, L = _inductor_rl(prm, j)
        f[a] -= y[s] * sc[a]
        f[b] += y[s] * sc[b]
        f[s] = (pr[a] - pr[b] - R * y[s]) / L


@njit(cache=True, error_model='numpy')
def _inductor_rl(prm, j):
    if j == 0:
        return prm[P_R_SAS], prm[P_L_SAS]
    if j == 1:
        return prm[P_R_SAT], prm[P_L_SAT]
    if j == 2:
        return prm[P_R_PAS], prm[P_L_PAS]
    return prm[P_R_PAT], prm[P_L_PAT]


@njit(cache=True, error_model='numpy')
def signals(y, E, prm, out):
    """The SIGNAL_NAMES vector (pressures mmHg, volumes ml, flows ml/s, angles deg) at state y."""
    pr = np.empty(10)
    q = np.empty(4)
    chamber_pressures(y, E, prm, pr)
    valve_flows(y, pr, prm, q)
    for i in range(10):
        out[i] = pr[i]
    for i in range(4):
        out[10 + i] = y[i]
        out[14 + i] = q[i]
    out[18] = y[I_QSAS]
    out[19] = y[I_QSAT]
    out[20] = (pr[6] - pr[2]) / prm[P_R_SVN]
    out[21] = y[I_QPAS]
    out[22] = y[I_QPAT]
    out[23] = (pr[9] - pr[0]) / prm[P_R_PVN]
    dynamic = prm[P_DYNAMIC] > 0.5
    for k in range(4):
        if dynamic:
            th = min(max(y[I_THETA + k], prm[P_THMIN]), prm[P_THMAX + k])
        else:   # orifice valves are either fully open or closed
            th = prm[P_THMAX + k] if q[k] > 0.0 else prm[P_THMIN]
        out[24 + k] = th * 180.0 / math.pi


# --- structured Jacobian for the fast linear solver -------------------------------------------
# After the valve leaflet states are eliminated, the 14 circulation states form a ring in which
# every state couples only to its two neighbours (a cyclic tridiagonal matrix):
RING = np.array([I_VLA, I_VLV, I_PSAS, I_QSAS, I_PSAT, I_QSAT, I_PSVN, I_VRA, I_VRV, I_PPAS,
                 I_QPAS, I_PPAT, I_QPAT, I_PPVN], dtype=np.int64)
N_RING = 14
RING_POS = np.zeros(N_STATE, dtype=np.int64)
for _i, _s in enumerate(RING):
    RING_POS[_s] = _i
# per-valve Jacobian entries: dF_a/dθ, dF_b/dθ, dω'/dθ, dω'/dω, dω'/dy_a, dω'/dy_b
JV_A_TH, JV_B_TH, JV_W_TH, JV_W_W, JV_W_A, JV_W_B = range(6)


@njit(cache=True, error_model='numpy')
def _add_flow_derivative(Jc, sc, E, a, b, g):
    """Flow Q(p_a - p_b) with dQ/dΔp = g from node a to node b, into the ring Jacobian."""
    ea = E[a] if a < 4 else 1.0
    eb = E[b] if b < 4 else 1.0
    ia = RING_POS[a]
    ib = RING_POS[b]
    Jc[ia, ia] -= sc[a] * g * ea
    Jc[ia, ib] += sc[a] * g * eb
    Jc[ib, ia] += sc[b] * g * ea
    Jc[ib, ib] -= sc[b] * g * eb


@njit(cache=True, error_model='numpy')
def jacobian_ring(y, E, dE, prm, Jc, jv, ft):
    """The Jacobian in structured form: Jc (14x14, RING order) for the circulation states,
    jv (4x6) for the valve leaflet entries (JV_*), and ft = ∂f/∂t (22, state order).
    `jacobian` scatters the same entries into a dense matrix."""
    sc = np.empty(10)
    node_scales(prm, sc)
    jacobian_ring_work(y, E, dE, prm, Jc, jv, ft, sc, np.empty(10), np.empty(10))


@njit(cache=True, error_model='numpy')
def jacobian_ring_work(y, E, dE, prm, Jc, jv, ft, sc, pr, dpt):
    """jacobian_ring with caller-owned work arrays (sc from node scales, pr/dpt 10 scratch)."""
    chamber_pressures(y, E, prm, pr)
    for i in range(N_RING):
        for j in range(N_RING):
            Jc[i, j] = 0.0
    for k in range(4):
        for j in range(6):
            jv[k, j] = 0.0
    for i in range(N_STATE):
        ft[i] = 0.0
    for n in range(10):   # ∂p_node/∂t
        dpt[n] = 0.0
    for n in range(4):
        dpt[n] = dE[n] * (y[n] - prm[P_V0 + n])
    dynamic = prm[P_DYNAMIC] > 0.5
    for k in range(4):
        a = VALVE_FROM[k]
        b = VALVE_TO[k]
        _q, gq, qth, _acc, dwdp, dw_dth, dw_dom = valve_terms(y, pr, prm, k)
        if dynamic:
            ea = E[a] if a < 4 else 1.0
            eb = E[b] if b < 4 else 1.0
            jv[k, JV_A_TH] = -sc[a] * qth
            jv[k, JV_B_TH] = sc[b] * qth
            jv[k, JV_W_TH] = dw_dth
            jv[k, JV_W_W] = dw_dom
            jv[k, JV_W_A] = dwdp * ea
            jv[k, JV_W_B] = -dwdp * eb
            ft[I_OMEGA + k] = dwdp * (dpt[a] - dpt[b])
        _add_flow_derivative(Jc, sc, E, a, b, gq)
        ddp = dpt[a] - dpt[b]
        ft[a] -= sc[a] * gq * ddp
        ft[b] += sc[b] * gq * ddp
    for n in range(2):
        if n == 0:
            a, b, g = 6, 2, 1.0 / prm[P_R_SVN]
        else:
            a, b, g = 9, 0, 1.0 / prm[P_R_PVN]
        _add_flow_derivative(Jc, sc, E, a, b, g)
        ddp = dpt[a] - dpt[b]
        ft[a] -= sc[a] * g * ddp
        ft[b] += sc[b] * g * ddp
    for j in range(4):
        s = I_QSAS + j
        a = IND_FROM[j]
        b = IND_TO[j]
        R, L = _inductor_rl(prm, j)
        ia = RING_POS[a]
        ib = RING_POS[b]
        js = RING_POS[s]
        Jc[ia, js] -= sc[a]
        Jc[ib, js] += sc[b]
        Jc[js, ia] += 1.0 / L
        Jc[js, ib] -= 1.0 / L
        Jc[js, js] = -R / L
        ft[s] = (dpt[a] - dpt[b]) / L


@njit(cache=True, error_model='numpy')
def jacobian(y, E, dE, prm, J, ft):
    """The same Jacobian as a dense 22x22 J = ∂f/∂y, and ft = ∂f/∂t, scattered from
    jacobian_ring (one assembly of the derivatives; the dense form serves the pivoted-LU
    fallback of the integrator and the tests).

    The sqrt valve law's slope is capped near Δp = 0 (valves.DP_REGULARIZATION_MMHG); the
    W-method integrator only needs a stable approximation, not the exact Jacobian.
    """
    Jc = np.empty((N_RING, N_RING))
    jv = np.empty((4, 6))
    jacobian_ring(y, E, dE, prm, Jc, jv, ft)
    for i in range(N_STATE):
        for j in range(N_STATE):
            J[i, j] = 0.0
    for i in range(N_RING):
        for j in range(N_RING):
            J[RING[i], RING[j]] = Jc[i, j]
    dynamic = prm[P_DYNAMIC] > 0.5
    for k in range(4):
        a = VALVE_FROM[k]
        b = VALVE_TO[k]
        th = I_THETA + k
        om = I_OMEGA + k
        J[a, th] = jv[k, JV_A_TH]
        J[b, th] = jv[k, JV_B_TH]
        J[om, th] = jv[k, JV_W_TH]
        J[om, om] = jv[k, JV_W_W]
        J[om, a] = jv[k, JV_W_A]
        J[om, b] = jv[k, JV_W_B]
        if dynamic:
            J[th, om] = 1.0          # dθ/dt = ω
