"""Ray runtime for COLMAR: rollout-worker actors, learner, synchronized PPO loop."""
