name: ppo_residual_waves_v2
source_run: /tmp/wavesagent/runs/ppo_residual_waves_v2
# trained (best checkpoint at 40000 of 401408 steps) on TowFishWaves-v2 with its earlier default rig, uniform 20 + 20
# segments; evaluated on the graded default (docs/waves.md, learned agents on v2)
checkpoint: best
algo: ppo
actuators: both
env_id: TowFishWaves-v2
env_kwargs:
  speed:
  - 0.5
  - 3.0
  actuators: both
  initial_pitch_deg: 5.0
  fin_max_deg: 25.0
  fin_rate_deg_s: 60.0
  force_max: 200.0
  kick_rate: 0.1
  kick_std_deg_s: 10.0
  fin_added_mass_factor: 1.0
  tail_pitch_damping: true
  kick_angular_impulse: true
  cable_nose_aft: true
  fin_rate_exact: true
  sea_state: 5
training_summary:
  sessions:
  - start_timesteps: 0
    end_timesteps: 401408
    wall_time_s: 742.31
    steps_per_s: 540.8
    status: finished
    interrupted: false
  num_timesteps: 401408
  wall_time_s: 742.31
  best_mean_reward: -4.42890425
  last_mean_reward: -4.911892000000001
  finished: true
