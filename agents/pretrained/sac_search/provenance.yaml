name: sac_search
source_run: runs/sac_search
checkpoint: best
algo: sac
actuators: both
training_summary:
  sessions:
  - start_timesteps: 0
    end_timesteps: 120000
    wall_time_s: 939.14
    steps_per_s: 127.8
    interrupted: false
  num_timesteps: 120000
  wall_time_s: 939.14
  best_mean_reward: -215.8712422
  last_mean_reward: -529.7204056
  finished: true
