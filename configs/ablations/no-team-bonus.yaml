# Reward ablation "− team bonus": no b_team term. Everything else as configs/default.yaml.
env:
  reward: {team_bonus: false}
