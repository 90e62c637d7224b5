# Issue 16 (session 34): stage 2 at N = 2, T = 50 (where the GT oracle leads the frontier planner by 7.5 points)
# with each primitive's map-only view gain as an extra input (policy.view_gains: the unknown cells its view's ray
# fan passes, greedy's count). The GT oracle's per-step choice is the primitive of most such cells on 64 % of
# held-out states; the planner hint's, 30 %; a network fitted to the oracle from the policy's own inputs, 32 %
# (docs/runs/colmar-t50-kickstart/map_features.py, imitability.py). The gains' scorer starts at zero, so the run
# starts as stage 1 (train.init_from) and PPO learns how much a view's gain should weigh against the hint.
# Pure PPO; its twin without the input is session 31's
#   colmar train --config configs/colmar-marginal.yaml --run-dir runs/colmar-t50 env.budget=50
# Run: colmar train --config configs/colmar-t50-gains.yaml --run-dir runs/colmar-t50-gains
# Resumable: `colmar train --resume runs/colmar-t50-gains` continues from the last checkpoint.
base: colmar-marginal.yaml
env:
  budget: 50
policy:
  view_gains: true
