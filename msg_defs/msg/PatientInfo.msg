# Static description of a virtual-patient stream (published latched, TRANSIENT_LOCAL).
std_msgs/Header header

string model_name              # e.g. "Korakianitis-Shi lumped model"
string model_version           # af_hemo_ros version
string rhythm                  # rhythm at start
uint32 seed
float64 real_time_factor
float64 state_rate_hz          # rate of ~/state [Hz]
float64 sample_rate_hz         # rate of the samples in ~/waveforms [Hz]
float64 waveform_chunk_s       # duration of one ~/waveforms chunk [s]
builtin_interfaces/Time epoch  # wall time of t_sim = 0

string[] signal_names          # HemodynamicState / WaveformChunk signal fields
string[] signal_units          # their units (mmHg, ml, ml/s, deg)
string[] parameter_names       # the full model parameter set ...
float64[] parameter_values     # ... and its values
string[] parameter_units
string parameters_yaml         # the same parameter set as YAML
