# Stage 2 of the shipped policy: configs/colmar.yaml's recipe (N = 2, T = 100, the frontier planner's hint,
# pure PPO, no teacher) continued from its 400-update policy, with larger policy steps. The first stage
# moved the policy by an approx-KL of ~0.0005 per update (lr 3e-4, 2 epochs), far below PPO's usual
# 0.01: its sampled actions stayed near the planner's plus noise. Here: lr 1e-3, 4 epochs, target_kl as a
# brake, and a smaller entropy bonus so the sampled policy can sharpen where it is sure.
# Run: colmar train --config configs/colmar-finetune.yaml --run-dir runs/colmar-finetune
# Resumable: `colmar train --resume runs/colmar-finetune` continues from the last checkpoint.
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
  lr: 1.0e-3
  rollout_steps: 64
  num_minibatches: 4
  update_epochs: 4
  ent_coef: 0.003
  target_kl: 0.03
train:
  iterations: 240
  seed: 1  # stage 1 used seed 0: new episode seeds, not a replay of its first episodes
  workers: 2
  slots_per_worker: 2
  checkpoint_every: 20
  keep_checkpoints: 2
  mode: sync
  init_from: docs/runs/colmar/policy.pt  # stage 1 (configs/colmar.yaml) as it shipped before this run
tracking:
  wandb_mode: offline
