# Reward ablation "− team bonus": no b_team term. Everything else as base.yaml (the ablations' one schedule).
# Run: colmar train --config configs/ablations/no-team-bonus.yaml --run-dir runs/ablations/no-team-bonus
base: base.yaml
env:
  reward: {team_bonus: false}
