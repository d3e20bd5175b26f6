name: ppo_residual_multispeed
source_run: /work/runs/ppo_residual_multispeed
checkpoint: best
algo: ppo
actuators: both
training_summary:
  sessions:
  - start_timesteps: 0
    end_timesteps: 1003520
    wall_time_s: 1215.58
    steps_per_s: 825.5
    status: finished
    interrupted: false
  num_timesteps: 1003520
  wall_time_s: 1215.58
  best_mean_reward: -8.9558918
  last_mean_reward: -9.550931850000001
  finished: true
