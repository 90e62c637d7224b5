# Non-cooperative baseline: PPO trained with a single agent; at evaluation each agent of the team
# runs this policy on its own. Everything else as configs/default.yaml (the paper's setting).
env:
  num_agents: 1
