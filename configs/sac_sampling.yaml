# SAC at sampling speed (0.5 m/s). Start: rl-zoo's Pendulum-v1 SAC (lr 1e-3, SB3 defaults
# otherwise); changed: gamma 0.99 for the slow dynamics, a [128, 128] network (2x the throughput
# of [256, 256] on 2 cores, ample for a 9-dim state), observation and reward normalization (raw
# returns span tens to thousands, which upsets the automatic entropy tuning), a 2000-step warm-up.
algo: sac
seed: 0
n_timesteps: !!float 1.2e5
policy: MlpPolicy
n_envs: 1
normalize: true
learning_rate: !!float 1e-3
buffer_size: 200000
learning_starts: 2000
batch_size: 256
tau: 0.005
gamma: 0.99
train_freq: 1
gradient_steps: 1
ent_coef: auto
policy_kwargs:
  net_arch: [128, 128]
eval_freq: 10000
n_eval_episodes: 10
save_freq: 20000
env:
  speed: 0.5
  actuators: both
  initial_pitch_deg: 15.0
  fin_max_deg: 25.0
  fin_rate_deg_s: 60.0
  force_max: 200.0
  kick_rate: 0.1
  kick_std_deg_s: 10.0
