"""towfish_env: a towed sensor platform (tow-fish) as a Gymnasium environment, with its LQR.

Importing the package registers ``TowFish-v0``, ``TowFish-v1`` (v0 plus fin added mass,
tail pitch damping, the exact fin rate limit, angular-impulse kicks, the nose-aft cable geometry
and optional coefficient randomization: :mod:`towfish_env.envs.towfish_v1`) and ``TowFishWaves-v1``
(TowFish-v1 behind a depressor moving with a seeded sea, on an elastic secondary cable:
:mod:`towfish_env.envs.towfish_waves_v1`; superseded), ``TowFishWaves-v2`` (the dynamic two-stage tow
of :mod:`towfish_env.sea.tow`: :mod:`towfish_env.envs.towfish_waves_v2`) and the models of :mod:`towfish_env.models`
that run on the generic env (``TowFishPitch-v0``, a toy pitch-only model), and ``TowFish3D-v0`` (the 6-DOF fish
with a rudder and a lateral moving mass: :mod:`towfish_env.envs.towfish3d_v0`);
``gym.make("towfish_env:TowFish-v0")`` imports it for you, which is the id to use in spawned
subprocess workers (they do not import it).
"""

from gymnasium.envs.registration import register, registry

from towfish_env.physics.parameters import SPEED_RANGE, ActuatorLimits, Disturbances, TowFishParams

__all__ = ["MAX_EPISODE_STEPS", "SPEED_RANGE", "ActuatorLimits", "Disturbances", "TowFishParams"]
__version__ = "0.1.0"

MAX_EPISODE_STEPS = 600
"""60 s at the 10 Hz control rate: several closed-loop settling times at 0.5 m/s."""

ENVS = {
    # id: (entry point, vector entry point or None, constructor kwargs)
    "TowFish-v0": ("envs.towfish_v0:TowFishEnv", "envs.vector:TowFishVectorEnv", {}),
    "TowFish-v1": ("envs.towfish_v1:TowFishV1Env", "envs.towfish_v1:make_vector_v1", {}),
    "TowFishWaves-v1": ("envs.towfish_waves_v1:TowFishWavesEnv", "envs.towfish_waves_v1:TowFishWavesVectorEnv", {}),
    "TowFishWaves-v2": (
        "envs.towfish_waves_v2:TowFishWavesV2Env",
        "envs.towfish_waves_v2:TowFishWavesV2VectorEnv",
        {},
    ),
    # the 6-DOF fish with a rudder and a lateral moving mass (towfish_env.physics.dynamics3d)
    "TowFish3D-v0": ("envs.towfish3d_v0:TowFish3DEnv", "envs.towfish3d_v0:TowFish3DVectorEnv", {}),
    # the toy pitch-only model on the generic env of towfish_env.models
    "TowFishPitch-v0": ("models.env:ModelEnv", None, {"model": "pitch"}),
}
"""The registered envs, by entry-point string (registering imports no physics and no numba)."""

for _id, (_entry, _vector, _kwargs) in ENVS.items():
    if _id not in registry:
        register(
            id=_id,
            entry_point=f"towfish_env.{_entry}",
            vector_entry_point=None if _vector is None else f"towfish_env.{_vector}",
            kwargs=_kwargs,
            max_episode_steps=MAX_EPISODE_STEPS,
        )

# The flat module names of earlier releases keep importing (deprecated) as their new homes.
from towfish_env._compat import install_aliases  # noqa: E402

install_aliases("towfish_env.")
