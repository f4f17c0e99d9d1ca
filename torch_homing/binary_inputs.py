"""Binary inputs: a 0/1 Q input u (tile coding) given by the indices of its ones, and the
products over them.

With k ones among m inputs (16 tilings and a bias of 20,737), every product of θ or a trace
with u needs k entries, not m. :func:`~torch_homing.conj.linear_conj_step_` and
:class:`~torch_homing.loss.TDConjLoss` (``binary_inputs=True``) use these instead of the
dense products; the sums then run in another order, so their last bits differ. One name
throughout: *binary inputs* for the option, *ones* for the indices ``[runs, k]``.
"""

from __future__ import annotations

import warnings

import torch
from torch import Tensor


def ones_of(u: Tensor, k: int | None = None) -> Tensor:
    """The indices ``[runs, k]`` of the non-zero entries of a 0/1 input ``u [runs, m]`` with
    the same number of ones in every row (tile coding and its bias input), in ascending order."""
    where = u.nonzero()
    runs = u.shape[0]
    k = where.shape[0] // max(runs, 1) if k is None else k
    expected = torch.arange(runs, device=u.device).repeat_interleave(k)
    if where.shape[0] != runs * k or not torch.equal(where[:, 0], expected):
        counts = torch.bincount(where[:, 0], minlength=runs).tolist()
        raise ValueError(
            f"binary_inputs needs the same number of non-zero inputs in every run, got "
            f"{counts}; use binary_inputs=False (env.features.binary_inputs=false) for this input"
        )
    return where[:, 1].view(runs, k)


class RowOnes:
    """u's ones (``ones`` ``[runs, k]``) in each run's row ``action`` of a ``[runs, A, m]``
    tensor: the k entries every product with u touches."""

    def __init__(self, rows: Tensor, action: Tensor, ones: Tensor) -> None:
        self.index = (rows.unsqueeze(-1), action.unsqueeze(-1), ones)
        self.ones = ones

    def dot_values(self, x: Tensor) -> Tensor:
        """x at the ones ``[runs, k]`` of a ``[runs, m]`` tensor."""
        return x.gather(-1, self.ones)

    def dot(self, x: Tensor) -> Tensor:
        """xᵀu per run, for x ``[runs, m]`` (u: 1 at the ones)."""
        return self.dot_values(x).sum(-1)

    def row_values(self, t: Tensor) -> Tensor:
        return t[self.index]

    def row_dot(self, t: Tensor, u: Tensor | None = None) -> Tensor:
        """t(a)ᵀu per run (u's values at the ones, 1 if not given)."""
        values = self.row_values(t)
        return (values if u is None else values * self.dot_values(u)).sum(-1)

    def state_dot(self, t: Tensor) -> Tensor:
        """(Σ_a t(a))ᵀu per run: the state trace's product, over the ones only."""
        index = self.ones.unsqueeze(1).expand(-1, t.shape[1], -1)
        return t.gather(-1, index).sum(1).sum(-1)

    def row_add_(self, t: Tensor, values: Tensor) -> None:
        t.index_put_(self.index, values, accumulate=True)

    def row_set_(self, t: Tensor, values: Tensor) -> None:
        t.index_put_(self.index, values)


_RENAMED = {"active_inputs": ones_of, "RowInputs": RowOnes}


def __getattr__(name: str):  # the 0.2.0 names, for one version
    if name in _RENAMED:
        new = _RENAMED[name].__name__
        msg = f"torch_homing.binary_inputs.{name} is now {new} (the old name goes in 0.4)"
        warnings.warn(msg, DeprecationWarning, stacklevel=2)
        return _RENAMED[name]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
