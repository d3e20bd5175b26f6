"""Stable-Baselines3 ``VecEnv`` over the natively batched :class:`TowFishVectorEnv`.

SB3 trains on its own ``VecEnv`` API, not gymnasium's ``VectorEnv``: reset returns only the
observations, the env autoresets in the same step, the final observation of a finished episode
is in ``infos[i]["terminal_observation"]`` and ``infos[i]["TimeLimit.truncated"]`` tells a time
limit from a failure (SB3 bootstraps the value only then). This adapter gives exactly what
``DummyVecEnv([lambda: gym.make("TowFish-v0", ...)] * n)`` gives, step for step, at the speed of
one compiled call per step.

Per-step infos are kept small on purpose (building N dicts of 13 physics values would cost more
than the physics at large N): ``info_keys`` adds chosen keys of the env's info to every dict.
``monitor=True`` (or a ``monitor_dir``) adds what SB3's ``Monitor`` adds around each env:
``info["episode"] = {"r", "l", "t"}`` at episode ends and, with a directory, one
``<i>.monitor.csv`` per env in the same format as ``make_vec_env(..., monitor_dir=...)``.
"""

from __future__ import annotations

import os
import time
from collections.abc import Iterable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.monitor import ResultsWriter
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvStepReturn

from towfish_env.envs.env_kernel import INFO_COLUMNS
from towfish_env.envs.vector import TowFishVectorEnv


class _BatchedSB3VecEnv(VecEnv):
    """What the SB3 adapters over a batched env share: the Monitor's episode statistics and CSV files, the
    ``episode`` info of a finished episode, and the VecEnv methods a batch of identical envs answers alike."""

    venv: Any

    def _init_batched(
        self, venv: Any, monitor: bool, monitor_dir: str | os.PathLike | None, override: bool, env_id: str
    ) -> None:
        """Wrap the batched ``venv`` (built with same-step autoreset) and keep the episode statistics as one
        Monitor per env would keep them (and its CSV files with a directory)."""
        self.venv = venv
        n_envs = venv.num_envs
        VecEnv.__init__(self, n_envs, venv.single_observation_space, venv.single_action_space)
        self._actions: np.ndarray | None = None
        self.monitor = monitor or monitor_dir is not None
        self._t_start = time.time()
        self._ep_return = np.zeros(n_envs)
        self._ep_length = np.zeros(n_envs, dtype=np.int64)
        self._writers: list[ResultsWriter] = []
        if monitor_dir is not None:
            os.makedirs(monitor_dir, exist_ok=True)
            header = {"t_start": self._t_start, "env_id": env_id}
            self._writers = [
                ResultsWriter(os.path.join(monitor_dir, str(i)), header=header, override_existing=override)
                for i in range(n_envs)
            ]

    def _after_reset(self) -> None:
        """What follows every reset: empty reset infos, fresh episode counts, seeds and options used up."""
        self.reset_infos = [{} for _ in range(self.num_envs)]
        self._ep_return[:] = 0.0
        self._ep_length[:] = 0
        self._reset_seeds()
        self._reset_options()

    def _count(self, rewards: np.ndarray) -> None:
        if self.monitor:
            # Monitor sums the float64 rewards one by one from 0 (Python's sum on 3.11): the same.
            self._ep_return += rewards
            self._ep_length += 1

    def _end_episode(self, i: int, info: dict[str, Any]) -> None:
        """Env ``i``'s episode ended: ``info["episode"]`` and its CSV row as Monitor writes them; counts reset."""
        if not self.monitor:
            return
        episode = {
            "r": round(float(self._ep_return[i]), 6),
            "l": int(self._ep_length[i]),
            "t": round(time.time() - self._t_start, 6),
        }
        info["episode"] = episode
        if self._writers:
            self._writers[i].write_row(episode)
        self._ep_return[i] = 0.0
        self._ep_length[i] = 0

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def close(self) -> None:
        for writer in self._writers:
            writer.close()
        self._writers = []
        self.venv.close()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """An attribute of the (identical) envs, read from the batched env's single-env template."""
        target = self.venv.template if hasattr(self.venv.template, attr_name) else self.venv
        value = getattr(target, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        raise NotImplementedError(
            f"set_attr({attr_name!r}) is not supported: the batched env shares one configuration; "
            f"build a new {type(self).__name__} with the changed keyword instead"
        )

    def env_method(self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any):
        raise NotImplementedError(
            f"env_method({method_name!r}) is not supported by the batched env; use DummyVecEnv for per-env calls"
        )

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]


