# The hemodynamic variables of one completed heart beat (Anselmino et al. 2017 definitions).
# header.stamp: simulation time at the END of the beat (epoch + t_sim).
# End-diastole = mitral valve closure; end-systole = aortic valve closure.
std_msgs/Header header

uint32 beat_index
float64 t_start_s               # simulation time of the beat's ventricular onset [s]
float64 rr_s                    # duration of this beat [s]
float64 heart_rate_bpm          # 60 / rr_s [bpm]
float64 mean_heart_rate_bpm     # mean ventricular rate targeted during this beat [bpm]
float64 met                     # exercise level [MET]
float64 resting_heart_rate_bpm  # resting (1 MET) mean heart rate of the patient [bpm]
string rhythm                   # "sinus", "af" or "paced"

float64 p_laed      # left atrial pressure at end-diastole [mmHg]
float64 p_lved      # left ventricular pressure at end-diastole [mmHg]
float64 v_laed      # left atrial volume at end-diastole [ml]
float64 v_lved      # left ventricular volume at end-diastole [ml]
float64 v_lves      # left ventricular volume at end-systole [ml]
float64 p_sas_mean  # mean systemic aortic-sinus pressure over the beat [mmHg]
float64 p_sas_syst  # maximum of p_sas in the beat [mmHg]
float64 p_sas_dias  # minimum of p_sas in the beat [mmHg]
float64 p_pas_mean  # mean pulmonary artery-sinus pressure over the beat [mmHg]
float64 p_pas_syst  # maximum of p_pas in the beat [mmHg]
float64 p_pas_dias  # minimum of p_pas in the beat [mmHg]
float64 p_pvn_mean  # mean pulmonary venous pressure over the beat [mmHg]
float64 sv          # stroke volume v_lved - v_lves [ml]
float64 ef          # ejection fraction 100 sv / v_lved [%]
float64 co          # cardiac output sv * heart_rate_bpm [l/min]
float64 tti_min     # tension-time index per minute: integral of p_lv over the beat * HR [mmHg s/min]
float64 sw_min      # stroke work per minute: PV-loop area * HR [J/min]

# Within-beat standard deviation of the continuous pressure signals [mmHg], so that the
# signal SD over a whole run can be rebuilt from beats alone.
float64 p_sas_sd
float64 p_pas_sd
float64 p_pvn_sd
