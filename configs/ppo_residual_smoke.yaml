# CI smoke test of the residual option: a few hundred PPO steps on top of the LQR. Not a useful agent.
algo: ppo
seed: 0
n_timesteps: 1280
policy: MlpPolicy
n_envs: 2
normalize: true
n_steps: 320
batch_size: 64
n_epochs: 2
gamma: 0.98
learning_rate: lin_1e-3
use_sde: true
sde_sample_freq: 4
policy_kwargs:
  net_arch: [32, 32]
  log_std_init: -1.0
  ortho_init: true
residual:
  scale: 0.3
eval_freq: 1280
n_eval_episodes: 1
save_freq: 640
env:
  speed: 0.5
  actuators: both
