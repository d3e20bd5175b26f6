r"""Integral-of-error observation: learned agents see the integrals the LQI integrates.

A static feedback of the observation (the LQR, or a network of it) holds a biased fish off
θ = b3 = 0 (docs/trim.md). The LQI removes that offset with integral states on pitch and depth
(:mod:`towfish_env.control.lqi`); :class:`IntegralObservation` gives a learned agent the same
information by appending the running integrals of the two errors to the observation:

    ξ_0 = 0 (at every reset),   ξ_{k+1} = clip(ξ_k + dt · (θ_k, b3_k / l), −ξ_max, ξ_max)

with θ_k and b3_k / l the pitch (obs[1], rad) and depth error (obs[0], depth / hull length)
of the observation the agent acts on at step k, and dt the env's control period (s). The
observation at step k therefore holds ∫_0^{t_k} y dt by the forward-Euler (rectangle) rule, the
LQI's integrator. Clipping is the clamping form of anti-windup (Åström & Hägglund, *Advanced PID
Control*, ISA 2006, §3.5): it keeps ξ bounded where the actuators cannot remove the error (fins
alone cannot hold depth; a fish trimmed outside its limits), so the observation stays inside its
Box and a saturated integral unwinds as soon as the error changes sign.

Observation space: the env's ``Box`` with two entries appended (float32):

| Num | Observation                          | Units        | Bound                      |
|-----|--------------------------------------|--------------|----------------------------|
| n   | ξ_θ = ∫ θ dt                         | rad · s      | ± ``pitch_limit`` (0.5)    |
| n+1 | ξ_b = ∫ b3 / l dt                    | s            | ± ``depth_limit`` (2.0)    |

Defaults: 0.5 rad·s is a 1° pitch error held for 29 s; 2 s is a 0.2 m depth error of the 2 m fish
held for 20 s: the static LQR's steady errors under the documented biases (up to 1.7° and 28 cm,
docs/trim.md) reach them within an episode, smaller ones do not.

The wrapper (training, ``gym.make`` envs) and :class:`IntegralState` (replaying a trained agent on
the raw 9-value observation as a stateful policy, :mod:`towfish_agents.common.trained`) share
:func:`integrate_error`, so both compute the same ξ bit for bit. A config's ``integral_obs:``
section (:class:`towfish_agents.common.config.IntegralObsConfig`) turns it on for ``towfish train``.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np

__all__ = [
    "DEFAULT_DEPTH_LIMIT",
    "DEFAULT_PITCH_LIMIT",
    "ERROR_INDICES",
    "IntegralObservation",
    "IntegralState",
    "check_limit",
    "integrate_error",
]

ERROR_INDICES = (1, 0)
"""Observation indices integrated, in the order appended: pitch θ (rad), depth error b3 / l."""
DEFAULT_PITCH_LIMIT = 0.5
"""Bound on ξ_θ = ∫ θ dt (rad · s)."""
DEFAULT_DEPTH_LIMIT = 2.0
"""Bound on ξ_b = ∫ b3 / l dt (s)."""


def check_limit(name: str, value: Any) -> float:
    """``value`` as a finite float > 0, else a one-line error naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a number > 0, got {type(value).__name__} {value!r}")
    value = float(value)
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name} must be finite and > 0, got {value!r}")
    return value


def integrate_error(xi: np.ndarray, obs: np.ndarray, dt: float, limits: np.ndarray) -> np.ndarray:
    """One forward-Euler step of the error integrals, clamped: ``clip(ξ + dt · obs[..., (1, 0)], −limits, limits)``.

    ``xi`` (..., 2) and ``obs`` (..., n_obs) broadcast row by row; float64 result.
    """
    y = np.asarray(obs, dtype=np.float64)[..., list(ERROR_INDICES)]
    return np.clip(np.asarray(xi, dtype=np.float64) + dt * y, -limits, limits)


class IntegralObservation(gym.Wrapper):
    """Append the clamped integrals of the pitch and depth errors to the observation (module docstring).

    :param env: a TowFish env (observation index 1 pitch, 0 depth error b3 / l; ``env.unwrapped.dt``).
    :param pitch_limit: bound on ∫ θ dt (rad · s), > 0.
    :param depth_limit: bound on ∫ b3 / l dt (s), > 0.

    ``integral`` holds the current ξ (float64, (2,)); it is zeroed by every ``reset``.
    """

    def __init__(
        self, env: gym.Env, pitch_limit: float = DEFAULT_PITCH_LIMIT, depth_limit: float = DEFAULT_DEPTH_LIMIT
    ) -> None:
        limits = np.array([check_limit("pitch_limit", pitch_limit), check_limit("depth_limit", depth_limit)])
        space = env.observation_space
        if not isinstance(space, gym.spaces.Box) or len(space.shape) != 1 or space.shape[0] <= max(ERROR_INDICES):
            raise ValueError(f"IntegralObservation needs a 1-D Box observation with pitch and depth, got {space}")
        dt = check_limit("env.unwrapped.dt", getattr(env.unwrapped, "dt", None))
        super().__init__(env)
        self.limits = limits
        self.dt = dt
        self.observation_space = gym.spaces.Box(
            low=np.concatenate([space.low, -limits]).astype(np.float32),
            high=np.concatenate([space.high, limits]).astype(np.float32),
            dtype=np.float32,
        )
        self.integral = np.zeros(2)
        self._last_obs: np.ndarray | None = None

    def _augment(self, obs: np.ndarray) -> np.ndarray:
        return np.concatenate([np.asarray(obs, dtype=np.float32), self.integral.astype(np.float32)])

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self.integral = np.zeros(2)
        self._last_obs = np.asarray(obs)
        return self._augment(obs), info

    def step(self, action: Any):
        if self._last_obs is None:
            raise RuntimeError("IntegralObservation: call reset() before step()")
        obs, reward, terminated, truncated, info = self.env.step(action)  # a refused action changes nothing here
        self.integral = integrate_error(self.integral, self._last_obs, self.dt, self.limits)
        self._last_obs = np.asarray(obs)
        return self._augment(obs), reward, terminated, truncated, info


class IntegralState:
    """The wrapper's ξ as a policy state: augment raw observations for a network trained on the wrapper.

    ``augment(obs, state, episode_start)`` returns ``(obs with ξ appended, next state)`` for a batch
    (n, n_obs) of raw observations, SB3's recurrent convention: ``state`` is the (n, 2) ξ of the
    previous call (None: a fresh episode), ``episode_start`` zeroes ξ per row.
    """

    def __init__(self, dt: float, pitch_limit: float = DEFAULT_PITCH_LIMIT, depth_limit: float = DEFAULT_DEPTH_LIMIT):
        self.dt = check_limit("dt", dt)
        self.limits = np.array([check_limit("pitch_limit", pitch_limit), check_limit("depth_limit", depth_limit)])

    def augment(
        self, obs: np.ndarray, state: np.ndarray | None, episode_start: np.ndarray | None
    ) -> tuple[np.ndarray, np.ndarray]:
        obs = np.asarray(obs, dtype=np.float32)
        batch = obs.reshape(-1, obs.shape[-1])
        n = batch.shape[0]
        xi = np.zeros((n, 2)) if state is None else np.array(state, dtype=np.float64).reshape(n, 2)
        if episode_start is not None:
            xi[np.asarray(episode_start, dtype=bool).reshape(n)] = 0.0
        augmented = np.concatenate([batch, xi.astype(np.float32)], axis=1)
        return augmented.reshape(*obs.shape[:-1], obs.shape[-1] + 2), integrate_error(xi, batch, self.dt, self.limits)
