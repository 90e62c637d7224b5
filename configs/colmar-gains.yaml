# Issue 16 (session 34): the shipped recipe's stage 2 (configs/colmar-marginal.yaml: N = 2, T = 100, marginal
# credit, 200 updates from stage 1) with each primitive's map-only view gain as an extra input
# (policy.view_gains; why: configs/colmar-t50-gains.yaml). The gains' scorer starts at zero, so the run starts
# as stage 1 and PPO learns how much a view's gain should weigh against the planner's hint. Pure PPO.
# Run: colmar train --config configs/colmar-gains.yaml --run-dir runs/colmar-gains
# Resumable: `colmar train --resume runs/colmar-gains` continues from the last checkpoint.
base: colmar-marginal.yaml
policy:
  view_gains: true
