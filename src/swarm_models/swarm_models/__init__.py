"""Swarm models: HAS (paper section 3.1) and DSS (section 3.2), and the model node."""
