"""Training: experiment configs, the synchronized PPO loop, checkpoints and tracking."""
