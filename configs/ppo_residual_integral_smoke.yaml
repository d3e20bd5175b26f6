# CI smoke test of the integral observation (integral_obs) with a residual on the LQR, on biased plants
# drawn per episode (TowFish-v1, randomize: bias). A few hundred PPO steps: not a useful agent.
env_id: TowFish-v1
algo: ppo
seed: 0
n_timesteps: 256
policy: MlpPolicy
n_envs: 2
normalize: true
n_steps: 128
batch_size: 64
n_epochs: 1
gamma: 0.98
learning_rate: lin_1e-3
use_sde: true
sde_sample_freq: 4
policy_kwargs:
  net_arch: [16, 16]
  log_std_init: -1.0
  ortho_init: true
residual:
  scale: 0.3
integral_obs:
  pitch_limit: 0.5
  depth_limit: 2.0
eval_freq: 256
n_eval_episodes: 1
save_freq: 256
env:
  speed: 1.0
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
