# Model-selection copy of suite_v1's goal scenarios (kicks, pitch15_kicks) on other seeds (21500...,
# 22500...), disjoint from every suite_v1 seed, so that choosing a network on these episodes does not
# choose it on the episodes it is reported on (studies/dagger_finetune.py, docs/training.md).
name: suite_v1_val
version: 1
speeds: [0.5, 3.0]
scenarios:
  - id: kicks
    description: "suite_v1 kicks on validation seeds"
    reset_options: {initial_pitch_deg: 0.0}
    env_kwargs: {kick_rate: 0.1, kick_std_deg_s: 10.0, fin_max_deg: 25.0, fin_rate_deg_s: 60.0, rail_max: 0.25, force_max: 200.0}
    seed_start: 21500
    episodes: 20
    settling: false
    actuators: [both]
    controllers: [lqr, learned]
  - id: pitch15_kicks
    description: "suite_v1 pitch15_kicks on validation seeds"
    reset_options: {initial_pitch_deg: 15.0}
    env_kwargs: {kick_rate: 0.1, kick_std_deg_s: 10.0, fin_max_deg: 25.0, fin_rate_deg_s: 60.0, rail_max: 0.25, force_max: 200.0}
    seed_start: 22500
    episodes: 10
    settling: false
    actuators: [both]
    controllers: [lqr, learned]
goal_scenarios: [kicks, pitch15_kicks]
