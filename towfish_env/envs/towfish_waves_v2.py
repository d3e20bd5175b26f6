"""TowFishWaves-v2: TowFish-v1 at the end of a dynamic two-stage tow in a seeded irregular sea.

Ship's stern (seeded RAO-driven heave, as v1) → primary cable with drag → depressor (a body) →
secondary cable with drag → fish's nose, all one lumped-mass chain (:mod:`towfish_env.sea.tow`) stepped
with the fish, coupled both ways (the chain linearly implicit, the fish by RK4, in each sub-step).
With ``cable="moordyn"`` MoorDyn (v2) carries the same lines and depressor instead
(:class:`towfish_env.sea.tow.reference.MoorDynTow`), the fish stepped here on its nose force.
TowFishWaves-v1 is unchanged and superseded: its depressor motion is prescribed from a straight
drag-free primary cable and its secondary cable is a straight spring or an unconverged drag-loaded
chain (docs/waves.md).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from gymnasium import spaces

from towfish_env.envs import env_kernel
from towfish_env.envs import tow_kernel as step
from towfish_env.envs.env_kernel import C_FBAR, C_VBAR, N_OBS
from towfish_env.envs.towfish_v0 import RK4_STABLE_STEP
from towfish_env.envs.towfish_v1 import TowFishV1Env
from towfish_env.envs.towfish_waves_v1 import _UNSET, TENSION_OBS_BOUND, TowFishWavesEnv, _dataclass_arg, check_sea
from towfish_env.envs.vector import TowFishVectorEnv
from towfish_env.physics import dynamics
from towfish_env.physics.parameters import Vessel, check_flag, check_range
from towfish_env.sea import cable, waves
from towfish_env.sea.cable import waves_width
from towfish_env.sea.tow import chain, system
from towfish_env.sea.tow.reference import MoorDynError, MoorDynTow, check_moordyn_rig, free_point_nodes
from towfish_env.sea.tow.rig import TowRig, rig_arg

MODEL_TOW = 3.0
"""W_CONSTANT of a v2 row (the v1 kernels do not run on it)."""
ORBITAL_MARGIN = 2.0
"""Relative water speed added to the top tow speed in the drag's stable-step bound (m/s): the stern's
and the nodes' own wave-driven velocities (σ ≈ 1 m/s at the stern in sea state 6)."""
INTEGRATORS = {"implicit": system.SCHEME_IMPLICIT, "rk4": system.SCHEME_RK4}
"""The chain's integrators: ``"implicit"`` (default) the fish by RK4 and the chain linearly implicit in
each sub-step; ``"rk4"`` everything in one explicit RK4 (the reference, 100 sub-steps for the default rig)."""
IMPLICIT_SUBSTEPS = 5
"""Default sub-steps per 0.1 s control period with ``integrator="implicit"``: TowFish-v0's."""
CABLES = ("chain", "moordyn")
"""What carries the lines and the depressor: ``"chain"`` (default) the compiled lumped-mass chain of
:mod:`towfish_env.sea.tow`; ``"moordyn"`` MoorDyn, the same discretization in an independent code."""
MOORDYN_COUPLING_S = 0.01
"""Default coupling step with ``cable="moordyn"`` (s): MoorDyn and the fish exchange the nose's state
and force every 10 ms (the step of the agreement in docs/waves.md)."""
WAVE_INFO_V2 = ("tension_N", "cable_slack", "depressor_x_m", "depressor_z_m", "along_track_m", "stern_tension_N")


def required_substeps(rig: TowRig, dt: float, speed_max: float) -> tuple[int, float]:
    """Fewest RK4 sub-steps per control period for the rig's fastest rate, and that rate (1/s)."""
    seg, node, _ = chain.pack(rig)
    rate = system.fastest_rate(seg, node, speed_max + ORBITAL_MARGIN)
    return math.ceil(dt * rate / RK4_STABLE_STEP), rate


