# Rate control to a fixed 90 bpm, whatever the exercise: the HHR patient's rate is pinned.
name: fixed_rate_90
description: HHR AF patient, graded exercise to 8 METs, rate held at 90 bpm
seed: 7
real_time_factor: 50
patient:
  rhythm: af
  resting_heart_rate_bpm: 100
controller:
  type: fixed_rate
  parameters:
    target_bpm: 90.0
protocol:
  - {met: 1, duration_s: 30}
  - {met: 4, duration_s: 60, ramp_s: 20}
  - {met: 6, duration_s: 60, ramp_s: 20}
  - {met: 8, duration_s: 90, ramp_s: 20}
score:
  pvn_limits_mmhg: [14.5, 15.0]
  skip_s: 5
