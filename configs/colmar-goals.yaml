# Issue 16: a hierarchical action. The policy no longer picks a primitive each step: whenever the coordinated
# frontier planner replans (every ~10 steps, or when a goal is reached, vanishes or is blocked) it picks which of
# the planner's top 4 frontier clusters each agent heads for, and the planner drives there (policy.actions:
# frontier-goals, colmar.baselines.hints.FrontierGoals). The planner reads the team map, never ground truth.
# Why: the frontier planner without its coordination rule scores 67.8 vs its coordinated 66.5 on the main table's
# episodes and the per-episode better of the two 69.1, the GT oracle's 69.3: which cluster each agent heads for
# moves an episode by points, and the planner's fixed rule is right only on average. Action 0 is the planner's
# own choice, with a prior of hint_init 3 (87 % at a 4-way decision), so training starts at the frontier
# baseline's level with no imitation stage. Pure PPO, no teacher, marginal credit (each agent's own
# contribution to the team's coverage), the main table's setting N = 2, T = 100.
# Outcome (session 28): a miss. Held out (procedural-eval:8 x 3 seeds) sampled 66.9, argmax 67.3 vs frontier 66.5
# (+0.4 [-2.4, +4.4]) and vs the same goal action space always taking the planner's goal 66.9 (+0.3 [-0.8, +1.6] by
# argmax): PPO learned to take the planner's goal more often (0.89 -> 0.96). docs/results.md, docs/runs/colmar-goals/.
# Run: colmar train --config configs/colmar-goals.yaml --run-dir runs/colmar-goals
# Resumable: `colmar train --resume runs/colmar-goals` continues from the last checkpoint.
env:
  num_agents: 2
  budget: 100
  reward: {credit: marginal}
scenes:
  train: procedural-train:64
  eval: procedural-eval:8
policy:
  actions: frontier-goals
  goal_candidates: 4
  hint_init: 3.0
ppo:
  lr: 3.0e-4
  rollout_steps: 64
  num_minibatches: 4
  update_epochs: 4
train:
  iterations: 300
  seed: 0
  workers: 2
  slots_per_worker: 2
  checkpoint_every: 20
  keep_checkpoints: 2
  mode: sync
tracking:
  wandb_mode: offline
