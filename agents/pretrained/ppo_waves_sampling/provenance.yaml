name: ppo_waves_sampling
source_run: /work/runs/ppo_waves_sampling
checkpoint: best
algo: ppo
actuators: both
training_summary:
  sessions:
  - start_timesteps: 0
    end_timesteps: 301056
    wall_time_s: 291.23
    steps_per_s: 1033.7
    status: finished
    interrupted: false
  num_timesteps: 301056
  wall_time_s: 291.23
  best_mean_reward: -17.987999600000002
  last_mean_reward: -18.8274742
  finished: true
