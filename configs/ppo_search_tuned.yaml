# Tuned with `towfish tune configs/ppo_search.yaml --search-space configs/tune/ppo.yaml` (Optuna, TPESampler).
# Study 'ppo_search' in studies/ppo_search/journal.log: 41 trials (16 complete, 22 pruned, 3 failed), 200000 training steps per trial.
# Best: trial 34, validation return -48.478 (= -J, mean of 10 episodes from eval_seed 10000), seed 34; the default LQR scores -5.002 there.
# `towfish train <this file> --n-timesteps 200000` repeats that trial; n_timesteps below is the full training budget.
algo: ppo
seed: 34
n_timesteps: 500000
policy: MlpPolicy
n_envs: 4
normalize: true
n_steps: 128
batch_size: 64
n_epochs: 5
gamma: 0.953551443392372
gae_lambda: 0.9964299450553966
learning_rate: 0.000904139410358046
clip_range: 0.4
ent_coef: 1.520107108672086e-07
use_sde: false
sde_sample_freq: 128
policy_kwargs:
  net_arch:
  - 64
  log_std_init: -0.7754566945288892
  ortho_init: false
  activation_fn: leaky_relu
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
max_grad_norm: 1.0
vf_coef: 0.6810477868307132
