# Structural variants of the model, declared before any fit on the 4/6/8-MET columns of Table 2
# (docs/model.md "Calibration on all of Table 2"). `af-hemo calibrate --variants` fits each on
# all four sinus-rhythm columns and by leave-one-MET-column-out cross-validation.
#
# fixed: parameter values that define the structure (on top of the K&S + A2017 1-MET set)
# free:  name: [start, lower bound, upper bound], fitted by least squares on Table 2
# twin_of: a running-mean-RR twin shares its variant's Table 2 fit (constant RR: identical)
common_free:
  stressed_volume_ml: [1059.0, 600.0, 1600.0]   # S2014 initial state (circulating volume) unknown
  E_lv_min: [0.0736, 0.02, 0.12]                # Table 2 ED pairs imply E_lv(ED) < K&S 0.1
  R_par: [0.0248, 0.001, 0.2]                   # sets P_pas - P_pvn (A2017 changed R_pcp)
  T_pwb_1s: [0.91, 0.80, 0.97]                  # P-wave onset: atrial-ventricular coupling
variants:
  A:
    description: k = 0.5 fixed, P-wave with the same sqrt law, exercise volume from the initial state
    fixed: {timing_exponent: 0.5, atrial_timing_exponent: 0.5, atrial_width_exponent: 0.5, exercise_volume_rule: initial_state}
    free: {}
  B:
    description: k fitted, P-wave with the same exponent (k_a = k)
    fixed: {exercise_volume_rule: initial_state}
    free: {timing_exponent: [0.5, 0.0, 1.0]}
    tie: {atrial_timing_exponent: timing_exponent, atrial_width_exponent: timing_exponent}
  C:
    description: k fitted, P-wave lead and width fixed in seconds (k_a = 0)
    fixed: {atrial_timing_exponent: 0.0, atrial_width_exponent: 0.0, exercise_volume_rule: initial_state}
    free: {timing_exponent: [0.5, 0.0, 1.0]}
  D:
    description: k fitted, k_a fitted
    fixed: {exercise_volume_rule: initial_state}
    free: {timing_exponent: [0.5, 0.0, 1.0], atrial_timing_exponent: [0.25, 0.0, 1.0]}
    tie: {atrial_width_exponent: atrial_timing_exponent}
  E:
    description: k fitted, k_a = 0, no exercise volume change
    fixed: {atrial_timing_exponent: 0.0, atrial_width_exponent: 0.0, exercise_volume_rule: none}
    free: {timing_exponent: [0.5, 0.0, 1.0]}
  F:
    description: k fitted, k_a = 0, exercise volume change with one fitted slope per MET
    fixed: {atrial_timing_exponent: 0.0, atrial_width_exponent: 0.0, exercise_volume_rule: slope}
    free: {timing_exponent: [0.5, 0.0, 1.0], exercise_volume_ml_per_met: [-5.0, -40.0, 40.0]}
  G:
    description: k = 0.5 fixed, k_a = 0, exercise volume from the initial state
    fixed: {timing_exponent: 0.5, atrial_timing_exponent: 0.0, atrial_width_exponent: 0.0, exercise_volume_rule: initial_state}
    free: {}
  H:
    # declared after A-G had been fitted (their in-sample and CV errors seen, no AF result):
    # the P-wave lead and its width follow separate laws (docs/model.md)
    description: k fitted, P-wave lead ~ RR^k_a (k_a fitted), P-wave width fixed in seconds
    fixed: {atrial_width_exponent: 0.0, exercise_volume_rule: initial_state}
    free: {timing_exponent: [0.5, 0.0, 1.0], atrial_timing_exponent: [0.25, 0.0, 1.0]}
  # I-M: declared after the shipped variant C's Table 2 residuals had been seen (P_lved +7.0 /
  # -6.4 / -11.8 / -12.5 % at 1/4/6/8 METs) and a one-at-a-time screen of the shipped set
  # (no refit) had shown which knobs move P_lved; no AF result seen. Each is C plus one free
  # parameter: of the mitral valve, the ventricular relaxation or the P-wave (docs/model.md).
  I:
    description: C + the mitral flow coefficient CQ_mi fitted
    fixed: {atrial_timing_exponent: 0.0, atrial_width_exponent: 0.0, exercise_volume_rule: initial_state}
    free: {timing_exponent: [0.5, 0.0, 1.0], CQ_mi: [400.0, 150.0, 800.0]}
  J:
    description: C + the mitral friction coefficient K_f_mi fitted (closing speed)
    fixed: {atrial_timing_exponent: 0.0, atrial_width_exponent: 0.0, exercise_volume_rule: initial_state}
    free: {timing_exponent: [0.5, 0.0, 1.0], K_f_mi: [50.0, 5.0, 500.0]}
  K:
    description: C + the mitral pressure-force coefficient K_p_mi fitted (closing speed)
    fixed: {atrial_timing_exponent: 0.0, atrial_width_exponent: 0.0, exercise_volume_rule: initial_state}
    free: {timing_exponent: [0.5, 0.0, 1.0], K_p_mi: [5500.0, 500.0, 50000.0]}
  L:
    description: C + the ventricular relaxation duration T_vrp_1s fitted
    fixed: {atrial_timing_exponent: 0.0, atrial_width_exponent: 0.0, exercise_volume_rule: initial_state}
    free: {timing_exponent: [0.5, 0.0, 1.0], T_vrp_1s: [0.15, 0.08, 0.25]}
  M:
    description: C + the P-wave width T_pww_1s fitted (fixed in seconds, as in C)
    fixed: {atrial_timing_exponent: 0.0, atrial_width_exponent: 0.0, exercise_volume_rule: initial_state}
    free: {timing_exponent: [0.5, 0.0, 1.0], T_pww_1s: [0.09, 0.04, 0.15]}
running_mean_twins:
  fixed: {timing_rr: running_mean, timing_rr_beats: 20.0}
