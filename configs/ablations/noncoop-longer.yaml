# The budget-matched twin of noncoop-then-team.yaml (issue 18): noncoop-400's weights trained on for the same
# 200 updates, still alone (N = 1), i.e. noncoop.yaml continued. Read beside noncoop-then-team: what those
# 200 updates give at N = 1 against what they give beside a teammate.
# Run: colmar train --config configs/ablations/noncoop-longer.yaml --run-dir runs/ablations/noncoop-longer
base: noncoop-then-team.yaml
env:
  num_agents: 1
