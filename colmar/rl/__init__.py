"""Reinforcement learning: the PPO core (GAE, loss, config, learner), free of networks and environments."""

from colmar.rl.ppo import (
    ActorCritic,
    Learner,
    Observation,
    PPOConfig,
    RolloutBatch,
    compute_gae,
    explained_variance,
    flatten_time_batch,
    index_batch,
    ppo_loss,
    to_device,
    tree_leaves,
    tree_map,
)

__all__ = [
    "ActorCritic",
    "Learner",
    "Observation",
    "PPOConfig",
    "RolloutBatch",
    "compute_gae",
    "explained_variance",
    "flatten_time_batch",
    "index_batch",
    "ppo_loss",
    "to_device",
    "tree_leaves",
    "tree_map",
]
