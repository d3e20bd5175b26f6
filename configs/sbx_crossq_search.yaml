# SBX (JAX) CrossQ at 3 m/s: sbx_sac_search.yaml's recipe (1 env, one gradient step per env step) without
# target networks (no tau; batch renormalization; the actor updated every 3rd step, SBX's default).
# The networks stay [128, 128] as in the SAC configs (CrossQ's own default critic is 1024 wide). Needs the extra sbx.
algo: sbx_crossq
seed: 0
n_timesteps: !!float 1.2e5
policy: MlpPolicy
n_envs: 1
normalize: true
learning_rate: !!float 1e-3
buffer_size: 200000
learning_starts: 2000
batch_size: 256
gamma: 0.98
train_freq: 1
gradient_steps: 1
ent_coef: auto
policy_kwargs:
  net_arch: [128, 128]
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
