# Rate-adaptive pacing after AV-node ablation: a regular paced rhythm whose rate follows
# the SHR exercise rule (70 bpm + 20/40/60 bpm at 4/6/8 METs).
name: paced_shr_rule
description: paced (regular) rhythm, rate-adaptive pacing following the SHR rule
seed: 7
real_time_factor: 50
patient:
  rhythm: paced
  resting_heart_rate_bpm: 100
controller:
  type: shr_rule
  parameters:
    resting_bpm: 70.0
protocol:
  - {met: 1, duration_s: 30}
  - {met: 4, duration_s: 60, ramp_s: 20}
  - {met: 8, duration_s: 90, ramp_s: 20}
score:
  pvn_limits_mmhg: [14.5, 15.0]
  skip_s: 5
