"""Experiments (paper 4.2): sweeps and campaign specs, their statistics and figures, and offline episodes."""
