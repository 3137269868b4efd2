# HAS output (paper section 3.1): the ellipse observed at source_tick and its forecast.
# Forecast entry i is the ellipse predicted for tick source_tick + i + 1.
# theta is the anticlockwise angle in radians between the major axis (semi-axis a) and the x axis.

std_msgs/Header header
uint64 source_tick

float64 observed_xc
float64 observed_yc
float64 observed_a
float64 observed_b
float64 observed_theta

float64[] xc
float64[] yc
float64[] a
float64[] b
float64[] theta
