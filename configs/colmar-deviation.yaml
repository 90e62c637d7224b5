# The shipped policy (configs/colmar-marginal.yaml: stage 1 + 200 updates of marginal credit) trained on for 200
# updates with a privileged reward for leaving the planner's hint (issue 16): each agent-step whose primitive is not
# the hint's is paid, on top of its reward, the GT coverage points the view after its primitive would newly see
# minus those the hint's primitive's view would (teacher.deviation_weight; one render per deviation, training only,
# never an input). The shipped residual learned no deviation that pays, because a deviation's worth is buried in
# the return's noise; this states it at the step. The GT oracle, greedy on that same one-step gain, beats frontier
# (69.3 vs 66.5 in the main table).
# Outcome (session 27): a miss. By argmax, masked, held out 66.0 vs frontier 66.5 (paired -0.5 [-1.6, +0.7]) and
# the shipped policy 66.7 (-0.7 [-1.6, -0.1]); the policy's deviations stayed worse than the hint's step (-0.13
# GT points each on average, -0.15 at the start) and the follow rate went 0.815 -> 0.824. Not shipped; docs/results.md.
# Run: colmar train --config configs/colmar-deviation.yaml --run-dir runs/colmar-deviation
# Resumable: `colmar train --resume runs/colmar-deviation` continues from the last checkpoint.
base: colmar-marginal.yaml
teacher:
  deviation_weight: 1.0
train:
  iterations: 200
  seed: 2  # stages 1 and 2 used seeds 0 and 1
  init_from: docs/runs/colmar-marginal/policy.pt  # the shipped policy's weights (stage 2)
