algo: mappo
scenario: 3v3
seed: 4
env_overrides: {}
env:
  n_uavs: 3
  n_targets: 3
  map_size: 2000.0
  obs_range: 200.0
  comm_range: 800.0
  safe_distance: 400.0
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
  actor_lr: 0.0005
  critic_lr: 0.0005
  hidden_dim: 64
  grad_clip: 10.0
  separate_actors: false
  reward_scale: 1.0
  obs_frame: body
  target_memory: true
  credit: individual
  encoder: sets
  per_step_gru: false
  gae_lambda: 0.95
  ppo_epochs: 15
  clip: 0.2
  entropy_coef: 0.01
  huber_delta: 10.0
  value_norm_beta: 0.99999
train:
  total_steps: 1005000
  num_envs: 64
  use_ser: true
  eval_interval: 25000
  eval_episodes: 32
  checkpoint_interval: 100000
  keep_checkpoints: 12
  save_buffer: false
  threads: 1
provenance:
  swarmtrack: 0.1.0
  commit: 4b575ad9c5a9335b9a25bf7cfc2109ab2e09d34c
  python: 3.11.7
  numpy: 2.4.6
  machine:
    platform: Linux-6.18.44-fc-v1782-x86_64-with-glibc2.36
    cpu: Intel(R) Xeon(R) Processor
    cores: 2
