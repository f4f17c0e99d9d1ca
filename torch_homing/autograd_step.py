"""TD-conj's step for any differentiable Q: g_t by autograd, the flat gradient as one row of
:func:`torch_homing.conj.update_`."""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch
from torch import Tensor

from torch_homing import conj
from torch_homing.conj import ConjStep
from torch_homing.support import Support
from torch_homing.td_target import mode_td
from torch_homing.transition import Transition

if TYPE_CHECKING:
    from torch_homing.loss import TDConjLoss


def autograd_step(loss: TDConjLoss, x: Transition, alpha: Tensor) -> ConjStep:
    """One step of any :class:`~torch_homing.qnet.RunBatchedValue` with θ left where it is
    (Δθ in the result's ``update``, flat ``[runs, P]``)."""
    net = loss.value_network
    here, next_values, grad = net.step_values(x.features, x.next_features, x.action)
    q = here.gather(-1, x.action.unsqueeze(-1)).squeeze(-1)
    with torch.no_grad():
        td, alpha, cut = mode_td(loss, x, q, next_values, lambda: here, alpha)
        if loss._any_frozen:  # a frozen run's gradient may not be finite: its trace stays 0
            grad = grad.where(~loss.frozen.unsqueeze(-1), 0.0)
        at = Support(loss._rows, torch.zeros_like(x.action), grad)
        step = conj.update_(loss.rule, loss._buffers, at, td, alpha)
    if cut is not None:
        loss.reset_traces(cut)
    return step


def autograd_step_(loss: TDConjLoss, x: Transition, alpha: Tensor) -> ConjStep:
    """One step of any Q (g_t by autograd) with θ moved in place by α × its step: what
    :meth:`TDConjLoss.step` and the trainer do for a neural Q."""
    step = autograd_step(loss, x, alpha)
    net = loss.value_network
    with torch.no_grad():
        update, start = step.update.view(net.num_runs, -1), 0
        for p in net.parameters():  # flat_params' order
            size = p[0].numel()
            p.add_(update[:, start : start + size].view_as(p))
            start += size
    return step
