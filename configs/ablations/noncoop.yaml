# Non-cooperative baseline: PPO trained with a single agent; at evaluation each agent of the team runs this
# policy on its own. Everything else as base.yaml (the ablations' one schedule).
# Run: colmar train --config configs/ablations/noncoop.yaml --run-dir runs/ablations/noncoop
base: base.yaml
env:
  num_agents: 1
