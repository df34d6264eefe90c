"""rl: PPO (S.5, Table S.3), networks, observation normalisation, checkpoints."""
