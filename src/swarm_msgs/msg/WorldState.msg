# One consistent snapshot of the infiltration game, published once per simulator tick.
# Units are pixels and ticks (60 ticks per second of sim time); y points down as in the paper's canvas.
# Defender arrays are flat and of equal length (one entry per defender), so a large swarm
# serializes as four contiguous blocks of float64.

std_msgs/Header header   # stamp: sim time of this tick; frame_id: "world"
uint64 tick              # ticks since the episode started

float64[] defender_x
float64[] defender_y
float64[] defender_vx
float64[] defender_vy

float64 attacker_x
float64 attacker_y
float64 attacker_vx
float64 attacker_vy

float64 target_x
float64 target_y
float64 target_radius    # the attacker has reached the target within this distance
float64 capture_radius   # a defender closer than this captures the attacker
