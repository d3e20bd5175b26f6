name: ppo_search
source_run: runs/ppo_search
checkpoint: best
algo: ppo
actuators: both
training_summary:
  sessions:
  - start_timesteps: 0
    end_timesteps: 2002944
    wall_time_s: 505.95
    steps_per_s: 3958.8
    interrupted: false
  num_timesteps: 2002944
  wall_time_s: 505.95
  best_mean_reward: -16.1326679
  last_mean_reward: -16.1326679
  finished: true
