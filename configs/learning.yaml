# The learning check of the test suite: one small room, one agent, T = 32, 32x32 depth,
# lr 3e-4: 40 updates of 4 slots x 64 steps = 10,240 agent-steps (the issue allows 20k).
env:
  num_agents: 1
  budget: 32
  sensor: {width: 32, height: 32}
  observation: {map_size: 32, ego_extent: 4.0}
scenes:
  train: procedural:3:rooms=1
  eval: procedural:3:rooms=1
policy:
  cnn_channels: [16, 32]
  hidden_size: 64
  gru_size: 32
  transformer_layers: 1
  transformer_heads: 2
ppo:
  lr: 3.0e-4
  rollout_steps: 64
  num_minibatches: 4
  update_epochs: 4
  ent_coef: 0.005
train:
  iterations: 40
  workers: 0
  slots_per_worker: 4
  checkpoint_every: 40
tracking:
  wandb_mode: disabled
