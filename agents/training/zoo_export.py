"""``towfish zoo-config``: write a training config as an rl-baselines3-zoo hyperparams file.

    towfish zoo-config configs/ppo_search_tuned.yaml -o hyperparams/ppo_towfish.yml
    python -m rl_zoo3.train --algo ppo --env TowFish-v0 --gym-packages towfish_env \\
        --conf-file hyperparams/ppo_towfish.yml --env-kwargs speed:3.0 ... --seed 0

A towfish config is rl-zoo keys plus keys the zoo does not read from its hyperparams file
(``algo``, ``seed``, ``env``, ``eval_freq``, ``n_eval_episodes``, ``eval_seed``, ``save_freq``,
``device``, ``torch_threads``). The export keeps only zoo keys, under the env id, in the zoo's
forms (``policy_kwargs`` as a ``dict(...)`` string with ``nn.<Activation>``, ``normalize`` as a
string), and writes the rest as the matching ``rl_zoo3.train`` command line in the header.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import yaml

from towfish_agents.common.algos import is_sbx
from towfish_agents.common.config import PROJECT_KEYS, ConfigError, TrainConfig, load_config

__all__ = ["zoo_command", "zoo_hyperparams", "zoo_text"]

ENV_ID = "TowFish-v0"
_ACTIVATION = {
    "tanh": "nn.Tanh",
    "relu": "nn.ReLU",
    "elu": "nn.ELU",
    "leaky_relu": "nn.LeakyReLU",
    "gelu": "nn.GELU",
    "silu": "nn.SiLU",
}
_NOT_ZOO = PROJECT_KEYS  # residual, waves, randomize, pretrain are refused before; the rest is ours


def _py(value: Any) -> str:
    if isinstance(value, dict):
        return "dict(" + ", ".join(f"{k}={_py(v)}" for k, v in value.items()) + ")"
    if isinstance(value, str) and value in _ACTIVATION.values():
        return value
    return repr(value)


def zoo_hyperparams(cfg: TrainConfig) -> dict[str, Any]:
    """``{"TowFish-v0": {...}}``: the config's zoo keys in the forms rl_zoo3 reads."""
    if cfg.residual is not None:
        raise ConfigError(
            "residual: a residual agent needs the LQR wrapper of towfish_agents.common.residual, "
            "which rl_zoo3 cannot build from a hyperparams file; export a config without a residual section"
        )
    if cfg.env_id != ENV_ID or cfg.extra_env_kwargs or cfg.eval_env() != ENV_ID or cfg.eval_extra_kwargs():
        raise ConfigError(
            f"env_id {cfg.env_id} (waves/randomize): the export writes {ENV_ID} hyperparameters with the env "
            "section as its env_kwargs; rl_zoo3 cannot draw a sea or coefficients per episode the way towfish "
            "train does; export a config without them"
        )
    if is_sbx(cfg.algo):
        raise ConfigError(
            f"algo: {cfg.algo} is an SBX (JAX) algorithm; rl_zoo3.train runs SB3's classes under --algo "
            "(the zoo runs SBX from a script that swaps them in); export an SB3 config (ppo, sac)"
        )
    if cfg.pretrain is not None:
        raise ConfigError(
            "pretrain: rl_zoo3 trains from a random initialization; the imitation of the expert before RL "
            "(towfish_agents.training.imitation) has no zoo equivalent; export a config without a pretrain section"
        )
    data = cfg.to_yaml_dict()
    out: dict[str, Any] = {}
    for key, value in data.items():
        if key in _NOT_ZOO or value is None:
            continue
        if key == "policy_kwargs":
            kwargs = dict(value)
            if "activation_fn" in kwargs:
                kwargs["activation_fn"] = _ACTIVATION[kwargs["activation_fn"]]
            value = _py(kwargs)
        elif key == "normalize":
            if value is False:
                continue
            value = _py(dict(value)) if isinstance(value, dict) else value
        out[key] = value
    if cfg.integral_obs is not None:  # the zoo's own form: a list of {wrapper class path: its kwargs}
        out["env_wrapper"] = [{"towfish_agents.common.integral_obs.IntegralObservation": cfg.integral_obs.model_dump()}]
    return {ENV_ID: out}


def zoo_command(cfg: TrainConfig, conf_file: str) -> str:
    """The ``python -m rl_zoo3.train`` command that trains this config."""
    # rl_zoo3 evaluates each value as Python: strings keep their quotes inside a shell word.
    items = (f"{k}:{_py(tuple(v) if isinstance(v, list) else v)}" for k, v in cfg.env_kwargs().items())
    env = " ".join(f'"{item}"' if "'" in item or " " in item else item for item in items)
    parts = [
        f"python -m rl_zoo3.train --algo {cfg.algo} --env {ENV_ID} --gym-packages towfish_env",
        f"--conf-file {conf_file}",
        f"--seed {cfg.seed} --eval-freq {cfg.eval_freq} --eval-episodes {cfg.n_eval_episodes}",
        f"--save-freq {cfg.save_freq}",
        f"--device {cfg.device}",
    ]
    if env:
        parts.append(f"--env-kwargs {env}")
    return " \\\n#     ".join(parts)


def zoo_text(cfg: TrainConfig, source: str, conf_file: str) -> str:
    """The hyperparams file: a header with its origin and the training command, then the YAML."""
    header = [
        f"# rl-baselines3-zoo hyperparams for {ENV_ID}, exported by `towfish zoo-config {source}`.",
        "# Train with:",
        "#   " + zoo_command(cfg, conf_file),
        f"# (rl_zoo3 evaluates on its own eval seeds, not eval_seed {cfg.eval_seed} of the towfish config.)",
    ]
    return "\n".join(header) + "\n" + yaml.safe_dump(zoo_hyperparams(cfg), sort_keys=False)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("config", help="towfish training config, e.g. configs/ppo_search_tuned.yaml")
    parser.add_argument("-o", "--output", type=Path, help="hyperparams file to write (default: stdout)")


def run(args: argparse.Namespace) -> int:
    try:
        cfg = load_config(args.config)
        text = zoo_text(cfg, args.config, str(args.output or "<this file>"))
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.output is None:
        sys.stdout.write(text)
        return 0
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(text)
    print(f"wrote {args.output}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m towfish_agents.training.zoo_export", description=__doc__.splitlines()[0]
    )
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
