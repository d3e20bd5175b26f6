name: ppo_residual_sampling
source_run: runs/ppo_residual_sampling
checkpoint: best
algo: ppo
actuators: both
training_summary:
  sessions:
  - start_timesteps: 0
    end_timesteps: 2002944
    wall_time_s: 686.6
    steps_per_s: 2917.2
    interrupted: false
  num_timesteps: 2002944
  wall_time_s: 686.6
  best_mean_reward: -9.400183799999999
  last_mean_reward: -10.145186900000002
  finished: true
