env:
  num_agents: 2
  budget: 64
  stay_action: false
  agent_radius: 0.15
  translation_step: 0.25
  rotation_step_deg: 15.0
  max_pitch_deg: 45.0
  end_without_frontier: true
  action_mask: false
  scenes_in_memory: 64
  sensor:
    width: 48
    height: 48
    hfov_deg: 90.0
    max_range: 8.0
  map:
    voxel_size: 0.05
    block_resolution: 8
    trunc_voxels: 8.0
    cell_size: 0.1
    visit_cell_size: 0.5
    min_frontier_cluster: 5
  observation:
    map_size: 48
    ego_extent: 6.4
    pose_history: 8
  reward:
    w_ucov: 1.0
    b_new: 0.1
    w_team: 0.5
    team_cell_scale: 100.0
    p_stag: 0.05
    stag_window: 8
    stag_min_displacement: 0.25
    p_col: 0.2
    p_crowd: 0.1
    crowd_radius: 1.0
    unique_coverage: true
    team_bonus: true
    penalties: true
    credit: shared
    gain_stride: 1
scenes:
  train: procedural-train:16
  eval: procedural-eval:2
policy:
  cnn_channels:
  - 32
  - 64
  - 64
  hidden_size: 128
  gru_size: 64
  transformer_layers: 2
  transformer_heads: 4
  inputs: all
  action_masking: false
  hint: none
  hint_init: 3.0
  actions: primitives
  view_gains: false
  goal_candidates: 4
ppo:
  lr: 0.0003
  clip_coef: 0.1
  gamma: 0.99
  gae_lambda: 0.95
  ent_coef: 0.01
  vf_coef: 0.5
  update_epochs: 2
  rollout_steps: 32
  num_minibatches: 4
  max_grad_norm: 0.5
  normalize_advantages: true
  clip_vloss: false
  target_kl: null
  anneal_lr: false
  autocast: none
train:
  iterations: 150
  workers: 2
  slots_per_worker: 4
  seed: 1
  device: auto
  worker_cpus: 1.0
  pin_workers: true
  torch_threads: 1
  learner_threads: 0
  checkpoint_every: 50
  keep_checkpoints: 3
  on_worker_failure: drop
  worker_timeout_s: 600.0
  eval_every: 0
  max_skipped_updates: 3
  preload_scenes: true
  mode: sync
  max_policy_lag: 1
  init_from: null
teacher:
  method: none
  weight: 1.0
  anneal_iterations: 200
  deviation_weight: 0.0
evaluation:
  seeds: 2
  baselines: random,greedy,frontier,colmar
  reconstruct: checkpoints
  splat_iterations: 300
  workers: 2
  service_dir: null
  wait_at_end: true
tracking:
  wandb_mode: disabled
  project: colmar
  entity: null
  run_name: null
  upload_checkpoints: true
