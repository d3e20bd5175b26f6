# Tuned with `towfish tune configs/ppo_residual_multispeed.yaml --search-space studies/ppo_residual_multispeed/seed_check/space_base.yaml` (Optuna, RandomSampler).
# Study 'seed_check_base' in studies/ppo_residual_multispeed/seed_check/base/journal.log: 4 trials (4 complete, 0 pruned, 0 failed), 100000 training steps per trial.
# Best: trial 2, validation return -10.004 (= -J, mean of 20 episodes from eval_seed 10000), seed 102; the default LQR scores -10.825 there.
# `towfish train <this file> --n-timesteps 100000` repeats that trial; n_timesteps below is the full training budget.
algo: ppo
seed: 102
n_timesteps: 100000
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
  net_arch:
  - 64
  - 64
  log_std_init: -3.0
  ortho_init: true
residual:
  controller: lqr
  variant: lowgain
  scale: 0.3
eval_freq: 50000
n_eval_episodes: 20
save_freq: 200000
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
