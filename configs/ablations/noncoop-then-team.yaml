# Diagnostic for the cooperation gap (issue 18): the non-cooperative policy trained at N = 1 for 400 updates
# (docs/runs/ablations/noncoop-400, 48.8 % at N = 2 held out) trained on beside a teammate, N = 2, with the
# full reward, everything else as base.yaml. If training at N = 2 undoes what N = 1 learned, its coverage
# falls toward the full model's 39.4 %: the shared map's non-stationary return is what hurts, not the start.
# Run: colmar train --config configs/ablations/noncoop-then-team.yaml --run-dir runs/ablations/noncoop-then-team
base: base.yaml
train:
  iterations: 200
  checkpoint_every: 20
  keep_checkpoints: 10
  init_from: docs/runs/ablations/noncoop-400/policy.pt
