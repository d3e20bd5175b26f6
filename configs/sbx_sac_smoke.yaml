# Test smoke config: SBX (JAX) SAC, mostly random warm-up steps, then a few gradient steps. Not a useful agent.
algo: sbx_sac
seed: 0
n_timesteps: 700
policy: MlpPolicy
n_envs: 1
normalize:
  norm_obs: true
  norm_reward: false
learning_rate: !!float 1e-3
buffer_size: 10000
learning_starts: 600
batch_size: 64
gamma: 0.98
policy_kwargs: "dict(net_arch=[32, 32])"
eval_freq: 650
n_eval_episodes: 1
save_freq: 620
env:
  speed: 3.0
  actuators: both