def implicit_required_substeps(rig: TowRig, p: np.ndarray, dt: float) -> tuple[int, float]:
    """Fewest sub-steps per control period with ``integrator="implicit"`` and the rate (1/s) that sets
    them: the chain is implicit, but the fish's RK4 feels the nose segment explicitly, its EA branch
    (EA / l0) on the fish's inverse mass at the nose, 1 / min(m1, m3) + (l/2)² / J."""
    seg, _, _ = chain.pack(rig)
    k = seg[-1, chain.S_EA] / seg[-1, chain.S_L0]
    inv_mass = 1.0 / min(p[dynamics.P_M1], p[dynamics.P_M3]) + (0.5 * p[dynamics.P_L]) ** 2 / p[dynamics.P_J]
    rate = 2.0 * math.sqrt(k * inv_mass)
    return math.ceil(dt * rate / RK4_STABLE_STEP), rate


class TowFishWavesV2Env(TowFishWavesEnv):
    r"""
    ## Description

    TowFish-v1's fish (spaces, reward, limits, kicks, episode end) at the end of a two-stage tow
    that is simulated, not prescribed: the seeded sea moves the ship's stern (as in v1), a 150 m
    primary cable with drag carries it to a depressor body, and a 50 m secondary cable with drag,
    weight and a rope's low-load softness joins the depressor to the fish's nose. The secondary
    tension acts on the depressor and the fish; nothing is prescribed below the stern. Method,
    MoorDyn comparison and convergence: docs/waves.md.

    ## Observation Space

    As TowFishWaves-v1 (nine values; ``observe_tension=True`` adds the load-cell tension T/F̄ − 1).

    ## Info

    TowFish-v1's keys plus ``tension_N`` (the load on the fish at its nose: the last segment's
    tension plus its half segment's weight and drag, what a load cell at the tow point reads),
    ``cable_slack`` (the nose segment slack at the step's end), ``depressor_x_m``, ``depressor_z_m``
    (depressor displacement from its static position, forward and down), ``along_track_m`` (ξ) and
    ``stern_tension_N`` (the ship's load).

    ## Arguments (besides TowFish-v1's)

    * ``sea_state`` / ``waves``, ``vessel``, ``observe_tension``, ``wave_ramp_s``: as v1.
    * ``rig``: a :class:`towfish_env.sea.tow.rig.TowRig`, a preset name (``"floated"``, default: a
      0.3 N/m tether with a 10 N float 15 m from the fish; ``"lazy"``, ``"neutral"``) or a dict of
      TowRig's fields.
    * ``cable``: ``"chain"`` (default): the compiled lumped-mass chain; ``"moordyn"``: MoorDyn
      (``pip install moordyn``, v2.7) carries the same lines, depressor and floats from the same
      static shape and the same seeded stern motion, the fish stepped here by RK4 on MoorDyn's nose
      force, held over each sub-step (single env only; ≈ 175× slower, docs/waves.md). A failed or
      non-finite MoorDyn step ends the episode as a non-finite state (the state restored) with the
      error in ``info["moordyn_error"]``. ``close()`` frees MoorDyn and its temporary input folder.
    * ``integrator`` (``cable="chain"`` only): ``"implicit"`` (default): per sub-step the fish by
      RK4, then the chain by a linearly implicit Euler step
      (:func:`towfish_env.sea.tow.implicit.chain_implicit`), 5 sub-steps; ``"rk4"``: fish and chain
      in one explicit RK4 (the reference; 100 sub-steps for the default rig).
    * ``n_substeps``: sub-steps per control period; ``None`` (default): 5 for ``"implicit"`` (more if
      the nose segment's stiffness on the fish needs it, :func:`implicit_required_substeps`), the
      fewest the rig's stiffest segment and fastest drag allow for ``"rk4"``
      (:func:`required_substeps`); with ``cable="moordyn"`` the coupling steps (one MoorDyn step
      and one RK4 step of the fish each; default dt / :data:`MOORDYN_COUPLING_S`, at least the nose
      segment's bound of :func:`implicit_required_substeps`, the force being explicit); fewer is refused.

    ## Version History

    * v2: the dynamic two-stage tow of :mod:`towfish_env.sea.tow`.
    * v1: prescribed depressor on a straight primary cable, straight or lumped secondary cable
      (superseded; kept bit for bit).
    """

    def __init__(
        self,
        render_mode: str | None = None,
        sea_state: Any = _UNSET,
        waves: Any = None,
        rig: Any = "floated",
        vessel: Vessel | dict | None = None,
        observe_tension: bool = False,
        wave_ramp_s: float = 10.0,
        n_substeps: int | None = None,
        integrator: str | None = None,
        cable: str = "chain",
        **kwargs: Any,
    ) -> None:
        self._md: MoorDynTow | None = None
        self.rig = rig_arg(rig)
        if not isinstance(cable, str):
            raise TypeError(f"cable must be one of {CABLES}, got {cable!r} ({type(cable).__name__})")
        if cable not in CABLES:
            raise ValueError(f"cable={cable!r} is not allowed; choose one of {CABLES}")
        if cable == "moordyn":
            check_moordyn_rig(self.rig)
        if cable == "moordyn" and integrator is not None:
            raise ValueError(
                f"integrator={integrator!r} applies to cable='chain' only: with cable='moordyn' MoorDyn integrates "
                f"the lines (RK4 at dtM = 0.5 ms); leave integrator unset"
            )
        if cable == "chain" and integrator is None:
            integrator = "implicit"
        if cable == "chain" and integrator not in INTEGRATORS:
            raise ValueError(f"integrator must be one of {sorted(INTEGRATORS)}, got {integrator!r}")
        self.integrator = integrator
        self.cable = cable
        if cable == "moordyn":
            try:
                import moordyn  # noqa: F401
            except ImportError as err:
                raise ValueError("cable='moordyn' needs the moordyn package: pip install moordyn") from err
        dt = kwargs.get("dt", 0.1)
        speed = kwargs.get("speed")
        top = 3.0 if speed is None else float(np.max(speed))
        dt_s = float(dt) if isinstance(dt, (int, float)) else 0.1
        given = n_substeps
        if cable == "moordyn" and n_substeps is None:
            n_substeps = max(1, math.ceil(dt_s / MOORDYN_COUPLING_S - 1e-9))
        if integrator == "rk4":
            need, rate = required_substeps(self.rig, dt_s, top)
            if n_substeps is None:
                n_substeps = max(need, 5)
            self._check_substeps(n_substeps, need, rate, "stiffest segment or fastest drag", dt)
        elif n_substeps is None:
            n_substeps = IMPLICIT_SUBSTEPS
        TowFishV1Env.__init__(self, render_mode=render_mode, n_substeps=n_substeps, **kwargs)
        if integrator != "rk4":  # the fish's parameters are known now
            need, rate = implicit_required_substeps(self.rig, self._cfg[: dynamics.N_PARAMS], dt_s)
            if given is None and need > n_substeps:
                TowFishV1Env.__init__(self, render_mode=render_mode, n_substeps=need, **kwargs)
            self._check_substeps(self.n_substeps, need, rate, "the nose segment's EA branch on the fish", dt)
        self.sea = check_sea(sea_state, waves)
        self.vessel = _dataclass_arg("vessel", Vessel, vessel)
        self.observe_tension = check_flag("observe_tension", observe_tension)
        self.wave_ramp_s = check_range("wave_ramp_s", wave_ramp_s, 0.0, 600.0)
        self._seg, self._node, self._dep = chain.pack(self.rig)
        n_comp = 0 if self.sea is None else self.sea.n_components
        self._base = waves_width(n_comp)  # (the argument cable shadows the module here)
        self._waves = np.zeros((1, self._base + system.block_width(self._seg.shape[0])))
        self._trim_cache: dict[float, np.ndarray] = {}
        if self.observe_tension:
            low = np.append(self.observation_space.low, -1.0).astype(np.float32)
            high = np.append(self.observation_space.high, TENSION_OBS_BOUND).astype(np.float32)
            self.observation_space = spaces.Box(low, high, dtype=np.float32)
            self._obs = np.zeros((1, N_OBS + 1), dtype=np.float32)

    def _check_substeps(self, n_substeps: Any, need: int, rate: float, what: str, dt: Any) -> None:
        if isinstance(n_substeps, (int, np.integer)) and not isinstance(n_substeps, bool) and n_substeps < need:
            scheme = f"integrator={self.integrator!r}" if self.cable == "chain" else "cable='moordyn'"
            raise ValueError(
                f"n_substeps={n_substeps} is below the rig's stable step for {scheme}: its "
                f"fastest rate {rate:.4g} 1/s ({what}) needs n_substeps >= {need} at dt={dt:g}; use "
                f"n_substeps=None, or fewer segments (primary.segments={self.rig.primary.segments}, "
                f"secondary.segments={self.rig.secondary.segments})"
            )

    def _fill_row(self, row: np.ndarray, vbar: float, fbar: float) -> None:
        """Calm row: constants, the static tow block at (V̄, F̄) (cached per speed)."""
        row[:] = 0.0
        row[cable.W_RAMP] = self.wave_ramp_s
        row[cable.W_CONSTANT] = MODEL_TOW
        row[cable.W_FBAR] = fbar
        key = (vbar, fbar)
        block = self._trim_cache.get(key)
        if block is None:
            block = np.zeros(self._waves.shape[1] - self._base)
            system.write_block(block, self._seg, self._node, self._dep, INTEGRATORS[self.integrator or "implicit"])
            res = system.trim_block(block, self._cfg[: len(self._cfg)], vbar, fbar)
            if not res <= 1e-9:
                raise ValueError(f"rig: no static towing shape at {vbar:g} m/s (fixed point residual {res:.3g})")
            if len(self._trim_cache) < 64:
                self._trim_cache[key] = block
        row[self._base :] = block

    def _fill_sea(self, row: np.ndarray, rng: np.random.Generator, vbar: float) -> None:
        if self.sea is None:
            return
        real = waves.realize(self.sea, rng)
        we, heave = step.stern_amplitudes(real.omega, real.amplitude, real.phase, vbar, self.vessel)
        step.write_stern(row, we, heave, self.dt)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        _, info = TowFishV1Env.reset(self, seed=seed, options=options)
        vbar, fbar = float(self._work[0, C_VBAR]), float(self._work[0, C_FBAR])
        row = self._waves[0]
        self._fill_row(row, vbar, fbar)
        self._fill_sea(row, self.np_random, vbar)
        step.reset_tow_rows(self._waves, self._work, self._cfg, np.zeros(1, dtype=np.int64), self._base)
        if self.cable == "moordyn":
            self._reset_moordyn(vbar)
        if self.observe_tension:
            self._obs[0, N_OBS] = self._tension_obs()
        info.update(self._wave_info())
        return self._obs[0].copy(), info

    def _free_nodes(self) -> np.ndarray:
        """(S − 1, 4) view of the free nodes' x, z, ẋ, ż in the tow block."""
        tow = self._waves[0, self._base :]
        a = system.node_states(tow)
        return tow[a : a + 4 * (self._seg.shape[0] - 1)].reshape(-1, 4)

    def _reset_moordyn(self, vbar: float) -> None:
        """MoorDyn's free nodes at the chain's reset state (the static shape moved with the stern); the
        system is built again only when the speed (its current) changes."""
        tow = self._waves[0, self._base :]
        nodes = self._free_nodes()
        if self._md is None or self._md.vbar != vbar:
            self._close_moordyn()
            guesses = {k: tuple(nodes[k - 1, :2]) for k in free_point_nodes(self.rig)}
            stern = (float(tow[system.T_SX]), float(tow[system.T_SZ]))
            nose = (0.5 * self.params.length, 0.0)
            self._md = MoorDynTow(self.rig, vbar, stern, nose, guesses, initial_conditions=False)
            self._y = np.empty(8)
            self._acc = np.empty(step.H_WIDTH)
            self._ends = np.empty(8)
            self._prev = np.empty((1, dynamics.N_STATE + 1))
        self._md.set_free_nodes(nodes)
        self._md_state = self._md.save()
        self._md_error: str | None = None

    def _close_moordyn(self) -> None:
        if self._md is not None:
            self._md.close()
            self._md = None

    def close(self) -> None:
        self._close_moordyn()
        super().close()

    def _tension_obs(self) -> float:
        row = self._waves[0]
        return float(np.clip(row[cable.W_TENSION] / max(row[cable.W_FBAR], 1e-12) - 1.0, -1.0, TENSION_OBS_BOUND))

    def depressor_state(self) -> tuple[float, float]:
        """The depressor's position (x, z) in the fish frame (m)."""
        tow = self._waves[0, self._base :]
        n = int(tow[system.T_NSEG])
        a = system.T_HEAD + n * chain.S_WIDTH + (n + 1) * chain.N_WIDTH + 4 * (self._dep - 1)
        return float(tow[a]), float(tow[a + 1])

    def _wave_info(self) -> dict[str, Any]:
        row = self._waves[0]
        tow = row[self._base :]
        dx, dz = self.depressor_state()
        return {
            "tension_N": float(row[cable.W_TENSION]),
            "cable_slack": bool(row[cable.W_SLACK] != 0.0),
            "depressor_x_m": dx - float(tow[system.T_DEPX]),
            "depressor_z_m": dz - float(tow[system.T_DEPZ]),
            "along_track_m": float(row[cable.W_XI]),
            "stern_tension_N": float(tow[system.T_TOP]),
        }

    def _step_kernel(self, action: np.ndarray) -> int:
        if action.dtype != np.float64:  # one compiled signature: the kernel's compile is long
            action = action.astype(np.float64)
        if self.cable == "moordyn":
            bad = self._step_moordyn(action)
        else:
            bad = step.step_tow_single(self._work, self._obs, action, self._cfg, self._waves, self._base)
        if self.observe_tension:
            self._obs[0, N_OBS] = self._tension_obs()
        return bad

    def _step_moordyn(self, action: np.ndarray) -> int:
        """One control period with MoorDyn carrying the lines: per sub-step one MoorDyn step with the
        ends' states at its start, then one RK4 step of the fish under the nose force MoorDyn
        returned. The tow block mirrors MoorDyn's free nodes after the period; a MoorDyn failure
        makes the fish's state non-finite, so the env kernel's check ends the episode and restores it
        (MoorDyn restored to the period's start)."""
        row = self._waves[0]
        tow = row[self._base :]
        xi_before = float(row[cable.W_XI])
        y, acc, ends = self._y, self._acc, self._ends
        bad = step.begin_held_period(self._work, action, self._cfg, self._prev, row, y, acc, ends)
        if bad >= 0:
            return bad
        md = self._md
        h = self.dt / self.n_substeps
        self._md_error = None
        try:
            for j in range(self.n_substeps):
                _, fn = md.step(ends[0:2], ends[2:4], ends[4:6], ends[6:8], h)
                step.held_substep(y, j, self._work, self._cfg, row, acc, fn[0], fn[1], ends)
            state = md.save()
            nodes = md.free_nodes(state)
            if not np.isfinite(nodes).all():
                raise MoorDynError(f"MoorDyn's nodes are not finite at t = {md.t:.4g} s")
        except MoorDynError as err:
            self._md_error = str(err)
            y[0] = math.nan
        if step.end_held_period(self._work, self._obs, self._prev, self._cfg, row, y, acc, xi_before):
            md.load(self._md_state)
            return -1
        self._free_nodes()[:] = nodes
        row[cable.W_TENSION] = math.hypot(fn[0], fn[1])
        row[cable.W_SLACK] = 1.0 if md.nose_stretch() <= 0.0 else 0.0
        tow[system.T_TOP] = md.stern_tension()
        self._md_state = state
        return -1

    def _step_info(self, w: list[float]) -> dict[str, Any]:
        info = super()._step_info(w)
        if self.cable == "moordyn" and self._md_error is not None:
            info["moordyn_error"] = self._md_error
        return info


