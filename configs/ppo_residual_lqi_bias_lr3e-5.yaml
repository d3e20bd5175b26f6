# ppo_residual_lqi_bias.yaml at a 3x lower learning rate (lin_3e-5), evaluated every 25k steps, 5e5 steps:
# with lin_1e-4 the best model was the first evaluation's (50k steps) and later ones drifted worse at 0.5 m/s
# (docs/trim.md), so this run asks whether a slower drift from the LQI keeps the low-speed gain.
env_id: TowFish-v1
algo: ppo
seed: 0
n_timesteps: !!float 5e5
policy: MlpPolicy
n_envs: 4
normalize: true
n_steps: 4096
batch_size: 512
n_epochs: 10
gamma: 0.99
gae_lambda: 0.95
learning_rate: lin_3e-5
clip_range: 0.2
ent_coef: 0.0
use_sde: true
sde_sample_freq: 4
policy_kwargs:
  net_arch: [64, 64]
  log_std_init: -3.0
  ortho_init: true
residual:
  controller: lqr
  variant: integral-aw
  scale: 0.3
integral_obs:
  pitch_limit: 0.5
  depth_limit: 2.0
eval_freq: 25000
n_eval_episodes: 16
eval_speeds: [0.5, 1.0, 2.0, 3.0]
save_freq: 50000
torch_threads: 1
env:
  speed: [0.5, 3.0]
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
env_kwargs:
  randomize: bias
