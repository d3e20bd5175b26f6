# towfish evaluation suite, version 6: TowFishWaves-v2, the fish at the end of the dynamic
# two-stage tow (docs/waves.md).  Do not edit in place: copy to a new file and bump `version`
# instead (suites v1-v5 are unchanged by this one).
#
# The scenarios, seeds and limits of suite_v4_waves, on TowFishWaves-v2 instead of the superseded
# TowFishWaves-v1. Every scenario runs at each speed of `speeds` in gym.make(env_id, speed=<speed>,
# actuators=<policy's actuators>, **env_kwargs): TowFish-v1's fish on the env's default rig (the
# floated secondary tether behind a depressor body on a primary cable with drag), head seas of the
# given sea-state code (Hs band mean and most probable Tp of SEA_STATE_TABLE), a 10 s build-up of the
# waves. A seed draws the same sea as in suite_v4_waves (v2 draws its sea as v1 does), so the two
# suites meet the same seas; every policy meets the same seas (common random numbers). LQRs and the
# MPC are designed on TowFish-v1's nominal model (the constant-force cable). The fish starts at trim
# (0 deg): the waves (and the kicks) are the disturbance. Seeds >= 40000: disjoint from training
# (< 10_000 + ranks), model selection (10_000...) and suites v1-v3 (20000-32049).
name: suite_v6_waves_v2
version: 6
env_id: TowFishWaves-v2
speeds: [0.5, 3.0]
scenarios:
  - id: ss3
    description: "sea state 3 (Hs 0.88 m, Tp 7.5 s), no kicks, default limits"
    reset_options: {initial_pitch_deg: 0.0}
    env_kwargs: {sea_state: 3, kick_rate: 0.0, fin_max_deg: 25.0, fin_rate_deg_s: 60.0, rail_max: 0.25, force_max: 200.0}
    seed_start: 40000
    episodes: 20
    settling: false
    actuators: [fins, mass, both]
    controllers: [lqr, learned]
  - id: ss4
    description: "sea state 4 (Hs 1.88 m, Tp 8.8 s), no kicks, default limits"
    reset_options: {initial_pitch_deg: 0.0}
    env_kwargs: {sea_state: 4, kick_rate: 0.0, fin_max_deg: 25.0, fin_rate_deg_s: 60.0, rail_max: 0.25, force_max: 200.0}
    seed_start: 41000
    episodes: 20
    settling: false
    actuators: [fins, mass, both]
    controllers: [lqr, learned]
  - id: ss5
    description: "sea state 5 (Hs 3.25 m, Tp 9.7 s), no kicks, default limits"
    reset_options: {initial_pitch_deg: 0.0}
    env_kwargs: {sea_state: 5, kick_rate: 0.0, fin_max_deg: 25.0, fin_rate_deg_s: 60.0, rail_max: 0.25, force_max: 200.0}
    seed_start: 42000
    episodes: 20
    settling: false
    actuators: [fins, mass, both]
    controllers: [lqr, learned]
  - id: ss3_kicks
    description: "sea state 3 and random pitch impulses (Poisson 0.1/s, N(0, 10 deg/s)), default limits"
    reset_options: {initial_pitch_deg: 0.0}
    env_kwargs: {sea_state: 3, kick_rate: 0.1, kick_std_deg_s: 10.0, fin_max_deg: 25.0, fin_rate_deg_s: 60.0, rail_max: 0.25, force_max: 200.0}
    seed_start: 43000
    episodes: 20
    settling: false
    actuators: [fins, mass, both]
    controllers: [lqr, learned]
  - id: ss4_kicks
    description: "sea state 4 and random pitch impulses (Poisson 0.1/s, N(0, 10 deg/s)), default limits"
    reset_options: {initial_pitch_deg: 0.0}
    env_kwargs: {sea_state: 4, kick_rate: 0.1, kick_std_deg_s: 10.0, fin_max_deg: 25.0, fin_rate_deg_s: 60.0, rail_max: 0.25, force_max: 200.0}
    seed_start: 44000
    episodes: 20
    settling: false
    actuators: [fins, mass, both]
    controllers: [lqr, learned]
  - id: ss5_kicks
    description: "sea state 5 and random pitch impulses (Poisson 0.1/s, N(0, 10 deg/s)), default limits"
    reset_options: {initial_pitch_deg: 0.0}
    env_kwargs: {sea_state: 5, kick_rate: 0.1, kick_std_deg_s: 10.0, fin_max_deg: 25.0, fin_rate_deg_s: 60.0, rail_max: 0.25, force_max: 200.0}
    seed_start: 45000
    episodes: 20
    settling: false
    actuators: [fins, mass, both]
    controllers: [lqr, learned]
goal_scenarios: [ss5, ss5_kicks]
