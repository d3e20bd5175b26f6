# Stage 4 (after ppo_residual_dagger_mpc_hs3.yaml): as stage 3 over the whole speed range, U(0.5, 3) m/s,
# with a milder speed weight (∝ V^0.5), 3 DAgger rounds, seeds 7000...
algo: ppo
seed: 0
n_timesteps: 4096
policy: MlpPolicy
n_envs: 4
normalize: {norm_obs: true, norm_reward: true}
n_steps: 1024
batch_size: 256
n_epochs: 5
learning_rate: 1.0e-05
clip_range: 0.1
ent_coef: 0.0
policy_kwargs:
  net_arch: [128, 128]
  log_std_init: -3.0
  ortho_init: false
residual: {controller: lqr, variant: clipped, scale: 0.6}
eval_freq: 50000
n_eval_episodes: 20
save_freq: 100000
env:
  speed: [0.5, 3.0]
  actuators: both
  initial_pitch_deg: 15.0
  fin_max_deg: 25.0
  fin_rate_deg_s: 60.0
  force_max: 200.0
  kick_rate: 0.1
  kick_std_deg_s: 10.0
pretrain:
  expert: mpc
  method: dagger
  labels_from: [runs/ppo_residual_dagger_mpc_hs3/pretrained/labels.npz]
  demo_episodes: 16
  dagger_iterations: 3
  dagger_episodes: 8
  dagger_speed: [0.5, 3.0]
  dagger_initial: {depth_m: 1.0, pitch_deg: 20.0}
  seed_start: 5000
  dagger_seed_start: 7000
  beta: 0.0
  beta_decay: 0.5
  episode_steps: 300
  epochs: 50
  batch_size: 256
  learning_rate: 0.001
  loss: mse
  speed_weight: 0.5
  workers: 2
  cache_dir: runs/ppo_residual_dagger_mpc/expert_cache
  smooth_weight: 1.0
