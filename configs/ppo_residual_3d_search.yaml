# Residual PPO on TowFish3D-v0 at 3.0 m/s, all four inputs (stern planes, longitudinal mass, rudder, lateral
# mass): the network corrects lqr3d:all (the independent lateral and longitudinal LQRs; the coupled full-state
# LQR gives the same J on the kick scenarios, docs/towfish3d.md). Training episodes are suite3d_v1's
# kicks3d_strong (roll and yaw impulses from the straight tow, 0.2/s, N(0, 20 deg/s): the goal's pooled J is
# mostly theirs, and they reach the rudder's limits) with training seeds. Hyperparameters of
# ppo_residual_search_lowlr.yaml (long rollouts, lr lin_1e-4, near-LQR start).
env_id: TowFish3D-v0
env_kwargs:
  speed: 3.0
  actuators: all
  initial_yaw_deg: 0.0
  initial_roll_deg: 0.0
  kick_rate: 0.2
  kick_std_deg_s: 20.0
algo: ppo
seed: 0
n_timesteps: !!float 4e5
policy: MlpPolicy
n_envs: 4
normalize: true
n_steps: 4096
batch_size: 512
n_epochs: 10
gamma: 0.98
gae_lambda: 0.95
learning_rate: lin_1e-4
clip_range: 0.2
ent_coef: 0.0
use_sde: true
sde_sample_freq: 4
policy_kwargs:
  net_arch: [64, 64]
  log_std_init: -3.0
  ortho_init: true
residual:
  controller: lqr3d
  scale: 0.3
eval_freq: 50000
n_eval_episodes: 10
save_freq: 200000
