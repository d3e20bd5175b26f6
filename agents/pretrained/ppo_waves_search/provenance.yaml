name: ppo_waves_search
source_run: /work/runs/ppo_waves_search
checkpoint: best
algo: ppo
actuators: both
training_summary:
  sessions:
  - start_timesteps: 0
    end_timesteps: 300032
    wall_time_s: 165.41
    steps_per_s: 1813.9
    status: finished
    interrupted: false
  num_timesteps: 300032
  wall_time_s: 165.41
  best_mean_reward: -98.43229919999999
  last_mean_reward: -124.27225080000002
  finished: true
