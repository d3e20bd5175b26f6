# The multi-speed residual (ppo_residual_multispeed.yaml: lowgain LQR + 0.3 x network, V ~ U(0.5, 3)
# m/s per episode) initialized by imitation of the MPC instead of from zero: the network is fit to
# (a_MPC - a_LQR) / 0.3 on MPC demonstrations (16 episodes of 30 s), then 5 DAgger rounds of 8
# episodes relabel the states the residual policy visits; PPO then fine-tunes at a low learning rate.
algo: ppo
seed: 0
n_timesteps: !!float 3e5
policy: MlpPolicy
n_envs: 4
normalize: {norm_obs: true, norm_reward: true}
n_steps: 1024
batch_size: 256
n_epochs: 5
gamma: 0.99
gae_lambda: 0.95
learning_rate: !!float 3e-5
clip_range: 0.1
ent_coef: 0.0
policy_kwargs:
  net_arch: [64, 64]
  log_std_init: -3.0
  ortho_init: false
residual:
  controller: lqr
  variant: lowgain
  scale: 0.3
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
  dagger_iterations: 5
  dagger_episodes: 8
  beta: 0.3
  beta_decay: 0.5
  episode_steps: 300
  epochs: 40
  batch_size: 256
  learning_rate: 0.001
  loss: mse
  workers: 2
