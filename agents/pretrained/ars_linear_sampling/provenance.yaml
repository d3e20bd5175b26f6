name: ars_linear_sampling
source_run: runs/ars_linear_sampling
checkpoint: best
algo: ppo
actuators: both
env_id: TowFish-v0
env_kwargs:
  speed: 0.5
  actuators: both
  initial_pitch_deg: 15.0
  fin_max_deg: 25.0
  fin_rate_deg_s: 60.0
  force_max: 200.0
  kick_rate: 0.1
  kick_std_deg_s: 10.0
training_summary: null
trained_by: Augmented Random Search from zero, a plain linear policy (towfish_agents.training.ars,
  studies/ars_linear_scratch.py)
ars:
  speed: 0.5
  config: configs/ppo_sampling_tuned.yaml
  out: runs/ars_linear_sampling
  episodes: 8
  directions: 16
  top: 8
  step: 0.03
  noise: 0.03
  iterations: 200
  max_wall_s: 900.0
  seed: 0
  objective: log_cost
  absorbing_failure: true
  select: 10
  select_episodes: 60
  env_kwargs:
    speed: 0.5
    actuators: both
    initial_pitch_deg: 15.0
    fin_max_deg: 25.0
    fin_rate_deg_s: 60.0
    force_max: 200.0
    kick_rate: 0.1
    kick_std_deg_s: 10.0
  sets:
    config: {}
    rest:
      initial_pitch_deg: 0.0
  seed_start: 100000
  stats:
    seed: 300000
    episodes: 32
    action_seed: 0
    about_zero: true
  iteration: 189
  selection_ratio: 0.8339929336602406
  training_command: nice python -u studies/ars_linear_scratch.py --speed 0.5 --out
    runs/ars_linear_sampling --step 0.03 --iterations 200 --max-wall-s 900 (200 iterations,
    402 s)
  selection_command: python -u studies/ars_linear_scratch.py --speed 0.5 --out runs/ars_linear_sampling
    --step 0.03 --iterations 200 --max-wall-s 900 --select 10 --select-episodes 60
