name: ppo_sampling
source_run: runs/ppo_sampling
checkpoint: best
algo: ppo
actuators: both
training_summary:
  sessions:
  - start_timesteps: 0
    end_timesteps: 2002944
    wall_time_s: 512.29
    steps_per_s: 3909.8
    interrupted: false
  num_timesteps: 2002944
  wall_time_s: 512.29
  best_mean_reward: -22.908875700000003
  last_mean_reward: -24.4173771
  finished: true
