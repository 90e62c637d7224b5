# noncoop-then-team.yaml with marginal credit (issue 18): frames fused one agent at a time, so an agent's
# gained pixels are what its own frame added, and each new cell's team bonus goes to the agents whose frame hit
# it. Under shared credit (DESIGN.md) an agent is also paid for what its teammate fused into its view, and half
# of the teammate's new cells: if that is what teaches standing still beside a teammate, this run keeps moving.
# Run: colmar train --config configs/ablations/noncoop-then-team-marginal-credit.yaml --run-dir runs/ablations/noncoop-then-team-marginal-credit
base: noncoop-then-team.yaml
env:
  reward: {credit: marginal}
