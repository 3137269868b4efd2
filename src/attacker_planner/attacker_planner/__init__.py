"""Monte Carlo planner (paper section 3.3, 4.1), naive planner (4.2.2) and the planner node."""
