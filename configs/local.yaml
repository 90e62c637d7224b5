# Local mode: Ray on this machine, 2 rollout workers, the learner in the trainer process.
# Demo-sized: a few minutes on 2 CPU cores. Raise train.iterations (or use
# configs/default.yaml) for real training.
env:
  num_agents: 2
  budget: 64
  sensor: {width: 48, height: 48}
  observation: {map_size: 48}
scenes:
  train: procedural-train:16
  eval: procedural-eval:2
ppo:
  lr: 3.0e-4
  rollout_steps: 32
  num_minibatches: 4
train:
  iterations: 8
  workers: 2
  slots_per_worker: 4    # one policy forward serves 4 scenes: +28 % end to end over 1 (colmar bench train, docs/results.md)
  checkpoint_every: 4
  eval_every: 8          # one evaluation job, of the final weights
evaluation:
  baselines: random,greedy,frontier,colmar   # colmar: the shipped policy, run with its own trained inputs
  seeds: 2
  reconstruct: checkpoints
  workers: 2             # the job starts when training ends, so the rollout CPUs are free
tracking:
  wandb_mode: auto
