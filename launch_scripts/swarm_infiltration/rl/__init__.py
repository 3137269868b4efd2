"""Reinforcement learning against the swarm (paper 4.2.3): the Gymnasium environment and the baseline agents."""
