# One sample of the virtual patient's circulation (Korakianitis & Shi lumped model).
# header.stamp: simulation time of the sample, epoch + t_sim (epoch = wall time when the
# simulation started), never the time the message was sent.
std_msgs/Header header

uint64 sample_index          # index of this sample on the state_rate_hz grid since start
uint32 beat_index            # index of the beat this sample belongs to (0 = first beat)
float64 t_sim_s              # simulation time since start [s]
float64 t_in_beat_s          # time since the current beat's ventricular onset [s]
float64 met                  # exercise level in effect [MET]
float64 heart_rate_bpm       # this beat's instantaneous ventricular rate, 60/RR [bpm]
float64 mean_heart_rate_bpm  # mean ventricular rate targeted now [bpm]
string rhythm                # "sinus", "af" or "paced"

# Chamber pressures [mmHg]
float64 p_la
float64 p_lv
float64 p_ra
float64 p_rv
# Vessel pressures [mmHg]: systemic aortic sinus, artery, vein; pulmonary artery sinus, artery, vein
float64 p_sas
float64 p_sat
float64 p_svn
float64 p_pas
float64 p_pat
float64 p_pvn
# Chamber volumes [ml]
float64 v_la
float64 v_lv
float64 v_ra
float64 v_rv
# Valve flows [ml/s], positive forward: mitral, aortic, tricuspid, pulmonary
float64 q_mi
float64 q_ao
float64 q_ti
float64 q_po
# Vessel flows [ml/s]
float64 q_sas
float64 q_sat
float64 q_svn
float64 q_pas
float64 q_pat
float64 q_pvn
# Valve opening angles [deg] (closed = 5, fully open = 75)
float64 theta_mi
float64 theta_ao
float64 theta_ti
float64 theta_po
