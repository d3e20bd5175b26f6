# SAC at 3 m/s for throughput: sac_search.yaml with n_envs 8 (batched env), so one gradient step
# (train_freq 1, gradient_steps 1) serves 8 env steps instead of 1; twice the steps of sac_search_n4.yaml,
# so both take the same 30 000 gradient steps. Results in docs/tuning.md.
algo: sac
seed: 0
n_timesteps: 240000.0
policy: MlpPolicy
n_envs: 8
normalize: true
learning_rate: 0.001
buffer_size: 200000
learning_starts: 2000
batch_size: 256
tau: 0.005
gamma: 0.98
train_freq: 1
gradient_steps: 1
ent_coef: auto
policy_kwargs:
  net_arch:
  - 128
  - 128
eval_freq: 20000
n_eval_episodes: 10
save_freq: 40000
env:
  speed: 3.0
  actuators: both
  initial_pitch_deg: 15.0
  fin_max_deg: 25.0
  fin_rate_deg_s: 60.0
  force_max: 200.0
  kick_rate: 0.1
  kick_std_deg_s: 10.0
