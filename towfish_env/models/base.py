r"""The model interface: what the LQR, the MPC, the policies and the episode loop need of a plant.

A :class:`Model` describes one family of dynamics (the longitudinal tow-fish of TowFish-v0/v1,
a toy pitch-only model, tomorrow a lateral-directional or 6-DOF one) without gymnasium:

* layouts: the names, units and sizes of the state x, the inputs u and the observation, and the
  actuator sets (which input columns each set drives);
* the nondimensionalization of the cost (x̃ = T_x x, ũ = T_u u, time unit t_s) and the default
  cost weights (Q, R on x̃, ũ), so the LQR and the reward share one quadratic cost;
* the observation codec: :meth:`Model.encode_obs` (state, applied input, speed -> observation)
  and :meth:`Model.decode_obs` (observation -> state, speed, applied input) — what a controller
  reads instead of ``obs[8]``;
* the physics: ``rhs`` ẋ = f(x, u; V̄), :meth:`Model.step` (one control period, compiled),
  :meth:`Model.linearize` (A, B at a point), and the symbolic hook :meth:`Model.casadi_rhs`
  (the same f on CasADi symbols, for the MPC and the optimum).

Models are registered by name (:func:`register_model`) and envs name theirs (:func:`model_for_env`).
"""

from __future__ import annotations

import abc
import dataclasses
from typing import Any, NamedTuple

import numpy as np

__all__ = [
    "Layout",
    "Model",
    "ObsState",
    "get_model",
    "gym_ids",
    "model_for_env",
    "model_names",
    "register_model",
]


@dataclasses.dataclass(frozen=True)
class Layout:
    """Names and units of the entries of one vector (state, inputs or observation)."""

    names: tuple[str, ...]
    units: tuple[str, ...]

    def __post_init__(self) -> None:
        if len(self.names) != len(self.units) or len(set(self.names)) != len(self.names):
            raise ValueError(f"a layout needs one unit per name and unique names, got {self.names} / {self.units}")

    @property
    def size(self) -> int:
        return len(self.names)

    def index(self, name: str) -> int:
        """Position of entry ``name`` (ValueError naming the entries if there is none)."""
        if name not in self.names:
            raise ValueError(f"no entry {name!r}; entries are {self.names}")
        return self.names.index(name)


class ObsState(NamedTuple):
    """An observation batch decoded: physical states, speeds and the applied inputs it carries."""

    x: np.ndarray
    """(n, n_state) physical state."""
    speed: np.ndarray
    """(n,) nominal tow speed V̄ (m/s)."""
    applied: np.ndarray
    """(n, n_input) applied inputs the observation carries (physical units); NaN where it carries none."""


