# noncoop-then-team.yaml on the reward noncoop-400 trained on alone (issue 18): its own plain coverage gain
# and the penalties, no overlap division, no team bonus (as own-reward.yaml). Beside noncoop-then-team, it
# tells whether what 200 updates at N = 2 undo comes from the team's reward terms or from the teammate itself.
# Run: colmar train --config configs/ablations/noncoop-then-team-own-reward.yaml --run-dir runs/ablations/noncoop-then-team-own-reward
base: noncoop-then-team.yaml
env:
  reward: {team_bonus: false, unique_coverage: false}
