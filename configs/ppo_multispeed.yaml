# PPO over the whole speed range: V ~ U(0.5, 3) m/s drawn per episode, so one policy serves both
# the sampling and the search mode (the observation carries the scaled speed, entry 8). Recipe of
# ppo_sampling.yaml (gamma 0.99 for the slow end), 3e6 steps for the wider task (ppo_sampling: 2e6 in 9 min).
algo: ppo
seed: 0
n_timesteps: !!float 3e6
policy: MlpPolicy
n_envs: 4
normalize: true
n_steps: 1024
batch_size: 256
n_epochs: 10
gamma: 0.99
gae_lambda: 0.95
learning_rate: lin_1e-3
clip_range: 0.2
ent_coef: 0.0
use_sde: true
sde_sample_freq: 4
policy_kwargs:
  net_arch: [64, 64]
  log_std_init: -2.0
  ortho_init: false
eval_freq: 50000
n_eval_episodes: 20
save_freq: 200000
env:
  speed: [0.5, 3.0]
  actuators: both
  initial_pitch_deg: 15.0
  fin_max_deg: 25.0
  fin_rate_deg_s: 60.0
  force_max: 200.0
  kick_rate: 0.1
  kick_std_deg_s: 10.0
