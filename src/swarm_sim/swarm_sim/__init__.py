"""World model of the infiltration game (paper section 4) and the simulator node."""
