name: ppo_residual_3d_search
source_run: runs/ppo_residual_3d_search
checkpoint: best
algo: ppo
actuators: all
env_id: TowFish3D-v0
env_kwargs:
  speed: 3.0
  actuators: all
  initial_yaw_deg: 0.0
  initial_roll_deg: 0.0
  kick_rate: 0.2
  kick_std_deg_s: 20.0
training_summary:
  sessions:
  - start_timesteps: 0
    end_timesteps: 409600
    wall_time_s: 808.73
    steps_per_s: 506.5
    status: finished
    interrupted: false
  num_timesteps: 409600
  wall_time_s: 808.73
  best_mean_reward: -7.153732700000001
  last_mean_reward: -7.220450799999999
  finished: true
