# Residual PPO on TowFish3D-v0 at 0.5 m/s, all four inputs, correcting lqr3d:all, built to stay near the LQR
# (both 0.5 m/s runs of ppo_residual_3d_sampling*.yaml moved away from it with every update): the action layer
# starts at zero (the untrained agent is the LQR exactly), the exploration noise is state-independent (no gSDE:
# additive noise leaves the linear-quadratic optimum where it is, noise proportional to the features does not)
# and small, and each rollout moves the policy little (4 epochs of 4 large minibatches, clip 0.1, lr lin_5e-5).
# Trained and selected on kicks3d_strong (0.2/s, N(0, 20 deg/s)), where the rudder reaches its angle limit and
# most of the goal's pooled J is: 30 model-selection episodes.
env_id: TowFish3D-v0
env_kwargs:
  speed: 0.5
  actuators: all
  initial_yaw_deg: 0.0
  initial_roll_deg: 0.0
  kick_rate: 0.2
  kick_std_deg_s: 20.0
algo: ppo
seed: 0
n_timesteps: !!float 4e5
policy: MlpPolicy
n_envs: 8
normalize: true
n_steps: 2048
batch_size: 4096
n_epochs: 4
gamma: 0.99
gae_lambda: 0.95
learning_rate: lin_5e-5
clip_range: 0.1
ent_coef: 0.0
use_sde: false
policy_kwargs:
  net_arch: [64, 64]
  log_std_init: -3.0
  ortho_init: true
residual:
  controller: lqr3d
  scale: 0.3
  zero_init: true
eval_freq: 50000
n_eval_episodes: 30
save_freq: 100000
