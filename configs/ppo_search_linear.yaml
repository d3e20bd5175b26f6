# Pure PPO from scratch at search speed (3 m/s) with a linear actor: net_arch pi: [] (the action is an affine
# function of the normalized observation, 18 weights and 2 biases; the value function keeps 64 x 64), small
# initial exploration noise (log_std_init -2.75: std 0.064 of the action range, against ppo_search_tuned's 0.46)
# and gamma 0.99 (a 10 s horizon). The question it answers: does PPO find the kind of policy ARS found from zero
# (studies/ars_linear_scratch.py, pretrained:ars_linear_search, 0.900x the LQR), or is PPO's 3 m/s miss
# (ppo_search_tuned 2.51x) more than its network and noise? Episodes: ppo_search_tuned's env section.
algo: ppo
seed: 0
n_timesteps: !!float 2e6
policy: MlpPolicy
n_envs: 4
normalize: true
n_steps: 1024
batch_size: 256
n_epochs: 10
gamma: 0.99
gae_lambda: 0.95
learning_rate: 3.0e-4
clip_range: 0.2
ent_coef: 0.0
use_sde: false
policy_kwargs:
  net_arch: {pi: [], vf: [64, 64]}
  log_std_init: -2.75
  ortho_init: true
eval_freq: 50000
n_eval_episodes: 10
save_freq: 500000
env:
  speed: 3.0
  actuators: both
  initial_pitch_deg: 15.0
  fin_max_deg: 25.0
  fin_rate_deg_s: 60.0
  force_max: 200.0
  kick_rate: 0.1
  kick_std_deg_s: 10.0
