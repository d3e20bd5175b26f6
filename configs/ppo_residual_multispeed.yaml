# One residual policy over the whole speed range: V ~ U(0.5, 3) m/s drawn per episode, on top of the
# gain-scheduled lowgain LQR (the observation carries the scaled speed, entry 8, and the LQR reads
# its gains from it). Recipe of ppo_residual_search.yaml (residual starting at ~0, lin_3e-4) with
# gamma 0.99 for the slow end, as in ppo_multispeed.yaml, 20 evaluation episodes over the range, and 1e6
# steps (the single-speed residual agents had their best checkpoints well before 1e6).
algo: ppo
seed: 0
n_timesteps: !!float 1e6
policy: MlpPolicy
n_envs: 4
normalize: true
n_steps: 1024
batch_size: 256
n_epochs: 10
gamma: 0.99
gae_lambda: 0.95
learning_rate: lin_3e-4
clip_range: 0.2
ent_coef: 0.0
use_sde: true
sde_sample_freq: 4
policy_kwargs:
  net_arch: [64, 64]
  log_std_init: -3.0
  ortho_init: true
residual:
  controller: lqr
  variant: lowgain
  scale: 0.3
eval_freq: 50000
n_eval_episodes: 20
save_freq: 200000
env:
  speed: [0.5, 3.0]
  actuators: both
  initial_pitch_deg: 15.0
  fin_max_deg: 25.0
  fin_rate_deg_s: 60.0
  force_max: 200.0
  kick_rate: 0.1
  kick_std_deg_s: 10.0
