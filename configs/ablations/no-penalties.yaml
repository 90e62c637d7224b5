# Reward ablation "− all penalties": no stagnation, collision or crowding penalty. Everything else as
# base.yaml (the ablations' one schedule).
# Run: colmar train --config configs/ablations/no-penalties.yaml --run-dir runs/ablations/no-penalties
base: base.yaml
env:
  reward: {penalties: false}
