"""``towfish train``: train an SB3 PPO or SAC agent (or an SBX SAC, TQC, CrossQ one) from a YAML config.

    towfish train configs/ppo_sampling.yaml [--seed N] [--n-timesteps N] [--output runs/NAME]
    towfish train --resume runs/NAME            # continue an interrupted or killed run
    towfish train --resume runs/NAME --n-timesteps 2000000   # extend a finished run
    python -m towfish_agents.training.train configs/sac_search.yaml

The run folder holds ``config.yaml`` (the resolved, validated config), ``final_model.zip``,
``vecnormalize.pkl`` (when ``normalize``), ``best_model.zip`` + ``best_vecnormalize.pkl`` (from
the evaluation callback), ``evaluations.npz``, ``checkpoints/``, ``tb/`` (TensorBoard),
``monitor/`` (per-env episode logs) and ``summary.json`` (one entry per session: timesteps,
wall time, throughput, status). While a training runs, ``.lock`` names its PID and host; every
file is written atomically (:mod:`towfish_agents.common.run_folder`).

``--resume`` continues from the newest saved state: the final model of a finished run, else the
newest complete checkpoint. ``--n-timesteps`` is the run's new total; it is refused when it is
below what is already trained, so a run is never rolled back.
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from towfish_agents.common.algos import algo_class  # re-exported: the class of a config's algo
from towfish_agents.common.config import ConfigError, TrainConfig, count_arg, load_config
from towfish_agents.common.run_folder import (
    RUN_FILES,
    ResumePoint,
    RunFolderError,
    RunLock,
    SummaryLog,
    check_output_path,
    find_checkpoint,
    prepare_new_run,
    read_summary,
    remove_temp_files,
    resume_point,
    write_text_atomic,
)

__all__ = [
    "RUN_FILES",
    "CycleSpeeds",
    "ResumePoint",
    "TrainResult",
    "algo_class",
    "find_checkpoint",
    "make_callbacks",
    "make_eval_env",
    "make_train_env",
    "normalize_env",
    "resume_point",
    "sb3_kwargs",
    "sb3_schedule",
    "train",
]


# ---------------------------------------------------------------------------------------------
# Environments
def make_train_env(cfg: TrainConfig, seed: int, monitor_dir: str | None = None, append_monitor: bool = False):
    """The training ``VecEnv`` (monitored, not yet normalized): ``cfg.n_envs`` copies of ``cfg.env_id``
    with ``cfg.train_env_kwargs()``.

    Env ``i`` is seeded ``seed + i``. This is the one place the vectorization is chosen: a
    natively batched TowFish VecEnv can replace ``make_vec_env`` here without touching the rest.
    With a ``residual`` section the env takes LQR + residual actions (:mod:`towfish_agents.common.residual`).
    """
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv

    import towfish_env  # noqa: F401  (registers TowFish-v0)
    from towfish_agents.common.residual import wrap_residual

    wrapper = integral_wrapper(cfg)
    if cfg.env_id == "TowFish-v0" and cfg.n_envs > 1 and not wrapper:  # natively batched: one compiled call
        from towfish_agents.common.vec_env import TowFishSB3VecEnv

        venv = TowFishSB3VecEnv(
            cfg.n_envs,
            monitor=True,
            monitor_dir=monitor_dir,
            monitor_override_existing=not append_monitor,
            **cfg.env_kwargs(),
        )
        venv.seed(seed)
        return wrap_residual(venv, cfg.residual, cfg.env_kwargs(), base_obs=_base_obs(venv, cfg))  # TowFish-v0: nominal
    if cfg.env_id == "TowFish3D-v0" and cfg.n_envs > 1:  # batched: the same steps as DummyVecEnv below
        from towfish_agents.common.vec_env import TowFish3DSB3VecEnv

        venv = TowFish3DSB3VecEnv(
            cfg.n_envs,
            monitor=True,
            monitor_dir=monitor_dir,
            monitor_override_existing=not append_monitor,
            **cfg.train_env_kwargs(),
        )
        venv.seed(seed)
        nominal_id, nominal_kwargs = cfg.nominal_env()
        return wrap_residual(venv, cfg.residual, nominal_kwargs, nominal_id)
    # DummyVecEnv: the env step is a few microseconds of compiled code, far below the cost of
    # inter-process communication, and the machine has only 2 cores.
    # Any other env (a seeded sea, coefficients drawn per episode, ...): single envs, each seeded.
    venv = make_vec_env(
        cfg.env_id,
        n_envs=cfg.n_envs,
        seed=seed,
        env_kwargs=cfg.train_env_kwargs(),
        monitor_dir=monitor_dir,
        monitor_kwargs={"override_existing": not append_monitor},
        vec_env_cls=DummyVecEnv,
        **wrapper,
    )
    nominal_id, nominal_kwargs = cfg.nominal_env()
    return wrap_residual(venv, cfg.residual, nominal_kwargs, nominal_id, base_obs=_base_obs(venv, cfg))


def integral_wrapper(cfg: TrainConfig) -> dict[str, Any]:
    """``make_vec_env``'s ``wrapper_class``/``wrapper_kwargs`` for an ``integral_obs`` section (empty without one).

    The wrapper goes inside the Monitor's view of the env and below the residual and VecNormalize:
    the residual's LQR sees the raw observation (the first 9 entries), the network all of them.
    """
    if cfg.integral_obs is None:
        return {}
    from towfish_agents.common.integral_obs import IntegralObservation

    return {"wrapper_class": IntegralObservation, "wrapper_kwargs": cfg.integral_obs.model_dump()}


def _base_obs(venv, cfg: TrainConfig) -> int:
    """How many leading observation entries the residual's controller sees: the env's own (not ξ)."""
    return venv.observation_space.shape[0] - (2 if cfg.integral_obs is not None else 0)


def normalize_env(venv, cfg: TrainConfig, *, training: bool = True):
    """Wrap ``venv`` in ``VecNormalize`` as the config asks (unchanged when ``normalize`` is off)."""
    from stable_baselines3.common.vec_env import VecNormalize

    if cfg.normalize is None:
        return venv
    n = cfg.normalize
    return VecNormalize(
        venv,
        training=training,
        norm_obs=n.norm_obs,
        norm_reward=n.norm_reward and training,
        clip_obs=n.clip_obs,
        clip_reward=n.clip_reward,
        gamma=cfg.gamma,  # the return whose scale the reward normalization tracks
    )


class CycleSpeeds:
    """Gymnasium-wrapper factory: episode k after a seeded reset runs at ``speeds[k % len(speeds)]``.

    Each model-selection evaluation reseeds its env (:class:`towfish_agents.common.callbacks.FixedSeedEvalCallback`),
    so every evaluation replays the same speeds in the same order; the speed is the env's reset option
    ``speed``. ``inner`` wraps the env first (e.g. the integral observation's wrapper).
    """

    def __init__(self, speeds: Sequence[float], inner: Any = None, inner_kwargs: dict[str, Any] | None = None) -> None:
        self.speeds = [float(v) for v in speeds]
        self.inner, self.inner_kwargs = inner, dict(inner_kwargs or {})

    def __call__(self, env):
        import gymnasium as gym

        speeds = self.speeds

        class _Cycle(gym.Wrapper):
            episode = 0

            def reset(self, *, seed=None, options=None):
                if seed is not None:
                    self.episode = 0
                options = {**(options or {}), "speed": speeds[self.episode % len(speeds)]}
                self.episode += 1
                return self.env.reset(seed=seed, options=options)

        return _Cycle(env if self.inner is None else self.inner(env, **self.inner_kwargs))


def make_eval_env(cfg: TrainConfig):
    """One ``cfg.eval_env()`` for model selection: seeded ``cfg.eval_seed``; frozen obs normalization, raw reward;
    with ``eval_speeds`` episode k runs at ``eval_speeds[k % len]`` (:class:`CycleSpeeds`)."""
    from stable_baselines3.common.env_util import make_vec_env

    import towfish_env  # noqa: F401
    from towfish_agents.common.residual import wrap_residual

    env_kwargs = {**cfg.env_kwargs(), **cfg.eval_extra_kwargs()}
    wrapper = integral_wrapper(cfg)
    if cfg.eval_speeds is not None:
        inner = (wrapper.get("wrapper_class"), wrapper.get("wrapper_kwargs"))
        wrapper = {"wrapper_class": CycleSpeeds(cfg.eval_speeds, *inner)}
    venv = make_vec_env(cfg.eval_env(), n_envs=1, seed=cfg.eval_seed, env_kwargs=env_kwargs, **wrapper)
    nominal_id, nominal_kwargs = cfg.nominal_env()
    residual = wrap_residual(venv, cfg.residual, nominal_kwargs, nominal_id, base_obs=_base_obs(venv, cfg))
    return normalize_env(residual, cfg, training=False)


# ---------------------------------------------------------------------------------------------
# SB3 objects from the config
def sb3_schedule(value: float | str):
    """A float stays a float; the zoo's ``lin_<x>`` becomes x · progress_remaining."""
    if isinstance(value, str) and value.startswith("lin_"):
        from stable_baselines3.common.utils import LinearSchedule

        return LinearSchedule(float(value[4:]), 0.0, 1.0)
    return float(value)


def _activation(name: str, algo: str = "ppo"):
    """The activation class (SB3, torch) or function (SBX, flax) of a config's ``activation_fn`` name."""
    from towfish_agents.common.algos import flax_activation, is_sbx

    if is_sbx(algo):
        return flax_activation(name)
    import torch.nn as nn

    return {
        "tanh": nn.Tanh,
        "relu": nn.ReLU,
        "elu": nn.ELU,
        "leaky_relu": nn.LeakyReLU,
        "gelu": nn.GELU,
        "silu": nn.SiLU,
    }[name]


def sb3_kwargs(cfg: TrainConfig) -> dict[str, Any]:
    """Constructor kwargs for the SB3 algorithm (schedules and activation names resolved)."""
    kwargs = cfg.algo_kwargs()
    for key in ("learning_rate", "clip_range"):
        if key in kwargs:
            kwargs[key] = sb3_schedule(kwargs[key])
    policy_kwargs = kwargs.get("policy_kwargs")
    if policy_kwargs and "activation_fn" in policy_kwargs:
        policy_kwargs["activation_fn"] = _activation(policy_kwargs["activation_fn"], cfg.algo)
    return kwargs


# ---------------------------------------------------------------------------------------------
def make_callbacks(cfg: TrainConfig, run_dir: Path, eval_env, resume_steps: int | None = None) -> list:
    """Checkpoint and evaluation callbacks (see :func:`towfish_agents.common.callbacks.make_callbacks`)."""
    from towfish_agents.common import callbacks

    return callbacks.make_callbacks(cfg, run_dir, eval_env, resume_steps=resume_steps)


@dataclass
class TrainResult:
    run_dir: Path
    num_timesteps: int
    wall_time_s: float
    best_mean_reward: float
    last_mean_reward: float
    interrupted: bool = False
    model: Any = None
    signal: int | None = None  # the signal (SIGINT/SIGTERM) that stopped the run; its checkpoint was saved
    checkpoint: Path | None = None  # the checkpoint saved when a signal stopped the run
    start_timesteps: int = 0
    nothing_to_do: bool = False  # a resumed run that had already reached n_timesteps


def _saved_rewards(run_dir: Path) -> tuple[float, float]:
    summary = read_summary(run_dir)
    best, last = summary.get("best_mean_reward"), summary.get("last_mean_reward")
    return (float("nan") if best is None else best), (float("nan") if last is None else last)


def train(
    cfg: TrainConfig,
    run_dir: str | Path,
    *,
    resume: bool = False,
    overwrite: bool = False,
    progress_bar: bool = True,
    extra_callbacks: Sequence[Any] = (),
) -> TrainResult:
    """Train (or resume) the agent described by ``cfg`` into ``run_dir``; see the module docstring.

    Raises :class:`RunFolderError` when the folder is a file, is in use by a live training, or
    (new run) already holds files; :class:`ConfigError` when a resume has nothing to start from,
    would roll the run back, or changes more of the config than ``n_timesteps``.
    """
    run_dir = Path(run_dir)
    check_output_path(run_dir)
    with RunLock(run_dir):
        if resume:
            return _train_locked(cfg, run_dir, _resume_checks(cfg, run_dir), progress_bar, extra_callbacks)
        prepare_new_run(run_dir, overwrite)
        return _train_locked(cfg, run_dir, None, progress_bar, extra_callbacks)


def _resume_checks(cfg: TrainConfig, run_dir: Path) -> ResumePoint:
    """Where a resume starts; refuses a roll-back and a changed config, rewrites config.yaml's target."""
    remove_temp_files(run_dir)
    saved = load_config(run_dir / "config.yaml")
    changed = [k for k, v in cfg.to_yaml_dict().items() if k != "n_timesteps" and saved.to_yaml_dict().get(k) != v]
    if changed:
        raise ConfigError(
            f"{run_dir}: a resumed run keeps its config; only n_timesteps may change (differs: {changed})"
        )
    point = resume_point(run_dir, cfg)
    if cfg.n_timesteps < min(point.steps, saved.n_timesteps):
        what = "its final model" if point.finished else "its newest checkpoint"
        raise ConfigError(
            f"{run_dir}: n_timesteps={cfg.n_timesteps} is below the {point.steps} steps {what} already has; "
            f"a run is never rolled back (give --n-timesteps above {point.steps} to extend it, or train a new run)"
        )
    if cfg.n_timesteps != saved.n_timesteps and not (point.finished and cfg.n_timesteps <= point.steps):
        write_text_atomic(run_dir / "config.yaml", yaml.safe_dump(cfg.to_yaml_dict(), sort_keys=False))
    return point


def _train_locked(cfg: TrainConfig, run_dir: Path, point: ResumePoint | None, progress_bar: bool, extra_callbacks):
    import torch
    from stable_baselines3.common.callbacks import CallbackList
    from stable_baselines3.common.vec_env import VecNormalize

    from towfish_agents.common.algos import OFF_POLICY
    from towfish_agents.common.callbacks import (
        FixedSeedEvalCallback,
        ProgressCallback,
        RolloutCheckpointCallback,
        StopOnSignal,
        find_callback,
        save_model_and_stats,
    )

    if point is not None and point.finished and cfg.n_timesteps <= point.steps:
        print(f"{run_dir} already finished ({point.steps} steps, n_timesteps={cfg.n_timesteps}); nothing to do")
        best, last = _saved_rewards(run_dir)
        if not read_summary(run_dir).get("finished"):  # killed between its final model and its summary
            SummaryLog(run_dir, point.steps).update(
                point.steps, 0.0, status="finished", best_mean_reward=best, last_mean_reward=last
            )
        return TrainResult(run_dir, point.steps, 0.0, best, last, start_timesteps=point.steps, nothing_to_do=True)

    # One intra-op thread: SB3's small MLPs gain nothing from more, and two threads were measured
    # 4x slower for PPO on the 2-core machine (threads fight the env loop for the cores).
    torch.set_num_threads(cfg.torch_threads)
    algo = algo_class(cfg.algo)
    start_steps = 0 if point is None else point.steps
    if point is not None:
        # Fresh initial conditions after the saved state rather than a replay of the run's first episodes.
        venv = make_train_env(
            cfg, seed=cfg.seed + start_steps, monitor_dir=str(run_dir / "monitor"), append_monitor=True
        )
        if cfg.normalize is not None:
            venv = VecNormalize.load(str(point.vecnormalize), venv)
            venv.training = True
        model = algo.load(point.model, env=venv, device=cfg.device, tensorboard_log=str(run_dir / "tb"))
        model.set_random_seed(cfg.seed + start_steps)
        if point.replay_buffer is not None:
            model.load_replay_buffer(point.replay_buffer)
        elif cfg.algo in OFF_POLICY:
            warnings.warn(
                f"{run_dir}: no replay buffer saved with {point.model.name}; continuing with an empty one", stacklevel=2
            )
        print(f"Resuming {run_dir} from {point.model.name} ({start_steps} of {cfg.n_timesteps} steps)")
    else:
        write_text_atomic(run_dir / "config.yaml", yaml.safe_dump(cfg.to_yaml_dict(), sort_keys=False))
        venv = normalize_env(make_train_env(cfg, seed=cfg.seed, monitor_dir=str(run_dir / "monitor")), cfg)
        model = algo(
            cfg.policy,
            venv,
            seed=cfg.seed,
            device=cfg.device,
            tensorboard_log=str(run_dir / "tb"),
            verbose=0,
            **sb3_kwargs(cfg),
        )
        if cfg.residual is not None and cfg.residual.zero_init:  # the untrained agent is the base controller
            from towfish_agents.common.residual import zero_action_layer

            zero_action_layer(model)
        env_id, env_kwargs = cfg.training_env()
        print(f"Training {cfg.algo.upper()} on {env_id} {env_kwargs} for {cfg.n_timesteps} steps -> {run_dir}")
        if (
            cfg.pretrain is not None
        ):  # behaviour cloning / DAgger on the expert first (towfish_agents.training.imitation)
            from towfish_agents.training.imitation import pretrain

            pretrain(model, venv, cfg, run_dir)

    eval_env = make_eval_env(cfg)
    callbacks = make_callbacks(cfg, run_dir, eval_env, resume_steps=None if point is None else start_steps)
    eval_callback = find_callback(callbacks, FixedSeedEvalCallback)
    checkpoint = find_callback(callbacks, RolloutCheckpointCallback)
    t0 = time.perf_counter()
    progress = ProgressCallback(SummaryLog(run_dir, start_steps), t0, eval_callback, checkpoint)
    stop = StopOnSignal()
    callbacks = [*callbacks, progress, stop, *extra_callbacks]
    progress.init_callback(model)
    progress.write()  # the session is on record from its first second

    remaining = cfg.n_timesteps - start_steps
    interrupted = False
    saved_on_signal = None
    try:
        if remaining > 0:
            model.learn(
                total_timesteps=remaining,
                callback=CallbackList(callbacks),
                tb_log_name=cfg.algo.upper(),
                reset_num_timesteps=point is None,
                progress_bar=progress_bar,
            )
    except KeyboardInterrupt:
        interrupted = True
    finally:
        stop.restore()
    if stop.received is not None and not interrupted:
        # SIGINT/SIGTERM: learn() stopped between two env steps; the state is consistent, keep it.
        interrupted = True
        saved_on_signal = checkpoint.save_interrupted()
    if not interrupted:
        if getattr(checkpoint, "model", None) is None:  # learn() never ran: the saved state reached n_timesteps
            checkpoint.init_callback(model)
        checkpoint.save()  # the final state as a checkpoint too: the replay buffer an extension needs
        save_model_and_stats(model, run_dir / "final_model.zip", run_dir / "vecnormalize.pkl")
    progress.write("interrupted" if interrupted else "finished")
    result = TrainResult(
        run_dir=run_dir,
        num_timesteps=int(model.num_timesteps),
        wall_time_s=time.perf_counter() - t0,
        best_mean_reward=float(eval_callback.best_mean_reward),
        last_mean_reward=float(eval_callback.last_mean_reward),
        interrupted=interrupted,
        model=model,
        start_timesteps=start_steps,
        signal=stop.received,
        checkpoint=saved_on_signal,
    )
    venv.close()
    eval_env.close()
    return result


# ---------------------------------------------------------------------------------------------
# Command line
def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("config", nargs="?", help="YAML training config (e.g. configs/ppo_sampling.yaml)")
    parser.add_argument("--seed", type=int, help="override the config's seed")
    parser.add_argument(
        "--n-timesteps",
        type=count_arg,
        help="override the config's n_timesteps; with --resume the run's new total (never below what it has)",
    )
    parser.add_argument("--output", type=Path, help="run folder (default: runs/<config name>)")
    parser.add_argument(
        "--resume", type=Path, metavar="RUN_DIR", help="continue RUN_DIR from its final model or newest checkpoint"
    )
    parser.add_argument("--overwrite", action="store_true", help="replace an existing run folder (only a towfish run)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar (e.g. in logs)")


def _check_resume_dir(run_dir: Path) -> None:
    if run_dir.is_dir():
        if not (run_dir / "config.yaml").is_file():
            raise RunFolderError(f"{run_dir} is not a towfish run: it has no config.yaml")
        return
    if run_dir.exists():
        raise RunFolderError(f"--resume takes a run folder; {run_dir} is a file")
    hint = ""
    if "@" in run_dir.name:
        # RUN@best / RUN@final name a model of a run for `towfish evaluate`; training resumes whole folders.
        hint = "; --resume takes the folder itself (the @best/@final suffix only selects a model for evaluation)"
    raise RunFolderError(f"no run folder {run_dir}{hint}")


def run(args: argparse.Namespace) -> int:
    try:
        if args.resume is not None:
            if args.config or args.seed is not None or args.output is not None or args.overwrite:
                raise ConfigError("--resume RUN_DIR takes its config, seed and folder from RUN_DIR; drop the others")
            run_dir = args.resume
            _check_resume_dir(run_dir)
            cfg = load_config(run_dir / "config.yaml", n_timesteps=args.n_timesteps)
        else:
            if not args.config:
                raise ConfigError("give a config file (towfish train configs/ppo_sampling.yaml) or --resume RUN_DIR")
            cfg = load_config(args.config, seed=args.seed, n_timesteps=args.n_timesteps)
            run_dir = args.output or Path("runs") / Path(args.config).stem
        result = train(
            cfg,
            run_dir,
            resume=args.resume is not None,
            overwrite=args.overwrite,
            progress_bar=not args.no_progress,
        )
    except (ConfigError, RunFolderError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if result.nothing_to_do:
        return 0
    done = result.num_timesteps - result.start_timesteps
    rate = done / result.wall_time_s if result.wall_time_s > 0 else float("nan")
    if result.interrupted:
        saved = f"; saved {result.checkpoint}" if result.checkpoint is not None else ""
        print(
            f"Interrupted at {result.num_timesteps} steps after {result.wall_time_s:.0f} s{saved}; "
            f"continue with: towfish train --resume {run_dir}"
        )
        return 128 + (result.signal or 2)  # the shell's convention: 130 for SIGINT, 143 for SIGTERM
    print(
        f"Done: {result.num_timesteps} steps in {result.wall_time_s:.0f} s ({rate:.0f} steps/s this session); "
        f"best eval return {result.best_mean_reward:.2f}; model in {run_dir / 'final_model.zip'}"
    )
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m towfish_agents.training.train", description=__doc__.splitlines()[0]
    )
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
