"""Residual policy learning on top of the LQR (Silver et al. 2018; Johannink et al. 2019).

The agent does not replace the LQR, it corrects it: the env receives

    a = clip(a_lqr(obs) + scale * a_rl, -1, 1)

where ``a_lqr`` is :class:`towfish_env.control.lqr.LQRPolicy` (TowFish3D-v0:
:class:`towfish_env.models.towfish3d.LQR3DPolicy`) on the raw observation and ``a_rl`` in
[-1, 1] the agent's action. ``scale`` (the residual's reach) is a number, one per action channel, or
a :class:`SpeedScale`: per channel, piecewise linear in the speed the observation carries, so a
multi-speed agent can have a wide reach where the expert needs it (the mass force after a kick at
3 m/s) and a narrow one, with finer resolution, where it does not (0.5 m/s).

A residual near zero *is* the LQR, so training starts at the LQR's cost J and RL only has to
learn what the linear design misses (fin saturation and rate limits,
rail stops, the nonlinear hydrodynamics). Observations and rewards are unchanged: the reward is
still the −J integrand, so the learned policy is judged on the same metric as the LQR.

:class:`ResidualVecEnv` wraps any SB3 ``VecEnv`` (the batched TowFish adapter or a
``DummyVecEnv``) below ``VecNormalize``, so the LQR sees raw observations and the network the
normalized ones, exactly as :func:`towfish_agents.common.trained.load_trained` replays it.

A stateful base (``stateful = True``: the LQI of ``variant: integral[-aw]``, SB3's recurrent
``predict(obs, state, episode_start)``) keeps its state per env: the wrapper passes the state the
previous call returned and flags the first step of every episode (after ``reset()`` and wherever a
``done`` ended one), so the integrators step with the env and restart at zero with each episode,
in every ``VecEnv`` (``DummyVecEnv``, the batched TowFish adapters: each signals its ends by ``dones``).
"""

from __future__ import annotations

import bisect
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvObs, VecEnvStepReturn

__all__ = [
    "ResidualVecEnv",
    "SpeedScale",
    "base_controller",
    "reach_at",
    "residual_action",
    "residual_scale",
    "wrap_residual",
    "zero_action_layer",
]


def base_controller(
    env_kwargs: dict[str, Any], controller: str = "lqr", variant: str | None = None, env_id: str = "TowFish-v0"
):
    """The fixed controller for envs built with ``gym.make(env_id, **env_kwargs)``.

    ``lqr`` (TowFish-v0's model): the LQR is designed for that env's physical parameters, actuator limits,
    actuator set and control period (the same design ``towfish evaluate`` uses for
    ``lqr:<actuators>:<variant>`` at the default 0.1 s); ``variant`` ``integral`` or ``integral-aw`` gives
    :class:`towfish_env.control.lqi.LQIPolicy` (a stateful controller: :class:`ResidualVecEnv`).
    ``lqr3d`` (``env_id`` TowFish3D-v0):
    :class:`towfish_env.models.towfish3d.LQR3DPolicy` on the env's actuator set, parameters and limits,
    ``variant`` None (the independent lateral and longitudinal LQRs) or ``"coupled"`` (the full-state LQR),
    as ``towfish evaluate`` builds ``lqr3d:<actuators>[:coupled]``.
    """
    if controller == "lqr3d":
        return _lqr3d_controller(env_kwargs, variant, env_id)
    if controller != "lqr":
        raise ValueError(f"residual controller {controller!r} is not allowed; choose 'lqr' or 'lqr3d'")
    if env_id != "TowFish-v0":
        raise ValueError(f"residual controller 'lqr' is designed on TowFish-v0's model, not {env_id}; use 'lqr3d'")
    from towfish_env.control.lqi import VARIANTS as LQI_VARIANTS
    from towfish_env.control.lqi import LQIPolicy
    from towfish_env.control.lqr import DEFAULT_VARIANT, LQRPolicy
    from towfish_env.envs.towfish_v0 import TowFishEnv

    env = TowFishEnv(**env_kwargs)  # the env resolves flat / nested parameter forms and checks them
    try:
        if variant in LQI_VARIANTS:
            return LQIPolicy(
                env.actuators, anti_windup=LQI_VARIANTS[variant], params=env.params, limits=env.limits, dt=env.dt
            )
        return LQRPolicy(
            actuators=env.actuators,
            variant=variant or DEFAULT_VARIANT,
            params=env.params,
            limits=env.limits,
            dt=env.dt,
        )
    finally:
        env.close()


