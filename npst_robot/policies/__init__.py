"""Learning: MaxEnt Deep IRL, Q-networks, Q-learning, NPST, checkpoints."""
