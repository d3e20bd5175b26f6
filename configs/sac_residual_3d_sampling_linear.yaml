# Residual SAC on TowFish3D-v0 at 0.5 m/s, all four inputs, correcting lqr3d:all with a linear actor (no hidden
# layer: the correction is an affine function of the normalized observation, a change of gain; the critics keep
# 64 x 64), the actor's mean starting at zero (the untrained agent is the LQR exactly) and low entropy (target
# -8 for the 4 inputs). The PPO residuals at 0.5 m/s did not get below the LQR; SAC's critic gives the actor the
# action-gradient of the return instead of a likelihood-ratio estimate. kicks3d_strong, gamma 0.995, 60
# model-selection episodes.
env_id: TowFish3D-v0
env_kwargs:
  speed: 0.5
  actuators: all
  initial_yaw_deg: 0.0
  initial_roll_deg: 0.0
  kick_rate: 0.2
  kick_std_deg_s: 20.0
algo: sac
seed: 0
n_timesteps: !!float 2e5
policy: MlpPolicy
n_envs: 4
normalize: true
learning_rate: !!float 3e-4
buffer_size: 300000
learning_starts: 10000
batch_size: 256
tau: 0.005
gamma: 0.995
train_freq: 1
gradient_steps: 1
ent_coef: auto
target_entropy: -8.0
policy_kwargs:
  net_arch: {pi: [], qf: [64, 64]}
residual:
  controller: lqr3d
  scale: 0.3
  zero_init: true
eval_freq: 50000
n_eval_episodes: 60
save_freq: 50000
