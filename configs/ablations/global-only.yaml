# Input ablation "global-only": the policy sees the global top-down team map only; depth and the
# ego-centric crop are zeroed. Everything else as configs/default.yaml.
policy:
  inputs: global
