# Residual PPO on TowFish3D-v0 at 0.5 m/s, all four inputs, correcting lqr3d:all with a linear residual: the
# policy has no hidden layer (net_arch pi: []), so the correction is an affine function of the normalized
# observation, a change of the LQR's gain (72 weights and 4 biases; the value function keeps 64 x 64). The
# 64 x 64 residuals at 0.5 m/s moved away from the LQR with every update; a softer gain is what the discounted
# designs of benchmarks/towfish3d_discount.py say helps on the kick episodes. Trained on kicks3d_strong (0.2/s,
# N(0, 20 deg/s)), gamma 0.995 (20-s horizon), the action layer starting at zero (the untrained agent is the
# LQR exactly), state-independent exploration noise, 60 model-selection episodes.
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
batch_size: 2048
n_epochs: 5
gamma: 0.995
gae_lambda: 0.95
learning_rate: lin_3e-4
clip_range: 0.2
ent_coef: 0.0
use_sde: false
policy_kwargs:
  net_arch: {pi: [], vf: [64, 64]}
  log_std_init: -2.0
  ortho_init: true
residual:
  controller: lqr3d
  scale: 0.3
  zero_init: true
eval_freq: 50000
n_eval_episodes: 60
save_freq: 100000
