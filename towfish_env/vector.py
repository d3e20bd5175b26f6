r"""``TowFishVectorEnv``: N tow-fish stepped at once by one compiled call.

``gym.make_vec("TowFish-v0", num_envs=N, vectorization_mode="vector_entry_point")`` returns it.
It is N :class:`~towfish_env.towfish.TowFishEnv` (with ``gym.make``'s time limit) in one object:
the same kernel (:mod:`towfish_env.env_kernel` around :func:`towfish_env.dynamics.step_batch`),
the same limits, kicks, rewards, observations and info, the same autoreset as gymnasium's
``SyncVectorEnv`` (``NEXT_STEP`` by default, like ``CartPoleVectorEnv``; ``SAME_STEP`` on
request) and the same seeding: env i owns the random stream of a single env reset with
``seed + i`` and consumes it draw for draw as that env would. ``tests/test_vector.py`` checks
that it reproduces ``SyncVectorEnv`` of N single envs step for step.
"""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from towfish_env import MAX_EPISODE_STEPS, dynamics, env_kernel
from towfish_env.env_kernel import (
    C_DELTA_CMD_DEG,
    C_DELTA_DEG,
    C_FIN_SAT,
    C_FORCE_SAT,
    C_HIT,
    C_INFO_COST,
    C_KICKS,
    C_NONFINITE,
    C_RATE_LIMITED,
    C_REWARD,
    C_TERMINATED,
    C_THETA_DEG,
    C_U_MBAR,
    C_VBAR,
)
from towfish_env.parameters import SPEED_RANGE, _check_range
from towfish_env.towfish import TowFishEnv

_BUFFER = 256  # raw 64-bit outputs prefetched per env stream
_RESERVE = 64  # refill a stream before a step when fewer remain (a step uses 1 or 2)
_PARALLEL_FROM = 64  # fewer rows than this run serially even with parallel=True (launch cost)
_TWO_POW_M53 = 1.0 / 9007199254740992.0

# info key -> (work column, kind): the keys and types TowFishEnv's info has.
_INFO_COLUMNS = {
    "speed": (C_VBAR, float),
    "theta_deg": (C_THETA_DEG, float),
    "depth_m": (0, float),
    "r1_m": (5, float),
    "delta_s_deg": (C_DELTA_DEG, float),
    "delta_s_cmd_deg": (C_DELTA_CMD_DEG, float),
    "u_mbar_N": (C_U_MBAR, float),
    "fin_saturated": (C_FIN_SAT, bool),
    "fin_rate_limited": (C_RATE_LIMITED, bool),
    "force_saturated": (C_FORCE_SAT, bool),
    "rail_stop": (C_HIT, bool),
    "cost": (C_INFO_COST, float),
    "kicks": (C_KICKS, int),
}


