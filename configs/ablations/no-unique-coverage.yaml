# Reward ablation "− unique coverage": plain g_lcov, gains not divided by the overlap between agents.
# Everything else as configs/default.yaml (the paper's setting).
env:
  reward: {unique_coverage: false}
