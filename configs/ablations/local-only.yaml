# Input ablation "local-only": the policy sees its depth image and ego-centric occupancy crop;
# the global top-down team map channels are zeroed. Everything else as configs/default.yaml.
policy:
  inputs: local
