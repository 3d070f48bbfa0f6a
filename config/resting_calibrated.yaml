# Calibrated resting (1 MET) parameter set: K&S values, A2017 Table 1 (1 MET), and the
# parameters fitted by `af-hemo calibrate` (variant J) on Table 2, SR 1/4/6/8 METs.
# This file is what af_hemo_ros.model.default_parameters() loads.
parameters:
  E_lv_max: 2.5
  E_lv_min: 0.07031462989589754
  V0_lv: 5.0
  E_rv_max: 1.15
  E_rv_min: 0.1
  V0_rv: 10.0
  E_la_max: 0.25
  E_la_min: 0.15
  V0_la: 4.0
  E_ra_max: 0.25
  E_ra_min: 0.15
  V0_ra: 4.0
  p0: 1.0
  T_vcp_1s: 0.3
  T_vrp_1s: 0.15
  T_pwb_1s: 0.9018094681513198
  T_pww_1s: 0.09
  timing_exponent: 0.47151809461524297
  atrial_timing_exponent: 0.0
  atrial_width_exponent: 0.0
  timing_rr: beat
  timing_rr_beats: 20.0
  valve_model: dynamic
  CQ_mi: 400.0
  CQ_ao: 350.0
  CQ_ti: 400.0
  CQ_po: 350.0
  K_p: 5500.0
  K_f: 50.0
  K_p_mi: 5500.0
  K_f_mi: 95.57702799564531
  K_b: 2.0
  K_v_mi: 3.5
  K_v_ao: 7.0
  K_v_ti: 3.5
  K_v_po: 3.5
  theta_max_mi_deg: 75.0
  theta_max_ao_deg: 75.0
  theta_max_ti_deg: 75.0
  theta_max_po_deg: 75.0
  theta_min_deg: 5.0
  theta_max_healthy_deg: 75.0
  R_sas: 0.003
  C_sas: 0.064
  L_sas: 6.2e-05
  R_sat: 0.05
  C_sat: 1.28
  L_sat: 0.0017
  R_sar: 0.44
  R_scp: 0.4576
  R_svn: 0.075
  C_svn: 20.5
  R_pas: 0.002
  C_pas: 0.18
  L_pas: 5.2e-05
  R_pat: 0.01
  C_pat: 3.8
  L_pat: 0.0017
  R_par: 0.026652517754387903
  R_pcp: 0.0385
  R_pvn: 0.006
  C_pvn: 20.5
  stressed_volume_ml: 1051.525113258357
  exercise_volume_rule: initial_state
  exercise_volume_ml_per_met: 0.0
provenance:
  variant: J
  description: C + the mitral friction coefficient K_f_mi fitted (closing speed)
  calibrated_on: study.md Table 2, sinus rhythm, 1/4/6/8 METs (64 entries); no AF
    data
  free_parameters:
    stressed_volume_ml: 1051.525113258357
    E_lv_min: 0.07031462989589754
    R_par: 0.026652517754387903
    T_pwb_1s: 0.9018094681513198
    timing_exponent: 0.47151809461524297
    K_f_mi: 95.57702799564531
  in_sample_rms_percent: 1.805
  in_sample_within_5_percent: 64/64
  trend_rest_to_8_met_percent:
    P_sas_syst: 43.18
    P_sas_dias: 21.86
    CO: 163.82
  command: af-hemo calibrate --install
