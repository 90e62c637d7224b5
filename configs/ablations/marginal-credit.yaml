# The full model with marginal credit (issue 18): frames fused one agent at a time, so an agent is paid for
# the pixels its own frame added and for the team-bonus cells its frame hit, never for its teammate's work.
# The 60-update run is docs/runs/ablations/marginal-credit; the 400-update one adds --iterations 400.
# Run: colmar train --config configs/ablations/marginal-credit.yaml --iterations 400 --run-dir runs/ablations/marginal-credit-400
base: base.yaml
env:
  reward: {credit: marginal}
