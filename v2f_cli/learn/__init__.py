"""The learner: networks, normalisation, per-objective GAE and the PPO update."""
