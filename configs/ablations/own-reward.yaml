# Diagnostic of the cooperation claim (issue 18): trained at N = 2 as the full model, but each agent's reward
# is what the non-cooperative policy trains on alone: its own plain coverage gain (no overlap division), no
# team bonus, the penalties. What is left between this and noncoop is the teammate's presence in training.
# Run (the 400-update pair): colmar train --config configs/ablations/own-reward.yaml
#   --run-dir runs/ablations/own-reward-400 train.iterations=400
base: base.yaml
env:
  reward: {team_bonus: false, unique_coverage: false}
