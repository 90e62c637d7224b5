# Reward ablation "− unique coverage": plain g_lcov, gains not divided by the overlap between agents.
# Everything else as base.yaml (the ablations' one schedule).
# Run: colmar train --config configs/ablations/no-unique-coverage.yaml --run-dir runs/ablations/no-unique-coverage
base: base.yaml
env:
  reward: {unique_coverage: false}