class TowFishWavesV2VectorEnv(TowFishVectorEnv):
    """N TowFishWaves-v2 in lock-step (``gym.make_vec("TowFishWaves-v2", N,
    vectorization_mode="vector_entry_point")``): TowFishVectorEnv's conventions, each row's sea drawn
    from its own generator as the single env draws it, the same compiled step. Info adds the (N,)
    arrays of :data:`WAVE_INFO_V2`."""

    env_class = TowFishWavesV2Env

    def __init__(self, num_envs: int = 1, **kwargs: Any) -> None:
        if kwargs.get("cable", "chain") != "chain":
            raise ValueError(
                f"cable={kwargs['cable']!r} is supported by the single env only (gym.make('TowFishWaves-v2', "
                f"cable='moordyn')); the batched env runs cable='chain'"
            )
        super().__init__(num_envs=num_envs, **kwargs)
        t = self.template
        self._waves = np.zeros((self.num_envs, t._waves.shape[1]))
        if t.observe_tension:
            self._obs = np.zeros((self.num_envs, N_OBS + 1), dtype=np.float32)
        n = t._seg.shape[0]
        b = t._base
        node0 = b + system.T_HEAD + n * chain.S_WIDTH + (n + 1) * chain.N_WIDTH + 4 * (t._dep - 1)
        self._info_cols = [cable.W_TENSION, cable.W_SLACK, node0, node0 + 1, cable.W_XI, b + system.T_TOP]
        self._static_cols = [b + system.T_DEPX, b + system.T_DEPZ]

    def _reset_rows(self, rows: np.ndarray, options: dict[str, Any]) -> None:
        super()._reset_rows(rows, options)
        if rows.shape[0] == 0:
            return
        t = self.template
        for e in rows:
            vbar, fbar = float(self._work[e, C_VBAR]), float(self._work[e, C_FBAR])
            t._fill_row(self._waves[e], vbar, fbar)
            t._fill_sea(self._waves[e], self._rngs[e], vbar)
        step.reset_tow_rows(self._waves, self._work, self._cfg, rows.astype(np.int64), t._base)
        if t.observe_tension:
            self._obs[rows, N_OBS] = self._tension_obs(rows)

    def _tension_obs(self, rows: np.ndarray | slice) -> np.ndarray:
        w = self._waves[rows]
        return np.clip(w[:, cable.W_TENSION] / np.maximum(w[:, cable.W_FBAR], 1e-12) - 1.0, -1.0, TENSION_OBS_BOUND)

    def _step_kernel(self, flat: np.ndarray, stepping: np.ndarray) -> int:
        if self._rng_list is None:
            self._rng_list = env_kernel.rng_list(self._rngs)
        t = self.template
        bad = step.step_tow_vector(self._work, self._obs, flat, self._cfg, self._rng_list, stepping, self._waves,
                                   t._base)  # fmt: skip
        if t.observe_tension:
            self._obs[:, N_OBS] = self._tension_obs(slice(None))
        return bad

    def _infos(self, rows: np.ndarray, terminated: np.ndarray | None) -> dict[str, Any]:
        infos = super()._infos(rows, terminated)
        mask = infos["_speed"]
        block = self._waves[:, self._info_cols].T.copy()
        block[2:4] -= self._waves[:, self._static_cols].T
        if not mask.all():
            block[:, ~mask] = 0.0
        for k, key in enumerate(WAVE_INFO_V2):
            array = block[k] != 0.0 if key == "cable_slack" else block[k]
            infos[key], infos[f"_{key}"] = array, mask.copy()
        return infos