class TowFishSB3VecEnv(_BatchedSB3VecEnv):
    """``n_envs`` tow-fish as one SB3 ``VecEnv`` (see the module docstring).

    :param n_envs: number of envs.
    :param info_keys: keys of TowFishEnv's info to copy into every step's info dicts
        (e.g. ``("cost", "fin_saturated")``); default none.
    :param monitor: add ``info["episode"]`` at episode ends, as SB3's ``Monitor`` does.
    :param monitor_dir: also write ``<monitor_dir>/<i>.monitor.csv`` for env i (implies monitor).
    :param monitor_override_existing: start new CSV files (True) or append to existing ones.
    :param env_kwargs: keywords of ``gym.make("TowFish-v0", ...)`` (speed, actuators, limits,
        ..., ``max_episode_steps``).
    """

    def __init__(
        self,
        n_envs: int,
        info_keys: Iterable[str] = (),
        monitor: bool = False,
        monitor_dir: str | os.PathLike | None = None,
        monitor_override_existing: bool = True,
        **env_kwargs: Any,
    ) -> None:
        self.info_keys = tuple(info_keys)
        unknown = set(self.info_keys) - set(INFO_COLUMNS)
        if unknown:
            raise ValueError(f"info_keys {sorted(unknown)} are unknown; allowed: {sorted(INFO_COLUMNS)}")
        env_kwargs.pop("autoreset_mode", None)
        venv = TowFishVectorEnv(num_envs=n_envs, autoreset_mode=AutoresetMode.SAME_STEP, **env_kwargs)
        self._init_batched(venv, monitor, monitor_dir, monitor_override_existing, "TowFish-v0")

    # ---- SB3 VecEnv API ----
    def reset(self) -> np.ndarray:
        """Reset every env with the seeds of :meth:`seed` and the options of ``set_options``."""
        seeds = None if all(s is None for s in self._seeds) else list(self._seeds)
        options = self._options
        if all(o == options[0] for o in options):
            obs, _ = self.venv.reset(seed=seeds, options=dict(options[0]) or None)
        else:  # different options per env: one masked reset per distinct dict
            done = np.zeros(self.num_envs, dtype=bool)
            for i, opt in enumerate(options):
                if not done[i]:
                    mask = np.array([o == opt for o in options]) & ~done
                    done |= mask
                    obs, _ = self.venv.reset(seed=seeds, options={**opt, "reset_mask": mask})
        self._after_reset()
        return obs

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, terminated, truncated, final_obs, values = self.venv.step_same(self._actions, self.info_keys)
        dones = terminated | truncated
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        for j, key in enumerate(self.info_keys):
            kind = INFO_COLUMNS[key][1]
            for info, value in zip(infos, values[:, j].tolist(), strict=True):
                info[key] = kind(value)
        self._count(rewards)
        for i in np.flatnonzero(dones):
            infos[i]["terminal_observation"] = final_obs[i]
            infos[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
            self._end_episode(i, infos[i])
        return obs, rewards.astype(np.float32), dones, infos

    def get_images(self) -> Sequence[np.ndarray | None]:
        if self.render_mode != "rgb_array":
            return [None for _ in range(self.num_envs)]
        return list(self.venv.render())


class TowFish3DSB3VecEnv(_BatchedSB3VecEnv):
    """``n_envs`` TowFish3D-v0 envs as one SB3 ``VecEnv`` over the batched :class:`TowFish3DVectorEnv`.

    Gives what ``make_vec_env("TowFish3D-v0", n_envs, seed, env_kwargs, monitor_dir, vec_env_cls=DummyVecEnv)``
    gives, step for step (observations, float32 rewards, dones, ``terminal_observation``,
    ``TimeLimit.truncated``, ``episode``), with one compiled call per step instead of one per env. The per-step
    info dicts hold only those keys (SB3's algorithms read no others).

    :param n_envs: number of envs.
    :param monitor: add ``info["episode"]`` at episode ends, as SB3's ``Monitor`` does.
    :param monitor_dir: also write ``<monitor_dir>/<i>.monitor.csv`` for env i (implies monitor).
    :param monitor_override_existing: start new CSV files (True) or append to existing ones.
    :param env_kwargs: keywords of ``gym.make("TowFish3D-v0", ...)`` (and ``max_episode_steps``).
    """

    def __init__(
        self,
        n_envs: int,
        monitor: bool = False,
        monitor_dir: str | os.PathLike | None = None,
        monitor_override_existing: bool = True,
        **env_kwargs: Any,
    ) -> None:
        from towfish_env.envs.towfish3d_v0 import TowFish3DVectorEnv

        env_kwargs.pop("autoreset_mode", None)
        venv = TowFish3DVectorEnv(num_envs=n_envs, autoreset_mode=AutoresetMode.SAME_STEP, **env_kwargs)
        self._init_batched(venv, monitor, monitor_dir, monitor_override_existing, "TowFish3D-v0")

    def reset(self) -> np.ndarray:
        """Reset every env with the seeds of :meth:`seed` (None: continue its generator) and one options dict."""
        options = self._options
        if any(o != options[0] for o in options):
            raise NotImplementedError("TowFish3DSB3VecEnv resets all envs with one options dict")
        obs, _ = self.venv.reset(seed=list(self._seeds), options=dict(options[0]) or None)
        self._after_reset()
        return obs

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, terminated, truncated, info = self.venv.step(np.asarray(self._actions).reshape(self.num_envs, -1))
        dones = terminated | truncated
        limit = (truncated & ~terminated).tolist()  # DummyVecEnv sets TimeLimit.truncated on every step
        infos: list[dict[str, Any]] = [{"TimeLimit.truncated": t} for t in limit]
        self._count(rewards)
        for i in np.flatnonzero(dones):
            infos[i]["terminal_observation"] = info["final_obs"][i]
            self._end_episode(i, infos[i])
        return obs, rewards.astype(np.float32), dones, infos

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None for _ in range(self.num_envs)]
