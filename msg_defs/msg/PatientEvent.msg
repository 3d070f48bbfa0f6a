# An accepted change to the virtual patient (or a notable incident), for logs and recordings.
# header.stamp: simulation time at which the change was accepted (epoch + t_sim).
std_msgs/Header header

string kind        # met | heart_rate | heart_rate_command | rhythm | seed | reset | parameter | numerical_error | recording
string name        # the parameter, service or topic that caused it
string old_value
string new_value
float64 value      # numeric new value where there is one (NaN otherwise), handy for plots
float64 ramp_s     # ramp duration over which the change is applied [s] (0 = step at next beat)
string message     # human-readable description
