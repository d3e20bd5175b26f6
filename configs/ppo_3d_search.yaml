# Pure PPO (no LQR underneath) on TowFish3D-v0 at 3.0 m/s, all four inputs, on suite3d_v1's kicks3d episodes
# (roll and yaw impulses from the straight tow) with training seeds. Recipe of ppo_search.yaml (rl-zoo's
# Pendulum-v1 PPO adapted; gamma 0.98).
env_id: TowFish3D-v0
env_kwargs:
  speed: 3.0
  actuators: all
  initial_yaw_deg: 0.0
  initial_roll_deg: 0.0
  kick_rate: 0.1
  kick_std_deg_s: 10.0
algo: ppo
seed: 0
n_timesteps: !!float 2.5e5
policy: MlpPolicy
n_envs: 4
normalize: true
n_steps: 1024
batch_size: 256
n_epochs: 10
gamma: 0.98
gae_lambda: 0.95
learning_rate: lin_1e-3
clip_range: 0.2
ent_coef: 0.0
use_sde: true
sde_sample_freq: 4
policy_kwargs:
  net_arch: [64, 64]
  log_std_init: -2.0
  ortho_init: false
eval_freq: 50000
n_eval_episodes: 10
save_freq: 200000
