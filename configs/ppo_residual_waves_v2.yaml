# Residual PPO on the clipped LQR (paper weights: the best LQR variant in waves) in the dynamic two-stage
# tow: TowFishWaves-v2 (default rig), sea state 5, kicks on, V ~ U(0.5, 3) m/s per episode (one agent
# for both goal speeds; the observation carries the scaled speed and the LQR is gain-scheduled on it).
# Exploration and the residual's start as ppo_residual_waves_search.yaml (log_std -3: the agent starts
# on its LQR), a lower learning rate (1e-4: the clipped LQR is already near the MPC on kicks) and
# gamma 0.99 for the slow end. Models selected on 20 episodes over the speed range (seeds 10000...,
# disjoint from suite_v6_waves_v2). Evaluate with:
#   towfish evaluate --suite suite_v6_waves_v2 --scenario ss5 --scenario ss5_kicks --policy <run dir>
env_id: TowFishWaves-v2
algo: ppo
seed: 0
n_timesteps: !!float 4e5
policy: MlpPolicy
n_envs: 4
normalize: true
n_steps: 1024
batch_size: 256
n_epochs: 10
gamma: 0.99
gae_lambda: 0.95
learning_rate: lin_1e-4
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
  variant: clipped
  scale: 0.3
eval_freq: 40000
n_eval_episodes: 20
save_freq: 100000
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
  sea_state: 5
