# CI smoke test of a TowFish3D-v0 residual agent: a few hundred PPO steps on top of lqr3d:all. Not a useful agent.
env_id: TowFish3D-v0
env_kwargs:
  speed: 0.5
  actuators: all
  initial_yaw_deg: 0.0
  initial_roll_deg: 0.0
algo: ppo
seed: 0
n_timesteps: 256
policy: MlpPolicy
n_envs: 2
normalize: true
n_steps: 64
batch_size: 64
n_epochs: 2
gamma: 0.98
learning_rate: lin_1e-3
use_sde: true
sde_sample_freq: 4
policy_kwargs:
  net_arch: [32, 32]
  log_std_init: -3.0
  ortho_init: true
residual:
  controller: lqr3d
  scale: 0.3
eval_freq: 256
n_eval_episodes: 1
save_freq: 128
