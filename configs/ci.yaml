# CI-sized: one small room, tiny sensor and maps, a few short iterations. Seconds per iteration.
env:
  num_agents: 2
  budget: 16
  sensor: {width: 32, height: 32}
  observation: {map_size: 32, ego_extent: 4.0}
scenes:
  train: procedural:3:rooms=1,procedural:4:rooms=1
  eval: procedural:1000000:rooms=1
policy:
  cnn_channels: [16, 32]
  hidden_size: 64
  gru_size: 32
  transformer_layers: 1
  transformer_heads: 2
ppo:
  rollout_steps: 16
  num_minibatches: 2
train:
  iterations: 4
  workers: 0
  slots_per_worker: 1
  checkpoint_every: 2
  keep_checkpoints: 2
tracking:
  wandb_mode: offline
