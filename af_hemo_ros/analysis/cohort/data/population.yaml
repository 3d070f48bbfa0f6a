# The virtual AF population: what `af-hemo cohort make` draws (docs/cohorts.md explains every
# choice). This file is the one home of these numbers; `cohort make --population FILE` takes
# another file with the same keys. Each patient draws every factor independently from its
# distribution, truncated to its range (values outside are redrawn).
#
#   kind: patient  -> a property of the patient itself (resting rate, AF irregularity)
#   kind: scale    -> a factor multiplying the listed resting (1-MET) model parameters; the
#                     exercise adjustment (Table 1 ratios) then applies on top, as for anyone
# distribution: normal (mean, sd) | lognormal (median, sigma = SD of the log) | uniform (range)
version: 1
factors:
  resting_hr_bpm:
    kind: patient
    distribution: normal
    mean: 80.0
    sd: 10.0
    range: [60.0, 100.0]
    unit: bpm
    source: >-
      RACE II (Van Gelder et al., N Engl J Med 2010;362:1363-73): permanent AF under lenient
      (< 110 bpm) or strict (< 80 bpm) rate control; 60-100 bpm spans both strategies'
      achieved resting rates. Mean and SD: assumption.
  af_cv:
    kind: patient
    distribution: normal
    mean: 0.24
    sd: 0.03
    range: [0.18, 0.32]
    unit: '-'
    source: >-
      0.24 is the RR coefficient of variation of the paper's AF model (Hennig et al. 2006 as
      used by Scarsoglio 2014 / Anselmino 2017). The spread across patients: assumption.
  E_lv_max_scale:
    kind: scale
    parameters: [E_lv_max]
    distribution: lognormal
    median: 1.0
    sigma: 0.15
    range: [0.7, 1.4]
    unit: '-'
    source: assumption (docs/cohorts.md)
  E_rv_max_scale:
    kind: scale
    parameters: [E_rv_max]
    distribution: lognormal
    median: 1.0
    sigma: 0.15
    range: [0.7, 1.4]
    unit: '-'
    source: assumption (docs/cohorts.md)
  arterial_compliance_scale:
    kind: scale
    parameters: [C_sas, C_sat]
    distribution: lognormal
    median: 1.0
    sigma: 0.2
    range: [0.6, 1.6]
    unit: '-'
    source: assumption (docs/cohorts.md)
  arterial_resistance_scale:
    kind: scale
    parameters: [R_sar, R_scp]
    distribution: lognormal
    median: 1.0
    sigma: 0.15
    range: [0.7, 1.4]
    unit: '-'
    source: assumption (docs/cohorts.md)
  venous_compliance_scale:
    kind: scale
    parameters: [C_svn]
    distribution: lognormal
    median: 1.0
    sigma: 0.15
    range: [0.7, 1.4]
    unit: '-'
    source: assumption (docs/cohorts.md)
  venous_resistance_scale:
    kind: scale
    parameters: [R_svn]
    distribution: lognormal
    median: 1.0
    sigma: 0.2
    range: [0.6, 1.6]
    unit: '-'
    source: assumption (docs/cohorts.md)
  stressed_volume_scale:
    kind: scale
    parameters: [stressed_volume_ml]
    distribution: normal
    mean: 1.0
    sd: 0.06
    range: [0.85, 1.15]
    unit: '-'
    source: assumption (docs/cohorts.md)
# A drawn patient is kept only if its 1-MET steady state (AF: passive atria, constant RR at its
# resting rate) has these values; otherwise it is drawn again (at most max_draws times).
screen:
  MAP_mmhg: [65.0, 110.0]
  CO_l_min: [3.0, 8.0]
  max_draws: 50
# The paper's protocol per patient: SHR = resting - gap, HHR = resting + gap at rest, each
# + 20/40/60 bpm at 4/6/8 METs (the paper: 70 and 100 bpm, i.e. 85 -/+ 15).
paper_pair_half_gap_bpm: 15.0
