# The linear residual's weights (action_net) were set by Augmented Random Search
# (towfish_agents.training.ars, settings in ars.json), not by PPO; the keys below are the template run's
# (ppo_residual_3d_sampling_linear): its observation statistics, residual and env, which the replay uses.
algo: ppo
seed: 0
n_timesteps: 400000
policy: MlpPolicy
n_envs: 8
normalize:
  norm_obs: true
  norm_reward: true
  clip_obs: 10.0
  clip_reward: 10.0
policy_kwargs:
  net_arch:
    pi: []
    vf:
    - 64
    - 64
  log_std_init: -2.0
  ortho_init: true
residual:
  controller: lqr3d
  variant: null
  scale: 0.3
  zero_init: true
integral_obs: null
pretrain: null
env_id: TowFish3D-v0
env_kwargs:
  speed: 0.5
  actuators: all
  initial_yaw_deg: 0.0
  initial_roll_deg: 0.0
  kick_rate: 0.2
  kick_std_deg_s: 20.0
eval_env_id: null
eval_env_kwargs: null
eval_freq: 50000
n_eval_episodes: 60
eval_seed: 10000
save_freq: 100000
device: cpu
torch_threads: 1
learning_rate: lin_3e-4
n_steps: 2048
batch_size: 2048
n_epochs: 5
gamma: 0.995
gae_lambda: 0.95
clip_range: 0.2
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
env: {}
