algo: ppo
seed: 0
n_timesteps: 4096
policy: MlpPolicy
n_envs: 4
normalize:
  norm_obs: true
  norm_reward: true
  clip_obs: 10.0
  clip_reward: 10.0
policy_kwargs:
  net_arch:
  - 128
  - 128
  log_std_init: -3.0
  ortho_init: false
residual:
  controller: lqr
  variant: clipped
  scale: 0.6
pretrain:
  expert: mpc
  variant: null
  method: dagger
  demo_episodes: 16
  dagger_iterations: 4
  dagger_episodes: 8
  beta: 0.0
  beta_decay: 0.5
  episode_steps: 300
  epochs: 50
  batch_size: 256
  learning_rate: 0.001
  loss: mse
  seed_start: 5000
  workers: 2
  scheduler: null
  cache_dir: runs/ppo_residual_dagger_mpc/expert_cache
  labels_from:
  - runs/labels_hs2.npz
  dagger_speed:
  - 1.0
  - 3.0
  dagger_seed_start: 6000
  dagger_initial:
    depth_m: 1.0
    pitch_deg: 20.0
  speed_weight: 1.0
  smooth_weight: 1.0
env_id: TowFish-v0
env_kwargs: {}
eval_env_id: null
eval_env_kwargs: null
eval_freq: 50000
n_eval_episodes: 20
eval_seed: 10000
save_freq: 100000
device: cpu
torch_threads: 1
learning_rate: 1.0e-05
n_steps: 1024
batch_size: 256
n_epochs: 5
gamma: 0.99
gae_lambda: 0.95
clip_range: 0.1
clip_range_vf: null
normalize_advantage: true
ent_coef: 0.0
vf_coef: 0.5
max_grad_norm: 0.5
use_sde: false
sde_sample_freq: -1
rollout_buffer_kwargs: null
target_kl: null
stats_window_size: 100
env:
  speed:
  - 0.5
  - 3.0
  actuators: both
  initial_pitch_deg: 15.0
  fin_max_deg: 25.0
  fin_rate_deg_s: 60.0
  force_max: 200.0
  kick_rate: 0.1
  kick_std_deg_s: 10.0
