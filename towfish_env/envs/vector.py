r"""``TowFishVectorEnv``: N tow-fish stepped at once by one compiled call.

``gym.make_vec("TowFish-v0", num_envs=N, vectorization_mode="vector_entry_point")`` returns it.
It is N :class:`~towfish_env.envs.towfish_v0.TowFishEnv` (with ``gym.make``'s time limit) in one object:
the same kernel (:mod:`towfish_env.envs.env_kernel` around :func:`towfish_env.physics.dynamics.step_batch`),
the same limits, kicks, rewards, observations and info, the same autoreset as gymnasium's
``SyncVectorEnv`` (``NEXT_STEP`` by default, like ``CartPoleVectorEnv``; ``SAME_STEP`` and
``DISABLED`` on request) and the same seeding: env i owns the ``Generator`` of a single env
reset with ``seed + i``, and the kernel draws from it as that env does. ``tests/test_vector.py`` checks
that it reproduces ``SyncVectorEnv`` of N single envs step for step.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numba
import numpy as np
from gymnasium.error import ResetNeeded
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from towfish_env import MAX_EPISODE_STEPS
from towfish_env.envs import check_vector_arguments, env_kernel
from towfish_env.envs.env_contract import check_reset_options, draw_reset
from towfish_env.envs.env_kernel import C_NONFINITE, C_REWARD, C_TERMINATED, C_VBAR, INFO_COLUMNS
from towfish_env.envs.towfish_v0 import TowFishEnv
from towfish_env.physics import dynamics
from towfish_env.physics.parameters import check_flag

_PARALLEL_FROM = 64  # fewer rows than this run serially even with parallel=True (launch cost)


class TowFishVectorEnv(VectorEnv):
    """N tow-fish in lock-step, natively batched (see the module docstring).

    Takes every keyword of :class:`~towfish_env.envs.towfish_v0.TowFishEnv` (``speed``, ``actuators``,
    ``params``, ``limits``, ``disturbances``, flat physical fields, ...) plus:

    * ``num_envs``: N.
    * ``max_episode_steps``: truncation, as ``gym.make``'s ``TimeLimit`` (600, the registration's
      value; ``None`` for none).
    * ``autoreset_mode``: ``AutoresetMode.NEXT_STEP`` (default: the step after a done returns
      the reset observation, reward 0 and ignores the action), ``SAME_STEP`` (the done step
      returns the reset observation; the final one is in ``info["final_obs"]``) or
      ``DISABLED`` (no autoreset: reset finished envs with ``options={"reset_mask": done}``;
      stepping one before that raises ``ResetNeeded``).
    * ``parallel``: split the rows over numba's threads (``numba.set_num_threads`` /
      ``NUMBA_NUM_THREADS``). Off by default: it pays only on idle cores (on a 2-core machine
      with one core busy it halves the throughput, see docs/performance.md). Results are
      identical to the last bit either way.

    Observations are (N, 9) float32, rewards (N,) float64, info a dict of (N,) arrays with
    ``_key`` masks, as ``SyncVectorEnv`` returns them. ``states`` is a read-only (N, 7) view
    of the physical states.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10, "autoreset_mode": AutoresetMode.NEXT_STEP}
    env_class: type = TowFishEnv
    """The single env that validates the arguments and derives the constants (the template)."""

    def __init__(
        self,
        num_envs: int = 1,
        max_episode_steps: int | None = MAX_EPISODE_STEPS,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        render_mode: str | None = None,
        parallel: bool = False,
        **env_kwargs: Any,
    ) -> None:
        num_envs, max_episode_steps, mode = check_vector_arguments(num_envs, max_episode_steps, autoreset_mode)
        parallel = check_flag("parallel", parallel)
        # One single env validates the arguments and derives every constant: no second copy.
        try:
            self.template = self.env_class(render_mode=render_mode, **env_kwargs)
        except TypeError as err:
            if "unknown TowFish argument" not in str(err):
                raise
            own = "num_envs, max_episode_steps, autoreset_mode, parallel"
            raise TypeError(f"{err}; TowFishVectorEnv also takes {own}") from None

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
        self._cfg = self.template.kernel_config
        self._n_act = self.single_action_space.shape[0]
        self._work = np.zeros((n, env_kernel.N_COLS))
        self._obs = np.zeros((n, env_kernel.N_OBS), dtype=np.float32)
        self._steps = np.zeros(n, dtype=np.int64)
        self._done = np.zeros(n, dtype=bool)  # finished: NEXT_STEP resets them at the next step
        self._all = np.ones(n, dtype=bool)
        self._rngs: list[np.random.Generator | None] = [None] * n
        self._seeds: list[int | None] = [None] * n
        self._rng_list = None  # the same generators in the kernel's typed list, once all exist
        self._figs: list[Any] = [None] * n
        self._ready = np.zeros(n, dtype=bool)  # reset at least once

    def __getstate__(self) -> dict[str, Any]:
        # The compiled generator list and the render figures do not pickle; both are rebuilt.
        return {**self.__dict__, "_rng_list": None, "_figs": [None] * self.num_envs}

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
    def np_random_seed(self) -> tuple[int, ...]:
        """Seed of each env's generator, as ``SyncVectorEnv.np_random_seed``: a generator not created
        yet is created on retrieval with a random seed (as gymnasium's ``Env.np_random_seed``), and a
        later ``reset(seed=None)`` draws from it."""
        self._create_missing_rngs()
        return tuple(self._seeds)

    @property
    def np_randoms(self) -> list[np.random.Generator]:
        """Per-env generators (the kernel draws from these objects), created on retrieval as
        :attr:`np_random_seed`."""
        self._create_missing_rngs()
        return list(self._rngs)

    def _create_missing_rngs(self) -> None:
        missing = np.array([e for e in range(self.num_envs) if self._rngs[e] is None], dtype=np.int64)
        if missing.shape[0]:
            self._seed(missing, [None] * self.num_envs)

    def _seed(self, rows: np.ndarray, seeds: list[int | None]) -> None:
        for e in rows:
            s = seeds[e]
            if s is not None or self._rngs[e] is None:
                self._rngs[e], self._seeds[e] = seeding.np_random(s)
                if self._rng_list is not None:
                    env_kernel.set_rng(self._rng_list, e, self._rngs[e])

    # ---- reset ---------------------------------------------------------------------------------
    def _reset_rows(self, rows: np.ndarray, options: dict[str, Any]) -> None:
        """Reset ``rows`` as TowFishEnv.reset does, each drawing from its own generator.

        ``options`` must come from :func:`env_contract.check_reset_options`."""
        m = rows.shape[0]
        if m == 0:
            return
        speeds = np.empty(m)
        x0 = np.empty((m, dynamics.N_STATE))
        for j, e in enumerate(rows):
            speeds[j], x0[j] = draw_reset(self._rngs[e], options, self.speed_range, self.initial_pitch_deg)
        # The tow force exactly as TowFishEnv computes it (Python's ** differs from x*x in the last bit).
        unique, inverse = np.unique(speeds, return_inverse=True)
        fbars = np.array([self.params.tow_force(float(v)) for v in unique])[inverse]
        env_kernel.reset_rows(self._work, self._obs, self._cfg, rows.astype(np.int64), speeds, fbars, x0)
        self._steps[rows] = 0
        self._done[rows] = False

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset all envs (or ``options["reset_mask"]``); ``seed`` int → env i gets ``seed + i``."""
        n = self.num_envs
        if options is not None and not isinstance(options, Mapping):
            raise TypeError(f"options must be a dict or None, got {type(options).__name__}: {options!r}")
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if mask is None:
            mask = self._all
        elif not isinstance(mask, np.ndarray) or mask.dtype != np.bool_:  # the types SyncVectorEnv requires
            raise TypeError(f"options['reset_mask'] must be a numpy bool array of shape ({n},), got {mask!r}")
        elif mask.shape != (n,) or not mask.any():
            raise ValueError(f"options['reset_mask'] must have shape ({n},) and a True value, got {mask!r}")
        options = check_reset_options(options, self.template.pitch_fail_deg, self.limits.rail_max)
        if seed is None:
            seeds: list[int | None] = [None] * n
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            super().reset(seed=int(seed))
            seeds = [int(seed) + i for i in range(n)]
        elif isinstance(seed, (list, tuple)):
            seeds = list(seed)
            if len(seeds) != n:
                raise ValueError(f"seed list must have num_envs={n} entries, got {len(seeds)}")
        else:
            raise TypeError(f"seed must be an int, a list of num_envs ints/None or None, got {seed!r}")
        rows = np.flatnonzero(mask)
        self._seed(rows, seeds)
        self._reset_rows(rows, options)
        high = self.single_observation_space.high
        self._ready[rows] = True
        if "state" in options and np.any(np.abs(self._obs[rows]) > high):
            self._ready[rows] = False  # those envs hold the refused state: reset them again first
            raise ValueError(
                f"options['state'] {options['state'].tolist()} is outside the safe envelope "
                f"(nondimensional bounds ±{high.tolist()})"
            )
        if self.render_mode == "rgb_array":
            self._close_figures(rows)
        return self._obs.copy(), self._infos(rows, None)

    # ---- step ----------------------------------------------------------------------------------
    def _as_actions(self, actions: Any) -> np.ndarray:
        """``actions`` as a flat float array, or the TypeError/ValueError SyncVectorEnv users expect."""
        a = actions
        if type(a) is not np.ndarray or a.dtype.char not in "fd":
            try:
                a = np.asarray(actions)
            except (TypeError, ValueError) as err:
                raise ValueError(f"actions must be an array of shape {self.action_space.shape}") from err
            if a.ndim == 0:  # SyncVectorEnv cannot iterate over a scalar: TypeError
                raise TypeError(f"actions must be an array of shape {self.action_space.shape}, got {actions!r}")
            if a.dtype.kind not in "biuf":
                raise TypeError(f"actions must hold real numbers, got dtype {a.dtype}: {actions!r}")
            a = a.astype(float)
        if a.shape != self.action_space.shape:
            raise ValueError(f"actions must have shape {self.action_space.shape}, got {np.shape(actions)}")
        return np.ascontiguousarray(a).reshape(-1)

    def _advance(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Step every env that is not autoresetting; returns (stepped, reset, terminated, truncated)."""
        if not self._ready.all():
            raise ResetNeeded("call reset() before step() (every env must have been reset once)")
        flat = self._as_actions(actions)
        if self.autoreset_mode == AutoresetMode.DISABLED and self._done.any():
            raise ResetNeeded(
                f"envs {np.flatnonzero(self._done).tolist()} finished; with autoreset_mode=DISABLED reset "
                "them with reset(options={'reset_mask': ...}) before the next step"
            )
        if self.autoreset_mode == AutoresetMode.NEXT_STEP and self._done.any():
            resetting = self._done.copy()
            stepping = ~resetting
            # Refuse a bad action before the autoreset draws from any generator (a refused call
            # changes no state); the kernel repeats the check for the rows it steps.
            bad = env_kernel.first_nonfinite_action(flat, stepping, self._n_act)
            if bad >= 0:
                raise ValueError(f"actions[{bad}] contains NaN or inf: {flat.reshape(self.action_space.shape)[bad]!r}")
            self._reset_rows(np.flatnonzero(resetting), {})
        else:
            resetting = None
            stepping = self._all
        bad = self._step_kernel(flat, stepping)
        if bad >= 0:
            raise ValueError(f"actions[{bad}] contains NaN or inf: {flat.reshape(self.action_space.shape)[bad]!r}")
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

    def _step_kernel(self, flat: np.ndarray, stepping: np.ndarray) -> int:
        """The compiled step of the rows ``stepping``: −1, or the first row whose action is not finite."""
        if self._rng_list is None:
            self._rng_list = env_kernel.rng_list(self._rngs)
        args = (self._work, self._obs, flat, self._cfg, self._rng_list, stepping)
        if self.parallel and self.num_envs >= _PARALLEL_FROM:
            return env_kernel.step_vector_parallel(*args, numba.get_num_threads())
        return env_kernel.step_vector(*args)

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step all envs with ``actions`` (N, n_act) in [-1, 1]."""
        _, resetting, terminated, truncated = self._advance(actions)
        rewards = self._work[:, C_REWARD].copy()
        done = terminated | truncated
        if self.autoreset_mode != AutoresetMode.SAME_STEP:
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
        values = self._work[:, [INFO_COLUMNS[k][0] for k in info_keys]]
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
        for key, (col, kind) in INFO_COLUMNS.items():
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
        from towfish_env.envs.rendering import draw_towfish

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
