# Phase and outcome of an episode (latched: transient-local, keep-last 1).

uint8 PHASE_OBSERVING=0  # the attacker is held still while models observe the swarm
uint8 PHASE_RUNNING=1
uint8 PHASE_REACHED=2    # final: the attacker reached the target
uint8 PHASE_CAPTURED=3   # final: a defender caught the attacker
uint8 PHASE_TIMEOUT=4    # final: the time limit passed

std_msgs/Header header
uint8 phase
uint64 tick
float64 elapsed_s        # sim time since tick 0
string outcome           # "" while running, else "reached", "captured" or "timeout"
