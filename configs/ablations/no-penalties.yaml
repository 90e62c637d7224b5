# Reward ablation "− all penalties": no stagnation, collision or crowding penalty.
# Everything else as configs/default.yaml.
env:
  reward: {penalties: false}
