# Defenders the attacker senses with identities kept (ARCHITECTURE.md section 11), beside the PoseArray of
# /attacker/detections: a robot's tracker, or the simulator's sensing model with identities on.
# Units are metres and metres per second in header.frame_id (the game's pixels times metres_per_px).
# Arrays are flat and of equal length (one entry per defender seen), except that the velocities may be
# empty (not measured) and the covariances may be empty (not known).

std_msgs/Header header   # stamp: ROS time of the measurement; frame_id: the world frame
uint64[] ids             # the sensor's identity of each defender, stable over frames

float64[] x
float64[] y
float64[] vx             # empty, or one per id
float64[] vy
float64[] position_variance   # per axis, m^2; empty, or one per id
