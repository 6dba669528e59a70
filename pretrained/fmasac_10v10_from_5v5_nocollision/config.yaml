algo: fmasac
scenario: 10v10
seed: 3
env_overrides:
  safe_distance: 1
env:
  n_uavs: 10
  n_targets: 10
  map_size: 10000.0
  obs_range: 200.0
  comm_range: 800.0
  safe_distance: 1.0
  uav_speed: 60.0
  max_turn_rate: 0.5235987755982988
  target_speed: 40.0
  target_motion: random_turn
  target_max_turn_rate: 0.2617993877991494
  n_actions: 5
  dt: 1.0
  episode_limit: 100
  success_steps: 70
  ser_distance: 500.0
  ser_anneal_episodes: 1000
  boundary_scale: 1000.0
  spawn_fraction: 0.25
  failure_step: -1
  failed_uavs: 1
  message_loss: 0.0
algo_config:
  gamma: 0.99
  actor_lr: 0.001
  critic_lr: 0.0005
  hidden_dim: 64
  grad_clip: 10.0
  separate_actors: false
  reward_scale: 1.0
  obs_frame: body
  target_memory: true
  credit: individual
  encoder: sets
  state_encoder: flat
  per_step_gru: false
  alpha_lr: 0.0003
  initial_alpha: 0.2
  learn_alpha: true
  target_entropy: -1.0
  target_entropy_fraction: 0.3
  target_update_interval: 200
  td_lambda: 0.6
  mixer_hidden_dim: 64
train:
  total_steps: 300000
  num_envs: 8
  batch_size: 10
  buffer_size: 5000
  updates_per_episode: 1.0
  reward_safe_distance: null
  use_ser: false
  relabel_ser: true
  eval_interval: 25000
  eval_episodes: 32
  checkpoint_interval: 50000
  keep_checkpoints: 2
  save_buffer: true
  threads: 1
provenance:
  swarmtrack: 0.1.0
  commit: ac98565ab4005fd21898c7c02f1ae2ab1bfc9be8
  python: 3.11.7
  numpy: 2.4.6
  machine:
    platform: Linux-6.18.44-fc-v5701-x86_64-with-glibc2.36
    cpu: AMD EPYC
    cores: 2
init_from:
  run: runs/sizes/fmasac_5v5_nocollision_seed3
  checkpoint: step_001005600
  env_steps: 1005600
  sha256: 1b39f3e1c365d69a7785c1a06c34d474940ac674c178fb3908d4b196be295134
  copied:
  - actor
  - critic
  - target_actor
  - target_critic
  - temperature
