# ppo_residual_3d_sampling_linear.yaml (a linear residual on lqr3d:all at 0.5 m/s, kicks3d_strong, zero-init) with
# the objective nearer J: gamma 0.999 (a 100-s horizon, beyond the 60-s episode) and GAE lambda 0.99 (the
# heading loop's ~16-s transients reach the advantage instead of the value function's guess), smaller
# exploration noise (log_std -3: less of the noise's clipping at the rudder's angle limit), 10 epochs per rollout;
# 60 model-selection episodes every 1e5 steps. gamma 0.995 / lambda 0.95 stayed 0.06-0.1 % above the LQR there.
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
n_timesteps: !!float 5e5
policy: MlpPolicy
n_envs: 8
normalize: true
n_steps: 2048
batch_size: 2048
n_epochs: 10
gamma: 0.999
gae_lambda: 0.99
learning_rate: lin_3e-4
clip_range: 0.2
ent_coef: 0.0
use_sde: false
policy_kwargs:
  net_arch: {pi: [], vf: [64, 64]}
  log_std_init: -3.0
  ortho_init: true
residual:
  controller: lqr3d
  scale: 0.3
  zero_init: true
eval_freq: 100000
n_eval_episodes: 60
save_freq: 100000
