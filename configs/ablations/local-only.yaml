# Input ablation "local-only": the policy sees its depth image and ego-centric occupancy crop; the global top-
# down team map channels are zeroed. Everything else as base.yaml (the ablations' one schedule).
# Run: colmar train --config configs/ablations/local-only.yaml --run-dir runs/ablations/local-only
base: base.yaml
policy:
  inputs: local
