# A residual on the gain-scheduled lowgain LQR that sees the integrals of its pitch and depth errors
# (integral_obs: towfish_agents.common.integral_obs), trained on biased plants: TowFish-v1 with the
# asymmetries (CG offsets, net weight, fin zero offset, C_M0) drawn per episode from BIAS_RANGES
# (randomize: bias), V ~ U(0.5, 3) m/s, 5 deg starts and the suite_v5_bias kicks (0.1/s, N(0, 10 deg/s)).
# The static LQR keeps a steady error under a bias; the integrals are what the LQI uses to remove it, so
# the residual can learn the trim the LQR misses. On the LQR rather than the LQI: the LQI already
# integrates these errors, so a residual on it would see its own base's state; on the LQR the question is
# whether the learned part supplies the integral action. Recipe of ppo_residual_multispeed.yaml, 8e5 steps
# (~22 min at 624 steps/s on the shared CPU). Models are selected on biased plants too (seeds 10000+).
env_id: TowFish-v1
algo: ppo
seed: 0
n_timesteps: !!float 8e5
policy: MlpPolicy
n_envs: 4
normalize: true
n_steps: 1024
batch_size: 256
n_epochs: 10
gamma: 0.99
gae_lambda: 0.95
learning_rate: lin_3e-4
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
  variant: lowgain
  scale: 0.3
integral_obs:
  pitch_limit: 0.5
  depth_limit: 2.0
eval_freq: 25000
n_eval_episodes: 8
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
