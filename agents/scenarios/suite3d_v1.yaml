# towfish evaluation suite for TowFish3D-v0 (the 6-DOF fish), version 1.  Do not edit in place: a change of any
# value below makes results incomparable with published ones; copy to suite3d_v2.yaml and bump `version` instead.
#
# Every scenario runs at each speed of `speeds`. An episode is reset with env.reset(seed=seed,
# options=reset_options); the env is gym.make("TowFish3D-v0", speed=<speed>, actuators=<policy's actuators>,
# **env_kwargs) with its default limits (rudder and stern planes ±25°, 60°/s; rails ±0.25 / ±0.1 m, 200 N).
# A kick is an angular impulse about the body's 1 and 3 axes: it jumps the roll rate p and the yaw rate r by
# independent N(0, kick_std_deg_s) draws, at Poisson times of rate kick_rate.
# Seeds are disjoint from training (seed + rank < 10_000, model selection from 10_000) and from suite_v1
# (20_000-23_000): every seed here is >= 30_000. The same seeds at every speed and for every policy (common
# random numbers), so a comparison of two policies is paired episode by episode.
name: suite3d_v1
version: 1
env_id: TowFish3D-v0
speeds: [0.5, 1.0, 2.0, 3.0]
scenarios:
  - id: kicks3d
    description: "roll and yaw impulses from the straight tow (Poisson 0.1/s, N(0, 10 deg/s) jumps of p and r)"
    reset_options: {initial_yaw_deg: 0.0, initial_roll_deg: 0.0}
    env_kwargs: {kick_rate: 0.1, kick_std_deg_s: 10.0}
    seed_start: 30000
    episodes: 50
    settling: false
    actuators: [all, lateral]
    controllers: [lqr, learned]
  - id: kicks3d_strong
    description: "twice as frequent, twice as strong impulses from the straight tow (Poisson 0.2/s, N(0, 20 deg/s))"
    reset_options: {initial_yaw_deg: 0.0, initial_roll_deg: 0.0}
    env_kwargs: {kick_rate: 0.2, kick_std_deg_s: 20.0}
    seed_start: 31000
    episodes: 50
    settling: false
    actuators: [all, lateral]
    controllers: [lqr, learned]
  - id: yaw10_roll5_kicks3d
    description: "10 deg heading and 5 deg roll at the start, then the kicks of kicks3d"
    reset_options: {initial_yaw_deg: 10.0, initial_roll_deg: 5.0}
    env_kwargs: {kick_rate: 0.1, kick_std_deg_s: 10.0}
    seed_start: 32000
    episodes: 50
    settling: false
    actuators: [all, lateral]
    controllers: [lqr, learned]
  - id: current3d_kicks
    description: "the kicks of kicks3d and a 0.1 m/s cross-current (to starboard) from t = 10 s"
    reset_options: {initial_yaw_deg: 0.0, initial_roll_deg: 0.0}
    env_kwargs: {kick_rate: 0.1, kick_std_deg_s: 10.0, current: 0.1, current_time: 10.0}
    seed_start: 33000
    episodes: 50
    settling: false
    actuators: [all, lateral]
    controllers: [lqr, learned]
# The learned-vs-LQR goal on TowFish3D (docs/towfish3d.md) is measured on these (impulses from the straight tow).
goal_scenarios: [kicks3d, kicks3d_strong]