class TowFishVectorEnv(VectorEnv):
    """N tow-fish in lock-step, natively batched (see the module docstring).

    Takes every keyword of :class:`~towfish_env.towfish.TowFishEnv` (``speed``, ``actuators``,
    ``params``, ``limits``, ``disturbances``, flat physical fields, ...) plus:

    * ``num_envs``: N.
    * ``max_episode_steps``: truncation, as ``gym.make``'s ``TimeLimit`` (600, the registration's
      value; ``None`` for none).
    * ``autoreset_mode``: ``AutoresetMode.NEXT_STEP`` (default: the step after a done returns
      the reset observation, reward 0 and ignores the action) or ``SAME_STEP`` (the done step
      returns the reset observation; the final one is in ``info["final_obs"]``).
    * ``parallel``: split the rows over numba's threads (``numba.set_num_threads`` /
      ``NUMBA_NUM_THREADS``). Off by default: it pays only on idle cores (on a 2-core machine
      with one core busy it halves the throughput, see README "Performance"). Results are
      identical to the last bit either way.

    Observations are (N, 9) float32, rewards (N,) float64, info a dict of (N,) arrays with
    ``_key`` masks, as ``SyncVectorEnv`` returns them. ``states`` is a read-only (N, 7) view
    of the physical states.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10, "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int = 1,
        max_episode_steps: int | None = MAX_EPISODE_STEPS,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        render_mode: str | None = None,
        parallel: bool = False,
        **env_kwargs: Any,
    ) -> None:
        if not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs={num_envs!r} must be an integer >= 1")
        if max_episode_steps is not None:
            _check_range("max_episode_steps", float(max_episode_steps), 1, 1e12)
        mode = AutoresetMode(autoreset_mode)
        if mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
            raise ValueError(f"autoreset_mode={mode.value!r} is not supported; use 'NextStep' or 'SameStep'")
        # One single env validates the arguments and derives every constant: no second copy.
        self.template = TowFishEnv(render_mode=render_mode, **env_kwargs)
        lam = self.template.disturbances.kick_rate * self.template.dt
        if lam >= 10.0:
            raise ValueError(f"kick_rate * dt = {lam} must be < 10 in TowFishVectorEnv (NumPy switches algorithm)")

        self.num_envs = int(num_envs)
        self.max_episode_steps = None if max_episode_steps is None else int(max_episode_steps)
        self.autoreset_mode = mode
        self.metadata = {**type(self).metadata, "autoreset_mode": mode}
        self.render_mode = render_mode
        self.single_observation_space = self.template.observation_space
        self.single_action_space = self.template.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        for name in ("params", "limits", "disturbances", "speed_range", "actuators", "dt", "n_substeps"):
            setattr(self, name, getattr(self.template, name))
        self.initial_pitch_deg = self.template.initial_pitch_deg

        n = self.num_envs
        self.parallel = bool(parallel)
        self._cfg = self.template._cfg
        self._n_act = self.single_action_space.shape[0]
        self._work = np.zeros((n, env_kernel.N_COLS))
        self._obs = np.zeros((n, env_kernel.N_OBS), dtype=np.float32)
        self._steps = np.zeros(n, dtype=np.int64)
        self._done = np.zeros(n, dtype=bool)  # NEXT_STEP: reset these at the next step
        self._all = np.ones(n, dtype=bool)
        self._status = np.zeros(n, dtype=np.int8)
        self._raw = np.zeros((n, _BUFFER), dtype=np.uint64)
        self._cursor = np.full(n, _BUFFER, dtype=np.int64)
        self._rngs: list[np.random.Generator | None] = [None] * n
        self._figs: list[Any] = [None] * n
        self._ready = np.zeros(n, dtype=bool)  # reset at least once

    # ------------------------------------------------------------------------------------------
    @property
    def states(self) -> np.ndarray:
        """Physical states x (N, 7), read-only view."""
        view = self._work[:, : dynamics.N_STATE]
        view.flags.writeable = False
        return view

    @property
    def speeds(self) -> np.ndarray:
        """Nominal speeds V̄ (N,) of the current episodes (copy)."""
        return self._work[:, C_VBAR].copy()

    @property
    def np_randoms(self) -> list[np.random.Generator | None]:
        """Per-env generators (their bit generators run ahead of the envs by a prefetch buffer)."""
        return list(self._rngs)

    # ---- random streams ----------------------------------------------------------------------
    def _seed(self, rows: np.ndarray, seeds: list[int | None]) -> None:
        for e in rows:
            s = seeds[e]
            if s is not None or self._rngs[e] is None:
                self._rngs[e], _ = seeding.np_random(s)
                self._cursor[e] = _BUFFER  # drop what was prefetched from the old stream

    def _refill(self, rows: np.ndarray) -> None:
        """Move the unread tail of each row's buffer to the front and top it up from its stream."""
        raw, cursor = self._raw, self._cursor
        for e in rows:
            c = int(cursor[e])
            if c == 0:
                continue
            keep = _BUFFER - c
            if keep:
                raw[e, :keep] = raw[e, c:]
            raw[e, keep:] = self._rngs[e].bit_generator.random_raw(c)
            cursor[e] = 0

    def _ensure_reserve(self) -> None:
        low = self._cursor > _BUFFER - _RESERVE
        if low.any():
            self._refill(np.flatnonzero(low))

    def _uniform(self, rows: np.ndarray, lo: float, hi: float) -> np.ndarray:
        """``Generator.uniform(lo, hi)`` drawn once from each row's stream (NumPy: lo + (hi − lo) u)."""
        empty = self._cursor[rows] >= _BUFFER
        if empty.any():
            self._refill(rows[empty])
        c = self._cursor[rows]
        u = (self._raw[rows, c] >> np.uint64(11)).astype(np.float64) * _TWO_POW_M53
        self._cursor[rows] = c + 1
        return lo + (hi - lo) * u

    # ---- reset ---------------------------------------------------------------------------------
    def _reset_rows(self, rows: np.ndarray, options: dict[str, Any]) -> None:
        """Reset ``rows`` as TowFishEnv.reset does, drawing from each row's stream in its order."""
        m = rows.shape[0]
        if m == 0:
            return
        self._ensure_reserve()
        lo, hi = self.speed_range
        if "speed" in options:
            speeds = np.full(m, float(options["speed"]))
        elif lo == hi:
            speeds = np.full(m, lo)
        else:
            speeds = self._uniform(rows, lo, hi)
        x0 = np.zeros((m, dynamics.N_STATE))
        if "state" in options:
            x0[:] = np.asarray(options["state"], dtype=float)
        elif "initial_pitch_deg" in options:
            x0[:, 1] = float(options["initial_pitch_deg"]) * env_kernel.DEG2RAD
        else:
            bound = self.initial_pitch_deg
            x0[:, 1] = self._uniform(rows, -bound, bound) * env_kernel.DEG2RAD
        # The tow force exactly as TowFishEnv computes it (Python's ** differs from x*x in the last bit).
        unique, inverse = np.unique(speeds, return_inverse=True)
        fbars = np.array([self.params.tow_force(float(v)) for v in unique])[inverse]
        env_kernel.reset_rows(self._work, self._obs, self._cfg, rows.astype(np.int64), speeds, fbars, x0)
        self._steps[rows] = 0
        self._done[rows] = False

    def _check_options(self, options: dict[str, Any]) -> None:
        unknown = set(options) - {"speed", "initial_pitch_deg", "state"}
        if unknown:
            raise ValueError(f"reset options {sorted(unknown)} are unknown; allowed: speed, initial_pitch_deg, state")
        if "speed" in options:
            _check_range("options['speed']", float(options["speed"]), *SPEED_RANGE)
        if "state" in options:
            x0 = np.asarray(options["state"], dtype=float)
            if x0.shape != (7,) or not np.all(np.isfinite(x0)):
                raise ValueError(f"options['state'] must be 7 finite values {dynamics.STATE_NAMES}, got {x0!r}")
            rail = self.limits.rail_max
            if rail is not None and abs(x0[5]) > rail:
                raise ValueError(f"options['state'][5] (r1={x0[5]}) is outside the rail stops ±{rail} m")
        elif "initial_pitch_deg" in options:
            bound = math.degrees(self.template.pitch_fail)
            _check_range("options['initial_pitch_deg']", float(options["initial_pitch_deg"]), -bound, bound)

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset all envs (or ``options["reset_mask"]``); ``seed`` int → env i gets ``seed + i``."""
        n = self.num_envs
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if mask is None:
            mask = self._all
        elif not isinstance(mask, np.ndarray) or mask.shape != (n,) or mask.dtype != np.bool_ or not mask.any():
            raise ValueError(f"options['reset_mask'] must be a bool array of shape ({n},) with a True, got {mask!r}")
        self._check_options(options)
        if seed is None:
            seeds: list[int | None] = [None] * n
        elif isinstance(seed, (int, np.integer)):
            super().reset(seed=int(seed))
            seeds = [int(seed) + i for i in range(n)]
        else:
            seeds = list(seed)
            if len(seeds) != n:
                raise ValueError(f"seed list must have num_envs={n} entries, got {len(seeds)}")
        rows = np.flatnonzero(mask)
        self._seed(rows, seeds)
        self._reset_rows(rows, options)
        self._ready[rows] = True
        high = self.single_observation_space.high
        if "state" in options and np.any(np.abs(self._obs[rows]) > high):
            raise ValueError(
                f"options['state'] {list(options['state'])} is outside the safe envelope "
                f"(nondimensional bounds ±{high.tolist()})"
            )
        if self.render_mode == "rgb_array":
            self._close_figures(rows)
        return self._obs.copy(), self._infos(rows, None)

    # ---- step ----------------------------------------------------------------------------------
    def _advance(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Step every env that is not autoresetting; returns (stepped, reset, terminated, truncated)."""
        if not self._ready.all():
            raise RuntimeError("call reset() before step() (every env must have been reset once)")
        a = actions
        if type(a) is not np.ndarray or a.dtype.char not in "fd":
            a = np.asarray(actions, dtype=float)
        if a.shape != self.action_space.shape:
            raise ValueError(f"actions must have shape {self.action_space.shape}, got {np.shape(actions)}")
        flat = np.ascontiguousarray(a).reshape(-1)
        self._ensure_reserve()
        if self.autoreset_mode == AutoresetMode.NEXT_STEP and self._done.any():
            resetting = self._done.copy()
            stepping = ~resetting
            self._reset_rows(np.flatnonzero(resetting), {})
        else:
            resetting = None
            stepping = self._all
        short = self._step_kernel(flat, stepping)
        if short < 0:
            e = -short - 1
            raise ValueError(f"actions[{e}] contains NaN or inf: {a[e]!r}")
        while short > 0:  # a stream ran out mid-step (rare): refill it and step those envs again
            redo = self._status.astype(bool)
            self._refill(np.flatnonzero(redo))
            short = self._step_kernel(flat, redo)
        steps = self._steps
        steps[stepping] += 1
        terminated = self._work[:, C_TERMINATED] != 0.0
        if self.max_episode_steps is None:
            truncated = np.zeros(self.num_envs, dtype=bool)
        else:
            truncated = steps >= self.max_episode_steps
        if resetting is not None:
            terminated &= stepping
            truncated &= stepping
        return stepping, resetting, terminated, truncated

    def _step_kernel(self, flat_actions: np.ndarray, stepping: np.ndarray) -> int:
        args = (
            self._work,
            self._obs,
            flat_actions,
            self._cfg,
            self._raw,
            self._cursor,
            stepping,
            self._status,
            env_kernel.ZIGGURAT_K,
            env_kernel.ZIGGURAT_WF,
        )
        if self.parallel and self.num_envs >= _PARALLEL_FROM:
            return env_kernel.step_vector_parallel(*args, numba.get_num_threads())
        return env_kernel.step_vector(*args)

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step all envs with ``actions`` (N, n_act) in [-1, 1]."""
        _, resetting, terminated, truncated = self._advance(actions)
        rewards = self._work[:, C_REWARD].copy()
        done = terminated | truncated
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            if resetting is not None:
                rewards[resetting] = 0.0
            self._done = done
            return self._obs.copy(), rewards, terminated, truncated, self._infos(self._all, terminated)
        infos: dict[str, Any] = {}
        if done.any():
            rows = np.flatnonzero(done)
            final_obs = np.full(self.num_envs, None, dtype=object)
            for e in rows:
                final_obs[e] = self._obs[e].copy()
            infos["final_obs"], infos["_final_obs"] = final_obs, done.copy()
            infos["final_info"], infos["_final_info"] = self._infos(rows, terminated), done.copy()
            self._reset_rows(rows, {})
        infos.update(self._infos(self._all, None))  # done envs were reset: their info is the reset info
        return self._obs.copy(), rewards, terminated, truncated, infos

    def step_same(
        self, actions: np.ndarray, info_keys: tuple[str, ...] = ()
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``SAME_STEP`` step without the info dict, for the SB3 adapter (N info dicts per step
        would cost more than the physics at large N).

        Returns (obs, rewards, terminated, truncated, final_obs, values): ``final_obs`` (N, 9)
        holds the last observation of the envs that finished (rows where ``terminated |
        truncated``), whose row of ``obs`` is already the reset observation; ``values`` (N, k)
        holds the step's info values of ``info_keys`` (before any reset), as float64.
        """
        if self.autoreset_mode != AutoresetMode.SAME_STEP:
            raise RuntimeError("step_same() needs autoreset_mode=SAME_STEP")
        _, _, terminated, truncated = self._advance(actions)
        rewards = self._work[:, C_REWARD].copy()
        values = self._work[:, [_INFO_COLUMNS[k][0] for k in info_keys]]
        done = terminated | truncated
        final_obs = self._obs.copy()
        if done.any():
            self._reset_rows(np.flatnonzero(done), {})
        return self._obs.copy(), rewards, terminated, truncated, final_obs, values

    def _infos(self, rows: np.ndarray, terminated: np.ndarray | None) -> dict[str, Any]:
        """SyncVectorEnv-style info: per key an (N,) array and its ``_key`` mask (``rows`` set)."""
        n = self.num_envs
        full = rows is self._all
        mask = self._all.copy() if full else np.zeros(n, dtype=bool)
        if not full:
            mask[rows] = True
        infos: dict[str, Any] = {}
        for key, (col, kind) in _INFO_COLUMNS.items():
            values = self._work[:, col]
            if kind is bool:
                array = values != 0.0
            elif kind is int:
                array = values.astype(np.int64)
            else:
                array = values.copy()
            if not full:
                array[~mask] = 0
            infos[key], infos[f"_{key}"] = array, mask.copy()
        if terminated is not None:
            failed = terminated & mask
            if failed.any():
                failure = np.full(n, None, dtype=object)
                nonfinite = self._work[:, C_NONFINITE] != 0.0
                for e in np.flatnonzero(failed):
                    failure[e] = "non-finite state" if nonfinite[e] else "left the safe envelope"
                infos["failure"], infos["_failure"] = failure, failed
        return infos

    # ---- rendering -----------------------------------------------------------------------------
    def render(self) -> tuple[np.ndarray, ...] | None:
        """One RGB frame per env (``render_mode="rgb_array"``), as ``SyncVectorEnv.render``."""
        if self.render_mode is None:
            from gymnasium import logger

            logger.warn('render() called without render_mode; use gym.make_vec(..., render_mode="rgb_array")')
            return None
        from towfish_env.rendering import draw_towfish

        frames = []
        for e in range(self.num_envs):
            row = self._work[e]
            self._figs[e], frame = draw_towfish(
                self._figs[e], self.params, row[: dynamics.N_STATE], row[env_kernel.C_DELTA], row[C_VBAR], self.limits
            )
            frames.append(frame)
        return tuple(frames)

    def _close_figures(self, rows: Any = None) -> None:
        rows = range(self.num_envs) if rows is None else rows
        for e in rows:
            if self._figs[e] is not None:
                import matplotlib.pyplot as plt

                plt.close(self._figs[e])
                self._figs[e] = None

    def close_extras(self, **kwargs: Any) -> None:
        """Close the render figures."""
        self._close_figures()
        self.template.close()
