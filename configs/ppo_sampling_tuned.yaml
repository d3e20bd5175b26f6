# Tuned with `towfish tune configs/ppo_sampling.yaml --search-space configs/tune/ppo.yaml` (Optuna, TPESampler).
# Study 'ppo_sampling' in studies/ppo_sampling/journal.log: 43 trials (20 complete, 21 pruned, 2 failed), 200000 training steps per trial.
# Best: trial 28, validation return -10.791 (= -J, mean of 10 episodes from eval_seed 10000), seed 1028; the default LQR scores -10.385 there.
# `towfish train <this file> --n-timesteps 200000` repeats that trial; n_timesteps below is the full training budget.
algo: ppo
seed: 1028
n_timesteps: 500000
policy: MlpPolicy
n_envs: 4
normalize: true
n_steps: 512
batch_size: 32
n_epochs: 10
gamma: 0.9854089495466766
gae_lambda: 0.9426329961876801
learning_rate: lin_0.000368896
clip_range: 0.2
ent_coef: 0.012428591491330182
use_sde: false
sde_sample_freq: -1
policy_kwargs:
  net_arch:
  - 64
  - 64
  log_std_init: -1.1304407765039395
  ortho_init: false
  activation_fn: elu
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
max_grad_norm: 2.0
vf_coef: 0.254696998959192
