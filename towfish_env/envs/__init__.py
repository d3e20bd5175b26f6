"""The Gymnasium envs, one file per env version, and their batched vector env."""

from __future__ import annotations

from gymnasium.vector import AutoresetMode

from towfish_env.physics.checks import check_range


def check_vector_arguments(
    num_envs: object, max_episode_steps: object, autoreset_mode: object, max_envs: float = 1e9
) -> tuple[int, int | None, AutoresetMode]:
    """The natively batched envs' own arguments checked (one-line errors naming the field and the allowed range):
    ``num_envs`` an integer in [1, ``max_envs``], ``max_episode_steps`` None or an integer in [1, 1e12],
    ``autoreset_mode`` an :class:`AutoresetMode` or its value. Returns them as (int, int or None, AutoresetMode)."""
    check_range("num_envs", num_envs, 1, max_envs, integer=True)
    if max_episode_steps is not None:
        check_range("max_episode_steps", max_episode_steps, 1, 1e12, integer=True)
    try:
        mode = AutoresetMode(autoreset_mode)
    except ValueError:
        allowed = [m.value for m in AutoresetMode]
        raise ValueError(f"autoreset_mode={autoreset_mode!r} is not allowed; choose one of {allowed}") from None
    return int(num_envs), None if max_episode_steps is None else int(max_episode_steps), mode
