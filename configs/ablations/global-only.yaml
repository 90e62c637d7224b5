# Input ablation "global-only": the policy sees the global top-down team map only; depth and the ego-centric
# crop are zeroed. Everything else as base.yaml (the ablations' one schedule).
# Run: colmar train --config configs/ablations/global-only.yaml --run-dir runs/ablations/global-only
base: base.yaml
policy:
  inputs: global