class Model(abc.ABC):
    """One family of dynamics (see the module docstring). Subclasses set the class attributes and
    implement the abstract methods; everything else is derived here."""

    name: str
    state: Layout
    inputs: Layout
    observation: Layout
    actuator_sets: dict[str, tuple[int, ...]]
    """Actuator set -> the input columns it drives (the env's ``actuators`` argument)."""
    speed_range: tuple[float, float]
    default_q: tuple[float, ...]
    """Diagonal of the state weight on x̃ (the reward's and the LQR's)."""
    default_r: tuple[float, ...]
    """Diagonal of the input weight on ũ."""

    # --- sizes ---------------------------------------------------------------------------------
    @property
    def n_state(self) -> int:
        return self.state.size

    @property
    def n_input(self) -> int:
        return self.inputs.size

    @property
    def n_obs(self) -> int:
        return self.observation.size

    def check_actuators(self, actuators: str) -> tuple[int, ...]:
        """The input columns of ``actuators``, or a ValueError naming the allowed sets."""
        if actuators not in self.actuator_sets:
            raise ValueError(f"actuators={actuators!r} is not allowed; choose one of {tuple(self.actuator_sets)}")
        return self.actuator_sets[actuators]

    def observation_batch(self, observation: np.ndarray) -> tuple[np.ndarray, bool]:
        """Observations as a float (n, n_obs) batch, and whether a single (n_obs,) one was given."""
        obs = np.asarray(observation, dtype=float)
        single = obs.ndim == 1
        batch = obs.reshape(1, -1) if single else obs
        if batch.ndim != 2 or batch.shape[1] != self.n_obs:
            raise ValueError(
                f"observation must have shape ({self.n_obs},) or (n, {self.n_obs}) ({self.name} model), got {obs.shape}"
            )
        return batch, single

    # --- parameters, cost scaling ----------------------------------------------------------------
    @abc.abstractmethod
    def default_params(self) -> Any:
        """The nominal physical parameters (a frozen, hashable dataclass)."""

    @abc.abstractmethod
    def default_limits(self) -> Any:
        """The nominal actuator limits (a frozen, hashable dataclass)."""

    @abc.abstractmethod
    def state_scale(self, params: Any, speed: float) -> np.ndarray:
        """Diagonal of T_x, x̃ = T_x x."""

    @abc.abstractmethod
    def input_scale(self, params: Any, speed: float) -> np.ndarray:
        """Diagonal of T_u, ũ = T_u u."""

    @abc.abstractmethod
    def time_scale(self, params: Any, speed: float | np.ndarray) -> float | np.ndarray:
        """The time unit t_s (s) of the nondimensional time t̃ = t / t_s."""

    @abc.abstractmethod
    def action_scale(self, limits: Any, actuators: str) -> np.ndarray:
        """Physical input per unit env action for the used inputs (the env action is u / scale in [−1, 1])."""

    # --- physics -------------------------------------------------------------------------------
    @abc.abstractmethod
    def rhs(self, params: Any, speed: float, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """ẋ = f(x, u) at nominal speed ``speed`` (physical units, no actuator limits)."""

    @abc.abstractmethod
    def linearize(
        self, params: Any, speed: float, x: np.ndarray | None = None, u: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """A = ∂f/∂x, B = ∂f/∂u (physical units) at (x, u), default the trim."""

    @abc.abstractmethod
    def step(self, params: Any, limits: Any, speed: float, x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
        """The state one control period ``dt`` later under the (limited) input ``u`` held over it."""

    def casadi_rhs(self, params: Any) -> Any:
        """CasADi Function ``f(x[n_state], u[n_input], speed) -> xdot`` of :meth:`rhs` (for the MPC)."""
        raise NotImplementedError(f"the {self.name} model has no symbolic (CasADi) form")

    # --- what an optimal-control problem needs beyond the rhs (defaults: nothing) -------------------
    disturbances: Layout = Layout((), ())
    """Known exogenous inputs d of :meth:`casadi_disturbed_rhs` (e.g. a current), by name and unit."""

    def casadi_disturbed_rhs(self, params: Any) -> Any:
        """CasADi Function ``f(x, u, speed, d[n_dist]) -> xdot``: :meth:`casadi_rhs` with the known disturbances
        :attr:`disturbances` (d = 0 gives :meth:`casadi_rhs`). Default: no disturbances."""
        import casadi as ca

        f = self.casadi_rhs(params)
        x, u, v = ca.SX.sym("x", self.n_state), ca.SX.sym("u", self.n_input), ca.SX.sym("speed")
        d = ca.SX.sym("d", self.disturbances.size)
        return ca.Function(f"{self.name}_rhs_d", [x, u, v, d], [f(x, u, v)], ["x", "u", "speed", "d"], ["xdot"])

    def servo_rates(self, limits: Any) -> dict[int, float]:
        """Input column -> slew rate (rad/s) of the inputs :meth:`step` applies through a rate-limited servo (the
        servo ramps from the applied value toward the command at that rate from the start of the period, as
        :func:`towfish_env.physics.dynamics3d.step`). The others act as commanded. Default: none."""
        return {}

    def stops(self, limits: Any) -> dict[int, float]:
        """State column -> |x| at which :meth:`step` stops the state outside the rhs (rail stops); an optimal-control
        problem on :meth:`casadi_rhs` keeps those states inside. Default: none."""
        return {}

    def scales_over_speeds(self, params: Any, speed: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """T_x and T_u over an array of speeds: (..., n_state), (..., n_input) (one call per distinct speed).

        The last call's answer is kept (copies are returned): a controller at a fixed speed asks for
        the same speeds every step."""
        v = np.asarray(speed, dtype=float)
        key = (v.shape, v.tobytes())
        memo = self.__dict__.get("_scales_memo")
        if memo is not None and memo[0] is params and memo[1] == key:
            return memo[2].copy(), memo[3].copy()
        distinct, where = np.unique(v, return_inverse=True)
        tx = np.stack([self.state_scale(params, s) for s in distinct])[where.reshape(-1)]
        tu = np.stack([self.input_scale(params, s) for s in distinct])[where.reshape(-1)]
        tx, tu = tx.reshape(*v.shape, self.n_state), tu.reshape(*v.shape, self.n_input)
        self.__dict__["_scales_memo"] = (params, key, tx.copy(), tu.copy())
        return tx, tu

    def nondimensional_linearization(self, params: Any, speed: float) -> tuple[np.ndarray, np.ndarray]:
        """Ã, B̃ of dx̃/dt̃ = Ã x̃ + B̃ ũ at trim."""
        a_mat, b_mat = self.linearize(params, speed)
        tx = self.state_scale(params, speed)
        tu = self.input_scale(params, speed)
        ts = self.time_scale(params, speed)
        return ts * (tx[:, None] * a_mat / tx[None, :]), ts * (tx[:, None] * b_mat / tu[None, :])

    def design_state(self, params: Any, pitch_deg: float = 15.0) -> np.ndarray:
        """The design disturbance: an initial pitch ``pitch_deg``, at rest at the trim."""
        x0 = np.zeros(self.n_state)
        x0[self.state.index("theta")] = np.radians(pitch_deg)
        return x0

    # --- observation codec -----------------------------------------------------------------------
    @abc.abstractmethod
    def encode_obs(self, params: Any, limits: Any, speed: float, x: np.ndarray, applied: np.ndarray) -> np.ndarray:
        """The observation (float32, (n_obs,)) of state ``x`` with applied inputs ``applied`` at ``speed``."""

    @abc.abstractmethod
    def decode_obs(self, params: Any, limits: Any, observation: np.ndarray) -> ObsState:
        """Physical state, speed and applied inputs of an observation batch (n, n_obs)."""

    # --- for the generic env (towfish_env.models.env) ------------------------------------------------
    obs_high: np.ndarray
    """Observation box bounds (the episode fails outside)."""

    def info(self, params: Any, limits: Any, x: np.ndarray, applied: np.ndarray) -> dict[str, Any]:
        """The episode loop's info keys (``theta_deg``, ..., the saturation flags) at state ``x``."""
        raise NotImplementedError(f"the {self.name} model does not run in the generic env")

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.name!r}: x {self.state.names}, u {self.inputs.names}>"


_MODELS: dict[str, Model] = {}
_ENV_MODELS: dict[str, str] = {}
_GYM_IDS: dict[str, tuple[str, int]] = {}


def register_model(
    model: Model, env_ids: tuple[str, ...] = (), gym_id: str | None = None, max_episode_steps: int = 600
) -> Model:
    """Make ``model`` known by its name, and as the model of the envs ``env_ids``.

    ``gym_id``: the gymnasium id of the generic :class:`towfish_env.models.env.ModelEnv` on this
    model (a new model needs no env module of its own); ``import towfish_env`` registers it
    (:func:`gym_ids`): the physics imports no gymnasium."""
    if not isinstance(model, Model):
        raise TypeError(f"register_model needs a Model, got {type(model).__name__}")
    known = _MODELS.get(model.name)
    if known is not None and known is not model:
        raise ValueError(f"a different model named {model.name!r} is already registered")
    _MODELS[model.name] = model
    for env_id in env_ids:
        _ENV_MODELS[env_id] = model.name
    if gym_id is not None:
        _GYM_IDS[gym_id] = (model.name, int(max_episode_steps))
    return model


def gym_ids() -> dict[str, tuple[str, int]]:
    """Gymnasium id -> (model name, max_episode_steps) of the generic env, for registration."""
    return dict(_GYM_IDS)


def get_model(name: str) -> Model:
    """The registered model ``name`` (ValueError listing the registered ones)."""
    if name not in _MODELS:
        raise ValueError(f"model={name!r} is not registered; choose one of {tuple(_MODELS)}")
    return _MODELS[name]


def model_names() -> tuple[str, ...]:
    return tuple(_MODELS)


def model_for_env(env_id: str) -> Model:
    """The model an env id simulates (ValueError for an env without a registered model)."""
    name = _ENV_MODELS.get(env_id.split(":")[-1])
    if name is None:
        raise ValueError(f"env {env_id!r} has no registered model; known: {tuple(_ENV_MODELS)}")
    return _MODELS[name]
