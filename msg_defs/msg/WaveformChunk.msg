# A batch of consecutive samples of the circulation at a fixed rate.
# header.stamp: simulation time of the FIRST sample in the chunk (epoch + t_sim);
# sample i is at header.stamp + i / sample_rate_hz.
std_msgs/Header header

float64 sample_rate_hz       # [Hz]
uint64 first_sample_index    # index of the first sample on the sample_rate_hz grid since start

# Pressures [mmHg]
float64[] p_la
float64[] p_lv
float64[] p_ra
float64[] p_rv
float64[] p_sas
float64[] p_sat
float64[] p_svn
float64[] p_pas
float64[] p_pat
float64[] p_pvn
# Volumes [ml]
float64[] v_la
float64[] v_lv
float64[] v_ra
float64[] v_rv
# Valve flows [ml/s], positive forward
float64[] q_mi
float64[] q_ao
float64[] q_ti
float64[] q_po
# Valve opening angles [deg]
float64[] theta_mi
float64[] theta_ao
float64[] theta_ti
float64[] theta_po
