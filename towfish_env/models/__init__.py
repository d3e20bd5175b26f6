"""Plant models behind one interface (:class:`~towfish_env.models.base.Model`): layouts, the
observation codec, the compiled step, the linearization and the symbolic (CasADi) form.

Registered here: ``longitudinal`` (TowFish-v0/v1, TowFishWaves-v1: :mod:`.longitudinal`), the
toy ``pitch`` model (TowFishPitch-v0 on the generic env: :mod:`.pitch`) and the 6-DOF ``towfish3d``
(TowFish3D-v0: :mod:`.towfish3d`). A new model is one module
in this package and one import line below (see docs/architecture.md).
"""

from towfish_env.models.base import (
    Layout,
    Model,
    ObsState,
    get_model,
    gym_ids,
    model_for_env,
    model_names,
    register_model,
)
from towfish_env.models.longitudinal import LONGITUDINAL
from towfish_env.models.pitch import PITCH
from towfish_env.models.towfish3d import TOWFISH3D

__all__ = [
    "LONGITUDINAL",
    "PITCH",
    "TOWFISH3D",
    "Layout",
    "Model",
    "ObsState",
    "get_model",
    "gym_ids",
    "model_for_env",
    "model_names",
    "register_model",
]
