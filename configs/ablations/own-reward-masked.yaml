# Diagnostic of the cooperation claim (issue 18), after own-reward: trained at N = 2 on noncoop's reward with
# the action mask on in training (no move into the scene or a teammate, so no collision penalty to learn from).
# Against own-reward-400 it says whether learning to keep away from a teammate is what costs coverage.
# Run (the 400-update schedule): colmar train --config configs/ablations/own-reward-masked.yaml
#   --run-dir runs/ablations/own-reward-masked-400 train.iterations=400
base: own-reward.yaml
env:
  action_mask: true
policy:
  action_masking: true