def _lqr3d_controller(env_kwargs: dict[str, Any], variant: str | None, env_id: str):
    if env_id != "TowFish3D-v0":
        raise ValueError(f"residual controller 'lqr3d' drives TowFish3D-v0 only, not {env_id}; use 'lqr'")
    if variant not in (None, "coupled"):
        raise ValueError(f"lqr3d's variant must be None or 'coupled' (the full-state LQR), got {variant!r}")
    from towfish_env.envs.towfish3d_v0 import TowFish3DEnv
    from towfish_env.models.towfish3d import LQR3DPolicy

    env = TowFish3DEnv(**env_kwargs)  # checks the arguments, resolves the actuator set's defaults
    try:
        return LQR3DPolicy(env.actuators, coupled=variant == "coupled", params=env.params, limits=env.limits)
    finally:
        env.close()


class SpeedScale:
    """A residual reach that depends on the speed: per action channel, linear in V̄ between knots, constant
    outside them (``np.interp``).

    :param knots: speed (m/s) -> reach, a number (every channel) or one entry per channel; at least two knots,
        speeds distinct, reaches > 0.
    :param n_actions: the number of action channels.
    :param env_id: the env whose observation carries the speed (decoded by its model,
        :func:`towfish_env.models.base.model_for_env`; TowFish-v0: V̄ = 1.75 + 1.25 · obs[8]).
    """

    def __init__(self, knots: dict[Any, Any], n_actions: int, env_id: str = "TowFish-v0") -> None:
        from towfish_env.models.base import model_for_env

        if not isinstance(knots, dict) or len(knots) < 2:
            raise ValueError(
                f"a speed-dependent residual scale needs at least two knots {{speed: scale}}, got {knots!r}"
            )
        try:
            speeds = np.array([float(v) for v in knots], dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(
                f"speed-dependent residual scale: knot speeds must be numbers, got {list(knots)!r}"
            ) from None
        if not np.all(np.isfinite(speeds)) or np.unique(speeds).size != speeds.size:
            raise ValueError(
                f"speed-dependent residual scale: knot speeds must be finite and distinct, got {list(knots)!r}"
            )
        rows = [
            np.broadcast_to(np.asarray(residual_scale(s, n_actions), dtype=np.float64), (n_actions,))
            for s in knots.values()
        ]
        order = np.argsort(speeds)
        self.speeds = speeds[order]
        self.values = np.asarray(rows)[order]
        self._slopes = np.diff(self.values, axis=0) / np.diff(self.speeds)[:, None]
        self._knots = [float(v) for v in self.speeds]
        self.env_id = env_id
        self.speed_index, self._offset, self._gain, self._range = _speed_entry(model_for_env(env_id))

    def __call__(self, speed: Any) -> np.ndarray:
        """The reach at ``speed`` (m/s): (n_actions,) for a number, (n, n_actions) for n speeds (per channel
        ``np.interp(speed, speeds, values[:, c])``, in one pass for every channel)."""
        v = np.clip(np.asarray(speed, dtype=np.float64), self.speeds[0], self.speeds[-1])
        k = np.clip(np.searchsorted(self.speeds, v, side="right") - 1, 0, self.speeds.size - 2)
        return self.values[k] + (v - self.speeds[k])[..., None] * self._slopes[k]

    def at_obs(self, obs: np.ndarray) -> np.ndarray:
        """The reach for raw observation(s) of ``env_id``: (n_actions,) for one, (n, n_actions) for a batch."""
        obs = np.asarray(obs)
        if obs.ndim == 1:  # one control step: in Python floats (numpy's per-call overhead is most of the cost)
            v = min(max(self._offset + self._gain * float(obs[self.speed_index]), self._range[0]), self._range[1])
            v = min(max(v, self._knots[0]), self._knots[-1])
            k = min(max(bisect.bisect_right(self._knots, v) - 1, 0), len(self._knots) - 2)
            return self.values[k] + (v - self._knots[k]) * self._slopes[k]
        speed = np.clip(self._offset + self._gain * obs[..., self.speed_index].astype(np.float64), *self._range)
        return self(speed)

    def to_config(self) -> dict[float, list[float]]:
        """The ``residual.scale`` mapping of this reach (speed -> one entry per channel)."""
        return {float(v): [float(x) for x in row] for v, row in zip(self.speeds, self.values, strict=True)}

    def __eq__(self, other: object) -> bool:
        return (
            isinstance(other, SpeedScale)
            and self.env_id == other.env_id
            and np.array_equal(self.speeds, other.speeds)
            and np.array_equal(self.values, other.values)
        )

    def __repr__(self) -> str:
        return f"SpeedScale({self.to_config()!r}, env_id={self.env_id!r})"


def _speed_entry(model: Any) -> tuple[int, float, float, tuple[float, float]]:
    """Where ``model``'s observation carries the speed: (index, offset, gain, speed range) with
    V̄ = clip(offset + gain · obs[index], range), read off its ``decode_obs`` once (a one-line ValueError for a
    model whose speed is not one observation entry, linearly)."""
    params, limits = model.default_params(), model.default_limits()
    n_obs = int(model.n_obs)

    def speed(obs: np.ndarray) -> np.ndarray:
        return np.asarray(model.decode_obs(params, limits, obs).speed, dtype=np.float64)

    zero = speed(np.zeros((1, n_obs)))[0]
    probes = speed(0.25 * np.eye(n_obs)) - zero
    moved = np.flatnonzero(np.abs(probes) > 1e-12)
    if moved.size != 1:
        raise ValueError(f"a speed-dependent residual scale needs the speed in one observation entry of {model.name}")
    i = int(moved[0])
    gain = float(probes[i]) / 0.25
    lo, hi = (
        speed(np.full((1, n_obs), -1e6) * np.eye(n_obs)[i])[0],
        speed(np.full((1, n_obs), 1e6) * np.eye(n_obs)[i])[0],
    )
    check = np.linspace(-0.9, 0.9, 7)[:, None] * np.eye(n_obs)[i]
    if not np.allclose(speed(check), np.clip(zero + gain * check[:, i], min(lo, hi), max(lo, hi)), atol=1e-9):
        raise ValueError(
            f"a speed-dependent residual scale needs the speed linear in one observation entry of {model.name}"
        )
    return i, float(zero), gain, (float(min(lo, hi)), float(max(lo, hi)))


def residual_scale(scale: Any, n_actions: int, env_id: str = "TowFish-v0") -> float | np.ndarray | SpeedScale:
    """``scale`` as the residual wrapper applies it: a float (every action channel), for a list of
    ``n_actions`` entries (one per action channel, e.g. ``[fin, mass]`` for actuators ``both``) an array, for a
    mapping speed -> such a reach a :class:`SpeedScale` on ``env_id``'s observation; a one-line ValueError for a
    wrong length or an entry that is not > 0."""
    if isinstance(scale, SpeedScale):
        if scale.values.shape[1] != n_actions:
            raise ValueError(f"residual scale has {scale.values.shape[1]} channels, the action {n_actions}")
        return scale
    if isinstance(scale, dict):
        return SpeedScale(scale, n_actions, env_id)
    if np.ndim(scale) == 0:
        if not float(scale) > 0:
            raise ValueError(f"residual scale must be > 0, got {scale!r}")
        return float(scale)
    values = np.asarray(scale, dtype=np.float64).ravel()
    if values.size != n_actions:
        raise ValueError(
            f"residual scale must be a number or a list of {n_actions} entries (one per action channel), "
            f"got {list(scale)!r}"
        )
    if not np.all(values > 0):
        raise ValueError(f"residual scale entries must be > 0, got {list(scale)!r}")
    return values


def reach_at(scale: float | np.ndarray | SpeedScale, obs: np.ndarray | None) -> float | np.ndarray:
    """The reach :func:`residual_action` applies for raw observation(s) ``obs`` (the base controller's):
    ``scale`` itself unless it is a :class:`SpeedScale`, which needs ``obs`` (a one-line TypeError without)."""
    if not isinstance(scale, SpeedScale):
        return scale
    if obs is None:
        raise TypeError("a speed-dependent residual scale needs the observation (obs=) to read the speed from")
    return scale.at_obs(obs)


def residual_action(
    base_action: np.ndarray,
    rl_action: np.ndarray,
    scale: float | np.ndarray | SpeedScale,
    obs: np.ndarray | None = None,
) -> np.ndarray:
    """``clip(base + scale * clip(rl, -1, 1), -1, 1)`` as float32 (the env action); ``scale`` a float, one
    entry per action channel, or a :class:`SpeedScale` evaluated at the speed of the raw observation(s) ``obs``
    (:func:`residual_scale`)."""
    rl = np.clip(np.asarray(rl_action, dtype=np.float64), -1.0, 1.0)
    reach = reach_at(scale, obs)
    return np.clip(np.asarray(base_action, dtype=np.float64) + reach * rl, -1.0, 1.0).astype(np.float32)


class ResidualVecEnv(VecEnvWrapper):
    """Send ``clip(a_base(obs) + scale * action, -1, 1)`` to ``venv``; obs and rewards pass through.

    :param venv: the raw (un-normalized) TowFish ``VecEnv``.
    :param base: a controller with SB3's batched ``predict(obs) -> (actions, state)`` on raw
        observations (:func:`base_controller`).
    :param scale: the residual's authority, as a fraction of the full action range: a number, a list
        with one entry per action channel, or a mapping speed -> reach (:func:`residual_scale`).
    :param base_obs: the controller sees the first ``base_obs`` observation entries (None: all), e.g. the
        env's own observation without the integrals :mod:`towfish_agents.common.integral_obs` appends.

    ``last_base_action`` holds the controller's part of the last action sent (for diagnostics); for a
    stateful base ``base_state`` the state its last call returned (one row per env; None before it).
    """

    def __init__(
        self, venv: VecEnv, base: Any, scale: Any, base_obs: int | None = None, env_id: str = "TowFish-v0"
    ) -> None:
        scale = residual_scale(scale, int(np.prod(venv.action_space.shape)), env_id)
        n_obs = venv.observation_space.shape[0]
        if base_obs is not None and not 1 <= base_obs <= n_obs:
            raise ValueError(f"base_obs must be in [1, {n_obs}] (the observation's length), got {base_obs!r}")
        super().__init__(venv)
        self.base = base
        self.base_obs = base_obs
        self.scale = scale
        self.stateful = bool(getattr(base, "stateful", False))
        self._obs: np.ndarray | None = None
        self._episode_start = np.ones(self.num_envs, dtype=bool)
        self.base_state: np.ndarray | None = None
        self.last_base_action: np.ndarray | None = None

    def reset(self) -> VecEnvObs:
        self._obs = self.venv.reset()
        self._episode_start = np.ones(self.num_envs, dtype=bool)  # every env starts an episode
        self.base_state = None
        return self._obs

    def step_async(self, actions: np.ndarray) -> None:
        if self._obs is None:
            raise RuntimeError("ResidualVecEnv: call reset() before step()")
        obs = self._obs if self.base_obs is None else self._obs[..., : self.base_obs]
        if self.stateful:
            self.last_base_action, state = self.base.predict(
                obs, state=self.base_state, episode_start=self._episode_start
            )
            self.base_state = np.asarray(state, dtype=np.float64).reshape(self.num_envs, -1)
            self._episode_start = np.zeros(self.num_envs, dtype=bool)
        else:
            self.last_base_action, _ = self.base.predict(obs)
        self.venv.step_async(residual_action(self.last_base_action, actions, self.scale, obs))

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, dones, infos = self.venv.step_wait()
        # After an episode end SB3 VecEnvs return the next episode's first observation: the one
        # the next action responds to, the first of an episode (a stateful base restarts there).
        self._obs = obs
        self._episode_start = np.asarray(dones, dtype=bool).reshape(self.num_envs).copy()
        return obs, rewards, dones, infos


def wrap_residual(
    venv: VecEnv, residual: Any, env_kwargs: dict[str, Any], env_id: str = "TowFish-v0", base_obs: int | None = None
) -> VecEnv:
    """``venv`` wrapped in :class:`ResidualVecEnv` as a config's ``residual`` section asks (None: unchanged);
    ``env_id`` / ``env_kwargs``: the nominal env the base controller is designed on (``TrainConfig.nominal_env``);
    ``base_obs``: how many leading observation entries the base controller sees (None: all)."""
    if residual is None:
        return venv
    base = base_controller(env_kwargs, residual.controller, residual.variant, env_id)
    return ResidualVecEnv(venv, base, residual.scale, base_obs=base_obs, env_id=env_id)


def zero_action_layer(model: Any) -> None:
    """Zero the weights and bias of ``model``'s action layer (PPO: ``policy.action_net``; SAC: ``actor.mu``).

    The deterministic action is then 0 for every observation, so a residual agent starts at its base controller
    exactly; the layer's gradient is not zero (its inputs are the hidden features), so it learns from the first
    update. The exploration noise (``log_std``, gSDE) is left as configured.
    """
    import torch

    layer = getattr(model.policy, "action_net", None)
    if layer is None:
        layer = getattr(getattr(model, "actor", None), "mu", None)
    if not isinstance(layer, torch.nn.Linear):
        raise TypeError(f"zero_init: {type(model).__name__} has no linear action layer (policy.action_net / actor.mu)")
    with torch.no_grad():
        layer.weight.zero_()
        layer.bias.zero_()
