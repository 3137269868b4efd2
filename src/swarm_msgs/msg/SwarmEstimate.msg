# DSS output (paper section 3.2): the learned boids parameters and waypoints.

std_msgs/Header header
uint64 source_tick           # tick of the newest observation used

string[] parameter_names     # e.g. "separation_radius"
float64[] parameter_values   # same length as parameter_names

float64[] waypoint_x         # the estimated cyclic waypoint list W~
float64[] waypoint_y
int32 current_waypoint       # index into the waypoint list, -1 while unknown

uint32 iteration             # learning iterations completed
float64 fit_error            # mean per-defender position error of the last iteration, pixels
