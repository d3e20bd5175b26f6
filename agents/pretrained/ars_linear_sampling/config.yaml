# The linear policy's weights (action_net) were set by Augmented Random Search
# (towfish_agents.training.ars, settings in ars.json), not by PPO; the keys below are the template run's
# (template): the observation statistics, residual (if any) and env the replay uses.
# A plain linear policy (no controller in it) trained from θ = 0 by ARS (studies/ars_linear_scratch.py);
# observation statistics (about zero) of 32 random-action episodes (seeds 300000+), episodes of configs/ppo_sampling_tuned.yaml.
algo: ppo
policy: MlpPolicy
normalize:
  norm_obs: true
  norm_reward: false
  clip_obs: 10.0
policy_kwargs:
  net_arch:
    pi: []
    vf:
    - 8
residual: null
env:
  speed: 0.5
  actuators: both
  initial_pitch_deg: 15.0
  fin_max_deg: 25.0
  fin_rate_deg_s: 60.0
  force_max: 200.0
  kick_rate: 0.1
  kick_std_deg_s: 10.0
