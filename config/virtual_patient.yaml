# Parameters of the virtual_patient node (all of them, with their defaults).
#   .venv/bin/virtual_patient --ros-args --params-file config/virtual_patient.yaml
#   ros2 run af_hemo_ros virtual_patient --ros-args --params-file <share>/af_hemo_ros/config/virtual_patient.yaml
# Later `-p name:=value` arguments override values from this file. See docs/node.md.
/**:
  ros__parameters:
    met: 1.0                           # exercise level [MET], 1..8 (step at the next beat)
    resting_heart_rate_bpm: 70.0       # mean ventricular rate at 1 MET [bpm], 30..190
    rhythm: af                         # af | sinus | paced
    seed: 0                            # RR generator seed, 0..4294967295; setting it restarts the RR sequence
    rr_block_beats: 8192               # AF RR generator FFT block [beats], 16..1048576 (study run: warm-up + beats)
    real_time_factor: 1.0              # simulated s per wall s, 0.1..100
    state_rate_hz: 100.0               # ~/state rate [Hz]; sample_rate_hz must be a multiple
    sample_rate_hz: 500.0              # ~/waveforms sample rate [Hz]
    waveform_chunk_s: 0.05             # duration of one ~/waveforms message [s]
    publish_clock: true                # /clock also at real_time_factor 1 (use_sim_time consumers)
    heart_rate_command_timeout_s: 5.0  # sim seconds without ~/heart_rate_command before the exercise rule returns
    record: false                      # record ~/state, ~/beat, ~/events, ~/info from the start
    recording_dir: ./recordings        # where bags go
    max_bag_duration_s: 0.0            # split recordings every S sim seconds (0: one file)
    max_bag_size_mb: 0.0               # ... or every MiB of data (0: one file)
    flush_interval_s: 1.0              # flush + fsync recordings at least this often (wall s), 0.01..60
    console: false                     # one summary line per beat on stdout
    rtol: 0.001                        # integrator relative tolerance, read-only, 1e-8..1e-3 (study: 0.0003)
    parameters_file: ''                # model parameter YAML ('' = shipped calibrated resting set)
