# The shipped MPC-imitation agent (pretrained:ppo_residual_dagger_mpc, its imitation network: the run's
# pretrained/ folder). A residual of authority 0.6 on the clipped LQR (the paper-weight sampled-data LQR,
# the law the MPC reduces to near trim with its Riccati terminal cost), V ~ U(0.5, 3) m/s per episode,
# fit to clip((a_MPC - a_LQR) / 0.6, -1, 1) on 16 MPC episodes of 30 s, then 6 DAgger rounds of 8
# episodes. The PPO fine-tuning that follows is short and slow (2e4 steps at 1e-5): in the runs of
# ppo_residual_dagger_mpc_lowgain.yaml and _s03.yaml, PPO from the imitation network made it worse.
algo: ppo
seed: 0
n_timesteps: !!float 2e4
policy: MlpPolicy
n_envs: 4
normalize: {norm_obs: true, norm_reward: true}
n_steps: 1024
batch_size: 256
n_epochs: 5
gamma: 0.99
gae_lambda: 0.95
learning_rate: !!float 1e-5
clip_range: 0.1
ent_coef: 0.0
policy_kwargs:
  net_arch: [64, 64]
  log_std_init: -3.0
  ortho_init: false
residual:
  controller: lqr
  variant: clipped
  scale: 0.6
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
  demo_episodes: 16
  dagger_iterations: 6
  dagger_episodes: 8
  beta: 0.3
  beta_decay: 0.5
  episode_steps: 300
  epochs: 40
  batch_size: 256
  learning_rate: 0.001
  loss: mse
  workers: 2
