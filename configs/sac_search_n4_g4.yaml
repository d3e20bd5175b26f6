# SAC at 3 m/s on 4 batched envs at sac_search.yaml's replay ratio: each env step of the 4 envs is followed
# by 4 gradient steps (train_freq 1, gradient_steps 4), one per env step as with 1 env. Throughput in
# docs/tuning.md.
algo: sac
seed: 0
n_timesteps: 120000.0
policy: MlpPolicy
n_envs: 4
normalize: true
learning_rate: 0.001
buffer_size: 200000
learning_starts: 2000
batch_size: 256
tau: 0.005
gamma: 0.98
train_freq: 1
gradient_steps: 4
ent_coef: auto
policy_kwargs:
  net_arch:
  - 128
  - 128
eval_freq: 10000
n_eval_episodes: 10
save_freq: 20000
env:
  speed: 3.0
  actuators: both
  initial_pitch_deg: 15.0
  fin_max_deg: 25.0
  fin_rate_deg_s: 60.0
  force_max: 200.0
  kick_rate: 0.1
  kick_std_deg_s: 10.0
