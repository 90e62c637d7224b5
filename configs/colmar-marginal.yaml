# The shipped policy's recipe (configs/colmar.yaml: N = 2, T = 100, the frontier planner's hint, pure PPO,
# lr 3e-4, 2 epochs) continued from its 400-update policy with marginal credit (issue 16): frames fused one
# agent at a time, so an agent is paid for what its own frame added and for the new cells its own frame hit,
# not for its teammate's. Under DESIGN.md's shared credit the residual learned no deviation from the planner
# that pays; with its own credit an agent's good deviations are the ones its return sees.
# Outcome (session 23): it did not teach such deviations; by argmax it is still the planner on 17 of 24
# held-out episodes (66.7 vs frontier 66.5, a tie). It is the shipped policy's stage 2; docs/results.md.
# Run: colmar train --config configs/colmar-marginal.yaml --run-dir runs/colmar-marginal
# Resumable: `colmar train --resume runs/colmar-marginal` continues from the last checkpoint.
base: colmar.yaml
env:
  reward: {credit: marginal}
train:
  iterations: 200
  seed: 1  # stage 1 used seed 0: new episode seeds, not a replay of its first episodes
  checkpoint_every: 20
  keep_checkpoints: 10
  init_from: docs/runs/colmar/policy.pt  # stage 1 (configs/colmar.yaml) as shipped
