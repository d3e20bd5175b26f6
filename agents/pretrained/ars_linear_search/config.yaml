# The linear policy's weights (action_net) were set by Augmented Random Search
# (towfish_agents.training.ars, settings in ars.json), not by PPO; the keys below are the template run's
# (template): the observation statistics, residual (if any) and env the replay uses.
# A plain linear policy (no controller in it) trained from θ = 0 by ARS (studies/ars_linear_scratch.py);
# observation statistics (about zero) of 32 random-action episodes (seeds 300000+), episodes of configs/ppo_search_tuned.yaml.
algo: ppo
batch_size: 64
clip_range: 0.2
clip_range_vf: null
device: cpu
ent_coef: 0.0
env:
  actuators: both
  fin_max_deg: 25.0
  fin_rate_deg_s: 60.0
  force_max: 200.0
  initial_pitch_deg: 15.0
  kick_rate: 0.1
  kick_std_deg_s: 10.0
  speed: 3.0
env_id: TowFish-v0
env_kwargs: {}
eval_env_id: null
eval_env_kwargs: null
eval_freq: 10000
eval_seed: 10000
eval_speeds: null
gae_lambda: 0.95
gamma: 0.99
integral_obs: null
learning_rate: 0.0003
max_grad_norm: 0.5
n_envs: 1
n_epochs: 10
n_eval_episodes: 5
n_steps: 2048
n_timesteps: 1
normalize:
  clip_obs: 10.0
  clip_reward: 10.0
  norm_obs: true
  norm_reward: false
normalize_advantage: true
policy: MlpPolicy
policy_kwargs:
  net_arch:
    pi: []
    vf:
    - 8
pretrain: null
residual: null
rollout_buffer_kwargs: null
save_freq: 50000
sde_sample_freq: -1
seed: 0
stats_window_size: 100
target_kl: null
torch_threads: 1
use_sde: false
vf_coef: 0.5
