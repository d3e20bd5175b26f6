# Residual PPO at 3 m/s with the smaller, less noisy updates of ppo_residual_sampling_lowlr.yaml
# (4x longer rollouts: n_steps 4096 x 4 envs, batch 512; learning rate lin_1e-4), which at 0.5 m/s
# stopped the drift away from the LQR; everything else as ppo_residual_search.yaml.
algo: ppo
seed: 0
n_timesteps: !!float 2e6
policy: MlpPolicy
n_envs: 4
normalize: true
n_steps: 4096
batch_size: 512
n_epochs: 10
gamma: 0.98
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
  variant: lowgain
  scale: 0.3
eval_freq: 50000
n_eval_episodes: 10
save_freq: 200000
env:
  speed: 3.0
  actuators: both
  initial_pitch_deg: 15.0
  fin_max_deg: 25.0
  fin_rate_deg_s: 60.0
  force_max: 200.0
  kick_rate: 0.1
  kick_std_deg_s: 10.0
