name: ppo_residual_lqi_bias
source_run: runs/ppo_residual_lqi_bias_lr3e-5
checkpoint: best
algo: ppo
actuators: both
env_id: TowFish-v1
env_kwargs:
  speed:
  - 0.5
  - 3.0
  actuators: both
  initial_pitch_deg: 5.0
  fin_max_deg: 25.0
  fin_rate_deg_s: 60.0
  force_max: 200.0
  kick_rate: 0.1
  kick_std_deg_s: 10.0
  fin_added_mass_factor: 1.0
  tail_pitch_damping: true
  kick_angular_impulse: true
  cable_nose_aft: true
  fin_rate_exact: true
  randomize: bias
training_summary:
  sessions:
  - start_timesteps: 0
    end_timesteps: 311296
    wall_time_s: 941.52
    steps_per_s: 330.6
    status: interrupted
    interrupted: true
  num_timesteps: 311296
  wall_time_s: 941.52
  best_mean_reward: -9.260103562500001
  last_mean_reward: -9.582615
  finished: false
