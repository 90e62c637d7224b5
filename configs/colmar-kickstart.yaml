# A tried and stopped stage 3 (session 11; docs/results.md, docs/runs/colmar-kickstart-stopped/): after 23
# updates the policy gave the oracle's action only 0.16-0.20 probability, its entropy rose from 0.7 to 1.6
# and its training episodes' reward fell from 61 to 46, so the run was stopped. Kept to re-run and vary.
# What it does: stage 2 (configs/colmar-finetune.yaml, pure PPO with the frontier planner's
# hint) continued with kickstarting (Schmitt et al. 2018) by the GT-aware oracle: the rollout workers run
# the oracle read-only on the same env state and the learner adds weight * CE(pi(.|o), a_oracle) to the
# PPO loss. The policy still acts from its own observations; only the training loss reads ground truth.
# The env's action mask (moves whose swept path would hit the scene, the same check the greedy and frontier
# baselines make before they move) is applied to the logits.
# Run: colmar train --config configs/colmar-kickstart.yaml --run-dir runs/colmar-kickstart
# Resumable: `colmar train --resume runs/colmar-kickstart` continues from the last checkpoint.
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
teacher:
  method: oracle
  weight: 0.5
  anneal_iterations: 300  # falls to 0.25 by the last of the 150 updates: the oracle's signal stays on
ppo:
  lr: 1.0e-3
  rollout_steps: 64
  num_minibatches: 4
  update_epochs: 4
  ent_coef: 0.003
  target_kl: 0.03
train:
  iterations: 150
  seed: 2  # stages 1 and 2 used seeds 0 and 1: new episode seeds
  workers: 2
  slots_per_worker: 2
  checkpoint_every: 10
  keep_checkpoints: 2
  mode: sync
  init_from: docs/runs/colmar-finetune/policy.pt  # stage 2 as shipped in session 10
tracking:
  wandb_mode: offline
