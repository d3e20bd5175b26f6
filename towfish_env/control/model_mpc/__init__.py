"""Optimal control on any :class:`~towfish_env.models.base.Model` with a symbolic form: the multiple-shooting NLP
(:mod:`~towfish_env.control.model_mpc.nlp`: :class:`ModelProblem`, :func:`period_function`,
:class:`ModelTranscription`) and the nonlinear MPC on it (:mod:`~towfish_env.control.model_mpc.policy`:
:class:`ModelMPCPolicy`)."""

from towfish_env.control.model_mpc.nlp import (
    ModelProblem,
    ModelTranscription,
    SteadyState,
    SteadyStateSolver,
    period_function,
)
from towfish_env.control.model_mpc.policy import ModelMPCPolicy

__all__ = [
    "ModelMPCPolicy",
    "ModelProblem",
    "ModelTranscription",
    "SteadyState",
    "SteadyStateSolver",
    "period_function",
]
