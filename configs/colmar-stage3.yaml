# Stage 3 of the shipped policy: stage 2 (configs/colmar-finetune.yaml: pure PPO over the frontier planner's
# hint, no teacher) continued with the same PPO settings, now with the env's action mask on the logits:
# moves whose swept path would hit the scene are never sampled (the check greedy and frontier make before
# they move; without training it lifted stage 2 from 59.9 to 61.0 % on the validation scenes).
# Run: colmar train --config configs/colmar-stage3.yaml --run-dir runs/colmar-stage3
# Resumable: `colmar train --resume runs/colmar-stage3` continues from the last checkpoint.
env:
  num_agents: 2
  budget: 100
  action_mask: true
scenes:
  train: procedural-train:64
  eval: procedural-eval:8
policy:
  hint: frontier
  hint_init: 3.0
  action_masking: true
ppo:
  lr: 1.0e-3
  rollout_steps: 64
  num_minibatches: 4
  update_epochs: 4
  ent_coef: 0.003
  target_kl: 0.03
train:
  iterations: 150
  seed: 3  # stages 1 and 2 used seeds 0 and 1 (and the stopped oracle run 2): new episode seeds
  workers: 2
  slots_per_worker: 2
  checkpoint_every: 10
  keep_checkpoints: 2
  mode: sync
  init_from: docs/runs/colmar-finetune/policy.pt  # stage 2 as shipped in session 10
tracking:
  wandb_mode: offline
