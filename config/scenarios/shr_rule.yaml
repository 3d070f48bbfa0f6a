# The paper's SHR strategy as a controller: an HHR patient (100 bpm at rest) is driven to
# 70 bpm at rest and 90/110/130 bpm at 4/6/8 METs, instead of 100/120/140/160 bpm.
name: shr_rule
description: HHR AF patient, graded exercise to 8 METs, rate controlled to the SHR rule
seed: 7
real_time_factor: 50
patient:
  rhythm: af
  resting_heart_rate_bpm: 100
controller:
  type: shr_rule
  parameters:
    resting_bpm: 70.0
protocol:
  - {met: 1, duration_s: 30}
  - {met: 4, duration_s: 60, ramp_s: 20}
  - {met: 6, duration_s: 60, ramp_s: 20}
  - {met: 8, duration_s: 90, ramp_s: 20}
score:
  pvn_limits_mmhg: [14.5, 15.0]
  skip_s: 5
