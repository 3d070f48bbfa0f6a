# HHR patient (resting 100 bpm, permanent AF) through rest -> 4 -> 6 -> 8 METs, with the
# P_pvn-limiting PI controller. Uncontrolled, this patient reaches 160 bpm at 8 METs.
name: exercise_ramp_hhr
description: HHR AF patient, graded exercise to 8 METs, PI controller holding P_pvn under 15 mmHg
seed: 7
real_time_factor: 50
patient:
  rhythm: af
  resting_heart_rate_bpm: 100
controller:
  type: pvn_pi
  parameters:
    pvn_limit_mmhg: 15.0
protocol:
  - {met: 1, duration_s: 30}
  - {met: 4, duration_s: 60, ramp_s: 20}
  - {met: 6, duration_s: 60, ramp_s: 20}
  - {met: 8, duration_s: 90, ramp_s: 20}
  - {met: 1, duration_s: 30, ramp_s: 20}
score:
  pvn_limits_mmhg: [14.5, 15.0]
  skip_s: 5
