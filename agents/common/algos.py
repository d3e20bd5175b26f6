"""The algorithms ``towfish train`` runs, by config name, and where each class comes from.

=============  =========================================  ==========================================
``algo:``      class                                      install
=============  =========================================  ==========================================
``ppo``        ``stable_baselines3.PPO``                   always
``sac``        ``stable_baselines3.SAC``                   always
``sbx_sac``    ``sbx.SAC`` (JAX)                           the extra: ``pip install "towfish[sbx]"``
``sbx_tqc``    ``sbx.TQC`` (JAX)                           the extra
``sbx_crossq`` ``sbx.CrossQ`` (JAX)                        the extra
=============  =========================================  ==========================================

SBX (``sbx-rl``) is SB3's JAX sibling: the same ``learn``/``save``/``load`` API, SB3's VecEnvs
(VecNormalize), callbacks and replay buffer, with the networks and the gradient steps in JAX
(several gradient steps in one compiled call). rl-zoo's ``train_sbx.py`` registers these classes
under the SB3 names (``sac``, ``tqc``, ``crossq``); here the ``sbx_`` prefix keeps a run's
``config.yaml`` unambiguous about which library saved its model. ``sbx`` is imported only when an
``sbx_*`` algorithm is asked for.
"""

from __future__ import annotations

from typing import Any

__all__ = [
    "ALGOS",
    "OFF_POLICY",
    "SB3_ALGOS",
    "SBX_ALGOS",
    "algo_class",
    "flax_activation",
    "is_sbx",
]

SB3_ALGOS = {"ppo": "PPO", "sac": "SAC"}
"""Config name -> class name in ``stable_baselines3``."""
SBX_ALGOS = {"sbx_sac": "SAC", "sbx_tqc": "TQC", "sbx_crossq": "CrossQ"}
"""Config name -> class name in ``sbx`` (the optional extra ``sbx``)."""
ALGOS = (*SB3_ALGOS, *SBX_ALGOS)
OFF_POLICY = frozenset({"sac", *SBX_ALGOS})
"""The algorithms with a replay buffer (saved with each checkpoint, loaded on resume)."""

SBX_MISSING = "algo {algo!r} needs the optional dependency sbx-rl: pip install 'towfish[sbx]'"


def is_sbx(algo: str) -> bool:
    """Whether ``algo`` is one of the JAX algorithms of ``sbx``."""
    return algo in SBX_ALGOS


def algo_class(algo: str) -> type:
    """The algorithm class of a config's ``algo`` (importing ``sbx`` only for the ``sbx_*`` names).

    Raises ValueError for an unknown name and ImportError (one line, naming the extra) when an
    ``sbx_*`` algorithm is asked for without ``sbx-rl`` installed.
    """
    if algo in SB3_ALGOS:
        import stable_baselines3

        return getattr(stable_baselines3, SB3_ALGOS[algo])
    if algo in SBX_ALGOS:
        try:
            import sbx
        except ImportError:
            raise ImportError(SBX_MISSING.format(algo=algo)) from None
        return getattr(sbx, SBX_ALGOS[algo])
    raise ValueError(f"algo must be one of {list(ALGOS)}, got {algo!r}")


def flax_activation(name: str) -> Any:
    """The flax (jax.nn) function of a config's ``activation_fn`` name, as SBX policies take it."""
    import functools

    import flax.linen as nn

    functions = {"tanh": nn.tanh, "relu": nn.relu, "elu": nn.elu, "leaky_relu": nn.leaky_relu, "silu": nn.silu}
    # jax's gelu defaults to the tanh approximation; torch's nn.GELU (the SB3 meaning of "gelu") is exact.
    functions["gelu"] = functools.partial(nn.gelu, approximate=False)
    return functions[name]
