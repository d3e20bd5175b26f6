algo: ppo
seed: 0
n_timesteps: 500000
policy: MlpPolicy
n_envs: 4
normalize:
  norm_obs: true
  norm_reward: true
  clip_obs: 10.0
  clip_reward: 10.0
policy_kwargs:
  net_arch:
  - 64
  - 64
  log_std_init: -3.0
  ortho_init: true
residual:
  controller: lqr
  variant: integral-aw
  scale: 0.3
integral_obs:
  pitch_limit: 0.5
  depth_limit: 2.0
pretrain: null
env_id: TowFish-v1
env_kwargs:
  randomize: bias
eval_env_id: null
eval_env_kwargs: null
eval_freq: 25000
n_eval_episodes: 16
eval_seed: 10000
eval_speeds:
- 0.5
- 1.0
- 2.0
- 3.0
save_freq: 50000
device: cpu
torch_threads: 1
learning_rate: lin_3e-5
n_steps: 4096
batch_size: 512
n_epochs: 10
gamma: 0.99
gae_lambda: 0.95
clip_range: 0.2
clip_range_vf: null
normalize_advantage: true
ent_coef: 0.0
vf_coef: 0.5
max_grad_norm: 0.5
use_sde: true
sde_sample_freq: 4
rollout_buffer_kwargs: null
target_kl: null
stats_window_size: 100
env:
  speed:
  - 0.5
  - 3.0
  actuators: both
  initial_pitch_deg: 5.0
  fin_max_deg: 25.0
  fin_rate_deg_s: 60.0
  force_max: 200.0
  kick_rate: 0.1
  kick_std_deg_s: 10.0
  fin_added_mass_factor: 1.0
  tail_pitch_damping: true
  kick_angular_impulse: true
  cable_nose_aft: true
  fin_rate_exact: true
