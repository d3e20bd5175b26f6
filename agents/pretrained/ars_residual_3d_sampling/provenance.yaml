name: ars_residual_3d_sampling
source_run: runs/ars_residual_3d_sampling
checkpoint: best
algo: ppo
actuators: all
env_id: TowFish3D-v0
env_kwargs:
  speed: 0.5
  actuators: all
  initial_yaw_deg: 0.0
  initial_roll_deg: 0.0
  kick_rate: 0.2
  kick_std_deg_s: 20.0
training_summary: null
trained_by: Augmented Random Search (towfish_agents.training.ars, studies/ars_residual_3d.py)
ars:
  template: runs/ppo_residual_3d_sampling_linear
  env_kwargs:
    speed: 0.5
    actuators: all
    initial_yaw_deg: 0.0
    initial_roll_deg: 0.0
  scenarios:
    kicks3d_strong:
      kick_rate: 0.2
      kick_std_deg_s: 20.0
    kicks3d:
      kick_rate: 0.1
      kick_std_deg_s: 10.0
  seed_start: 100000
  out: runs/ars_residual_3d_sampling
  episodes: 12
  directions: 8
  top: 4
  step: 0.02
  noise: 0.03
  iterations: 200
  max_wall_s: 840.0
  seed: 0
  select: 20
  select_episodes: 60
  iteration: 99
  selection_ratio: 0.9734434759035493
