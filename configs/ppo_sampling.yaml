# PPO at sampling speed (0.5 m/s): slow dynamics (time scale l/V = 4 s = 40 control steps).
# Start: rl-zoo's tuned Pendulum-v1 PPO (n_envs 4, n_steps 1024, lr 1e-3, use_sde, gSDE every 4
# steps); changed: gamma 0.9 -> 0.99 (a 100-step horizon covers the slow settling), batch 64 ->
# 256 (1.6x the throughput on 2 cores at equal samples), linear lr decay, reward normalization
# (returns span tens to thousands).
algo: ppo
seed: 0
n_timesteps: !!float 2e6
policy: MlpPolicy
n_envs: 4
normalize: true
n_steps: 1024
batch_size: 256
n_epochs: 10
gamma: 0.99
gae_lambda: 0.95
learning_rate: lin_1e-3
clip_range: 0.2
ent_coef: 0.0
use_sde: true
sde_sample_freq: 4
policy_kwargs:
  net_arch: [64, 64]
  log_std_init: -2.0
  ortho_init: false
eval_freq: 50000
n_eval_episodes: 10
save_freq: 200000
env:
  speed: 0.5
  actuators: both
  initial_pitch_deg: 15.0
  fin_max_deg: 25.0
  fin_rate_deg_s: 60.0
  force_max: 200.0
  kick_rate: 0.1
  kick_std_deg_s: 10.0
