name: ppo_residual_search
source_run: runs/ppo_residual_search
checkpoint: best
algo: ppo
actuators: both
training_summary:
  sessions:
  - start_timesteps: 0
    end_timesteps: 2002944
    wall_time_s: 690.2
    steps_per_s: 2902.0
    interrupted: false
  num_timesteps: 2002944
  wall_time_s: 690.2
  best_mean_reward: -3.7429691000000007
  last_mean_reward: -4.0407573
  finished: true
