# Residual PPO on TowFish3D-v0 at 0.5 m/s, all four inputs, correcting lqr3d:all, on kicks3d_strong (0.2/s,
# N(0, 20 deg/s): the rudder reaches its angle limit; most of the goal's pooled J), with gamma 0.995 (a 20-s
# horizon) instead of 0.99. At 0.5 m/s the heading loop settles in ~16 s: PPO's gamma-0.99 objective (10 s) has
# its optimum elsewhere than the undiscounted J (the LQR designed for that discounted cost is 0.4 % worse than
# lqr3d:all on these episodes, docs/towfish3d.md), so the gamma-0.99 runs drifted away from the LQR. The action
# layer starts at zero (the untrained agent is the LQR exactly), the exploration noise is state-independent (no
# gSDE); 30 model-selection episodes.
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
n_timesteps: !!float 6e5
policy: MlpPolicy
n_envs: 8
normalize: true
n_steps: 2048
batch_size: 2048
n_epochs: 5
gamma: 0.995
gae_lambda: 0.95
learning_rate: lin_1e-4
clip_range: 0.2
ent_coef: 0.0
use_sde: false
policy_kwargs:
  net_arch: [64, 64]
  log_std_init: -2.0
  ortho_init: true
residual:
  controller: lqr3d
  scale: 0.3
  zero_init: true
eval_freq: 50000
n_eval_episodes: 30
save_freq: 100000
