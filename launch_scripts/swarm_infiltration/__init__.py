"""Episode launcher, MCAP recorder, replay and run report of the swarm infiltration graph."""
