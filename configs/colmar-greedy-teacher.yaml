# The first shipped policy's recipe (before the planner hint): N = 2, T = 100 (the evaluation setting), the
# procedural training split, 64x64 depth, on 2 CPU cores. Kickstarted by the greedy teacher
# (map information gain, no ground truth), its weight annealed from 2 to 0 over 400 of the 500
# iterations, then pure PPO.
# Resumable: `colmar train --resume RUN_DIR` continues from the last checkpoint.
env:
  num_agents: 2
  budget: 100
scenes:
  train: procedural-train:64
  eval: procedural-eval:8
ppo:
  lr: 3.0e-4
  rollout_steps: 64
  num_minibatches: 4
  update_epochs: 2
train:
  iterations: 500
  workers: 2
  slots_per_worker: 2
  checkpoint_every: 20
  keep_checkpoints: 2
  mode: sync
teacher:
  method: greedy
  weight: 2.0
  anneal_iterations: 400
tracking:
  wandb_mode: offline
