# configs/ppo_residual_dagger_mpc_hs3.yaml with the residual scale of this network; its weights come from
# studies/dagger_finetune.py (docs/training.md), so the config's own pretrain: section is left out.
algo: ppo
seed: 0
n_timesteps: 4096
policy: MlpPolicy
n_envs: 4
normalize:
  norm_obs: true
  norm_reward: true
  clip_obs: 10.0
  clip_reward: 10.0
policy_kwargs:
  net_arch:
  - 128
  - 128
  log_std_init: -3.0
  ortho_init: false
residual:
  controller: lqr
  variant: clipped
  scale:
    0.5:
    - 0.6
    - 0.5
    1.0:
    - 0.8
    - 0.5
    2.0:
    - 0.8
    - 0.8
    3.0:
    - 0.6
    - 1.4
  zero_init: false
integral_obs: null
env_id: TowFish-v0
env_kwargs: {}
eval_env_id: null
eval_env_kwargs: null
eval_freq: 50000
n_eval_episodes: 20
eval_seed: 10000
eval_speeds: null
save_freq: 100000
device: cpu
torch_threads: 1
learning_rate: 1.0e-05
n_steps: 1024
batch_size: 256
n_epochs: 5
gamma: 0.99
gae_lambda: 0.95
clip_range: 0.1
clip_range_vf: null
normalize_advantage: true
ent_coef: 0.0
vf_coef: 0.5
max_grad_norm: 0.5
use_sde: false
sde_sample_freq: -1
rollout_buffer_kwargs: null
target_kl: null
stats_window_size: 100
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
