name: ppo_multispeed
source_run: runs/ppo_multispeed
checkpoint: best
algo: ppo
actuators: both
training_summary:
  sessions:
  - start_timesteps: 0
    end_timesteps: 3002368
    wall_time_s: 856.65
    steps_per_s: 3504.8
    interrupted: false
  num_timesteps: 3002368
  wall_time_s: 856.65
  best_mean_reward: -44.62780015
  last_mean_reward: -49.77927799999999
  finished: true
