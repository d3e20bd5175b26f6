name: sac_sampling
source_run: runs/sac_sampling
checkpoint: best
algo: sac
actuators: both
training_summary:
  sessions:
  - start_timesteps: 0
    end_timesteps: 120000
    wall_time_s: 993.97
    steps_per_s: 120.7
    interrupted: false
  num_timesteps: 120000
  wall_time_s: 993.97
  best_mean_reward: -40.5322412
  last_mean_reward: -78.36359960000001
  finished: true
