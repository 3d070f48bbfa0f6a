# Anselmino et al. 2017 (PLoS ONE 12:e0169967), Table 1: the eight parameters that change with
# exercise. Everything else keeps its resting value. Units as in parameters.py.
met: [1, 4, 6, 8]
parameters:
  E_lv_max: [2.5, 6.0, 8.0, 10.0]          # mmHg/ml
  E_rv_max: [1.15, 2.3, 3.0, 3.5]          # mmHg/ml
  C_sas: [0.064, 0.0576, 0.0512, 0.0448]   # ml/mmHg
  C_sat: [1.28, 1.152, 1.024, 0.896]       # ml/mmHg
  R_sar: [0.44, 0.2948, 0.2332, 0.1936]    # mmHg s/ml
  R_scp: [0.4576, 0.3066, 0.2425, 0.2013]  # mmHg s/ml
  C_svn: [20.5, 14.0, 9.5, 5.0]            # ml/mmHg
  R_pcp: [0.0385, 0.0258, 0.0204, 0.0181]  # mmHg s/ml
# heart rate added to the resting rate at each level [bpm]
heart_rate_increase_bpm: [0, 20, 40, 60]
