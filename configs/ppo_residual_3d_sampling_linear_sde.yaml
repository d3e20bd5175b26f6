# ppo_residual_3d_sampling_linear.yaml (a linear residual on lqr3d:all at 0.5 m/s, kicks3d_strong, zero-init,
# gamma 0.995) with gSDE exploration held for 10 s (sde_sample_freq 100): with no hidden layer gSDE's noise is
# a random matrix times the normalized observation, a perturbation of the gain that lasts through a transient,
# so the policy gradient sees gain changes (the softer gains of benchmarks/towfish3d_discount.py) rather than
# per-step noise. GAE lambda 0.98; 60 model-selection episodes every 1e5 steps.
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
n_epochs: 10
gamma: 0.995
gae_lambda: 0.98
learning_rate: lin_3e-4
clip_range: 0.2
ent_coef: 0.0
use_sde: true
sde_sample_freq: 100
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
