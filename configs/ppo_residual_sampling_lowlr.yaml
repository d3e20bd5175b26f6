# Residual PPO at 0.5 m/s, second try: ppo_residual_sampling.yaml drifted away from the LQR
# (eval -9.4 at 5e4 steps, -15 at 7e5; explained variance ~0.55: the pitch kicks make the
# advantages noisy). Here smaller, less noisy updates: 4x longer rollouts (n_steps 4096 x 4 envs,
# batch 512) and 3x lower learning rate (lin_1e-4); everything else as ppo_residual_sampling.yaml.
algo: ppo
seed: 0
n_timesteps: !!float 2e6
policy: MlpPolicy
n_envs: 4
normalize: true
n_steps: 4096
batch_size: 512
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
  variant: lowgain
  scale: 0.3
eval_freq: 50000
n_eval_episodes: 10
save_freq: 200000
env:
  speed: 0.5
  actuators: both
  initial_pitch_deg: 15.0
  fin_max_deg: 25.0
  fin_rate_deg_s: 60.0
  force_max: 200.0
  kick_rate: 0.1
  kick_std_deg_s: 10.0
