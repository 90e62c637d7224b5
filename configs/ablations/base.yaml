# The ablations' one schedule (issue 18): the shipped recipe (configs/colmar.yaml: N = 2, T = 100, the
# procedural training split, its PPO settings) without the planner hint, i.e. pure PPO acting from its
# own observations, cut to 60 updates for every variant. Why no hint: with it the argmax policy is the
# planner (the non-cooperative twin equalled frontier on all 24 held-out episodes), so no factor could
# show. Why 60: the hint-free twin's training reward plateaued by update 40 of 400 (docs/runs/colmar-nohint).
# This file is the full model; each sibling changes one factor.
# Run: colmar train --config configs/ablations/base.yaml --run-dir runs/ablations/full
base: ../colmar.yaml
policy:
  hint: none
train:
  iterations: 60
  checkpoint_every: 10
