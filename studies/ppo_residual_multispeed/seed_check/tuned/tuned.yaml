# Tuned with `towfish tune configs/ppo_residual_multispeed_tuned.yaml --search-space studies/ppo_residual_multispeed/seed_check/space_tuned.yaml` (Optuna, RandomSampler).
# Study 'seed_check_tuned' in studies/ppo_residual_multispeed/seed_check/tuned/journal.log: 4 trials (4 complete, 0 pruned, 0 failed), 100000 training steps per trial.
# Best: trial 1, validation return -10.430 (= -J, mean of 20 episodes from eval_seed 10000), seed 101; the default LQR scores -10.825 there.
# `towfish train <this file> --n-timesteps 100000` repeats that trial; n_timesteps below is the full training budget.
algo: ppo
seed: 101
n_timesteps: 100000
policy: MlpPolicy
n_envs: 4
normalize: true
n_steps: 1024
batch_size: 128
n_epochs: 10
gamma: 0.9905876122314403
gae_lambda: 0.998829786252548
learning_rate: lin_0.000321314
clip_range: 0.1
ent_coef: 0.0014338498007571015
use_sde: true
sde_sample_freq: 4
policy_kwargs:
  net_arch:
  - 64
  log_std_init: -4.236157764705431
  ortho_init: true
  activation_fn: tanh
residual:
  controller: lqr
  variant: lowgain
  scale: 0.39148977928816514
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
max_grad_norm: 0.6
vf_coef: 0.3456332243304351
