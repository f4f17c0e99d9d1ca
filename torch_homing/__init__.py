"""torch-homing: TD-conj(0) (TD learning along conjugate-gradient directions) for PyTorch/TorchRL.

The learner (``LambdaSpec``, ``TDConjLoss``, the run-batched value networks) imports without
MuJoCo; the homing world lives in :mod:`torch_homing.envs` and the trainer in
:mod:`torch_homing.trainers`.
"""

from torch_homing.rendering import preflight as _gl_preflight

_gl_preflight()  # TorchRL imports mujoco: a missing GL backend must fail with our clear message

from torch_homing.conj import LAMBDA_FORMS, LambdaSpec, conj_trace_step  # noqa: E402
from torch_homing.loss import DivergenceError, TDConjLoss  # noqa: E402
from torch_homing.qnet import EnsembleValue, LinearQNetwork, RunBatchedValue  # noqa: E402

__version__ = "0.2.0"

__all__ = [
    "LAMBDA_FORMS",
    "DivergenceError",
    "EnsembleValue",
    "LambdaSpec",
    "LinearQNetwork",
    "RunBatchedValue",
    "TDConjLoss",
    "conj_trace_step",
]
