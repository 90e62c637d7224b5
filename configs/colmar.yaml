# Stage 1 of the shipped policy's recipe (`--method colmar`; stage 2 is configs/colmar-finetune.yaml): N = 2, T = 100 (the evaluation setting), the
# procedural training split, 64x64 depth, on 2 CPU cores. Pure PPO (no teacher) on a policy that also
# sees the coordinated frontier planner's suggested primitive (policy.hint; the planner reads the team
# map, never ground truth) and starts near it (policy.hint_init 3: it follows the planner 69 % of the
# time), so PPO learns where to follow and where to deviate. The earlier recipe, kickstarted by the
# greedy teacher without the hint, is configs/colmar-greedy-teacher.yaml.
# Resumable: `colmar train --resume RUN_DIR` continues from the last checkpoint.
env:
  num_agents: 2
  budget: 100
scenes:
  train: procedural-train:64
  eval: procedural-eval:8
policy:
  hint: frontier
  hint_init: 3.0
ppo:
  lr: 3.0e-4
  rollout_steps: 64
  num_minibatches: 4
  update_epochs: 2
train:
  iterations: 400
  workers: 2
  slots_per_worker: 2
  checkpoint_every: 20
  keep_checkpoints: 2
  mode: sync
tracking:
  wandb_mode: offline
