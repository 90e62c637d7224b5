# The budget-matched twin of noncoop-then-team.yaml (issue 18): noncoop-400's weights trained on for the same
# 200 updates, still alone (N = 1), everything else as noncoop.yaml. Read beside noncoop-then-team: what those
# 200 updates give at N = 1 against what they give beside a teammate.
# Run: colmar train --config configs/ablations/noncoop-longer.yaml --run-dir runs/ablations/noncoop-longer
base: noncoop.yaml
train:
  iterations: 200
  checkpoint_every: 20
  keep_checkpoints: 10
  init_from: docs/runs/ablations/noncoop-400/policy.pt
