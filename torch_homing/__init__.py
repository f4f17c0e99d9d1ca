"""torch-homing: TD-conj(0) (TD learning along conjugate-gradient directions) for PyTorch/TorchRL.

The learner (``LambdaSpec``, ``TDConjLoss``, the run-batched value networks) imports without
MuJoCo; the homing world lives in :mod:`torch_homing.envs` and the trainer in
:mod:`torch_homing.trainers`.

The names below load on first use (``from torch_homing import TDConjLoss`` as before), so that
importing one submodule (the report's config reading) does not load TorchRL. Before anything
imports TorchRL, which imports mujoco, the GL backend is checked, so a missing one fails with
:mod:`.rendering`'s clear message.
"""

from importlib import import_module as _import_module
from typing import TYPE_CHECKING

from torch_homing import rendering as _rendering

_rendering.configure_gl_backend()  # (environment variables only) before anything imports mujoco
_rendering.preflight_before_torchrl()

__version__ = "0.3.0"

#: each public name and the module that defines it
_HOMES = {
    "LAMBDA_FORMS": "conj",
    "LambdaSpec": "conj",
    "conj_trace_step": "conj",
    "DivergenceError": "loss",
    "MissingKeyError": "loss",
    "TDConjLoss": "loss",
    "EnsembleValue": "qnet",
    "LinearQNetwork": "qnet",
    "RunBatchedValue": "qnet",
}

if TYPE_CHECKING:
    from torch_homing.conj import LAMBDA_FORMS, LambdaSpec, conj_trace_step
    from torch_homing.loss import DivergenceError, MissingKeyError, TDConjLoss
    from torch_homing.qnet import EnsembleValue, LinearQNetwork, RunBatchedValue


def __getattr__(name: str):
    if name in _HOMES:
        return getattr(_import_module(f"torch_homing.{_HOMES[name]}"), name)
    raise AttributeError(f"module 'torch_homing' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *_HOMES} - {"TYPE_CHECKING"})


__all__ = [
    "LAMBDA_FORMS",
    "DivergenceError",
    "EnsembleValue",
    "LambdaSpec",
    "LinearQNetwork",
    "MissingKeyError",
    "RunBatchedValue",
    "TDConjLoss",
    "conj_trace_step",
]
