# A residual on the gain-scheduled anti-windup LQI (lqr:both:integral-aw: integral action on pitch and depth,
# back-calculation), trained on biased plants: TowFish-v1 with the asymmetries (CG offsets, net weight, fin zero
# offset, C_M0) drawn per episode from BIAS_RANGES (randomize: bias), V ~ U(0.5, 3) m/s, 5 deg starts and the
# suite_v5_bias kicks (0.1/s, N(0, 10 deg/s)). The LQI's integrators stay in the loop (a stateful base stepped with
# the env, towfish_agents.common.residual), so any constant residual is integrated away and the steady error is
# the LQI's; the network (which also sees the error integrals, integral_obs) only has to shape the transient.
# Models are selected on 16 biased episodes (seeds 10000+), 4 at each of 0.5, 1, 2 and 3 m/s (eval_speeds):
# the selected return weighs every speed the same number of episodes, the low speeds' larger costs included.
# The residuals' low learning-rate recipe (ppo_residual_sampling_lowlr.yaml: lr lin_1e-4, n_steps 4096, batch 512);
# the same config with ppo_residual_integral_bias.yaml's lin_3e-4, n_steps 1024, batch 256 selected worse models
# (docs/trim.md). 8e5 steps (~50 min at ~270 steps/s on the shared CPU).
env_id: TowFish-v1
algo: ppo
seed: 0
n_timesteps: !!float 8e5
policy: MlpPolicy
n_envs: 4
normalize: true
n_steps: 4096
batch_size: 512
n_epochs: 10
gamma: 0.99
gae_lambda: 0.95
learning_rate: lin_1e-4
clip_range: 0.2
ent_coef: 0.0
use_sde: true
sde_sample_freq: 4
policy_kwargs:
  net_arch: [64, 64]
  log_std_init: -3.0
  ortho_init: true
residual:
  controller: lqr
  variant: integral-aw
  scale: 0.3
integral_obs:
  pitch_limit: 0.5
  depth_limit: 2.0
eval_freq: 50000
n_eval_episodes: 16
eval_speeds: [0.5, 1.0, 2.0, 3.0]
save_freq: 50000
torch_threads: 1
env:
  speed: [0.5, 3.0]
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
env_kwargs:
  randomize: bias
