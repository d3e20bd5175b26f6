name: ppo_residual_dagger_mpc_speed
source_run: runs/sf
checkpoint: final
algo: ppo
actuators: both
env_id: TowFish-v0
env_kwargs:
  speed:
  - 0.5
  - 3.0
  actuators: both
  initial_pitch_deg: 15.0
  fin_max_deg: 25.0
  fin_rate_deg_s: 60.0
  force_max: 200.0
  kick_rate: 0.1
  kick_std_deg_s: 10.0
training_summary: null
