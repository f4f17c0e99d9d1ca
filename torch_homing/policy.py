"""The paper's behaviour policy (section 4.7) and its per-episode schedules (SPEC §3)."""

from __future__ import annotations

from typing import Any, Literal

import torch
from torch import Tensor, nn


def decay_schedule(value0: float, n0: float, episode: Tensor | int) -> Tensor:
    """value0 · (n0 + 1) / (n0 + episode), episode counted from 1 (eq. 60; Table 1's α_ep, ε_ep).

    ``n0`` is in episodes (Table 1: n_0 = 0.75·EP for α, n_0ε = 0.5·EP for ε).
    """
    episode = torch.as_tensor(episode, dtype=torch.float64)
    if (episode < 1).any():
        raise ValueError(f"episodes are counted from 1, got {episode.min().item()}")
    return value0 * (n0 + 1.0) / (n0 + episode)


TieBreak = Literal["random", "first"]


class GibbsEpsilonGreedy(nn.Module):
    """π(a|s) = w·Gibbs(a) + (1−w)·ε-greedy(a), with w = ½ by default (eq. 57, normalised).

    Eq. 57 adds two distributions; weighting them by ½ each makes one (SPEC §3). The Gibbs part
    is a softmax of Q/τ, computed stably; ``gibbs_weight=0`` is plain ε-greedy (the after-learning
    policy). Runs are batched: ``action_value`` is ``[runs, A]``, ``epsilon`` ``[runs]``.

    Ties are broken at random: the ε-greedy part gives its 1 − ε to every tied maximum in equal
    shares, and one draw from the policy's own ``generator`` picks the action (each run its own
    draw), so with θ = 0 no action is favoured.

    ``ties="first"`` gives the first tied maximum the whole 1 − ε instead, as TorchRL's
    ``QValueActor`` does (for comparisons with it).

    Returns ``(action [runs], explored [runs])``; ``explored`` marks actions that are not a
    greedy one (the paper's exploration share, Fig. 6c).

    Example:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from tensordict.nn import TensorDictModule
        >>> from torch_homing.policy import GibbsEpsilonGreedy
        >>> policy = TensorDictModule(GibbsEpsilonGreedy(seed=0),
        ...     in_keys=["action_value", "epsilon"], out_keys=["action", "explored"])
        >>> td = policy(TensorDict({"action_value": torch.tensor([[0., 5., 0.]]),
        ...                          "epsilon": torch.tensor([0.])}, batch_size=[1]))
        >>> td["action"].shape
        torch.Size([1])
    """

    #: draws made per run at a time with ``run_seeds`` (one generator call per run per block)
    BLOCK = 64

    def __init__(
        self,
        tau: float = 1.0,
        gibbs_weight: float = 0.5,
        seed: int = 0,
        device: torch.device | str = "cpu",
        run_seeds: list[int] | None = None,
        ties: TieBreak = "random",
    ) -> None:
        super().__init__()
        if tau <= 0:
            raise ValueError(f"the Gibbs temperature tau must be > 0, got {tau}")
        if not 0.0 <= gibbs_weight <= 1.0:
            raise ValueError(f"gibbs_weight must lie in [0, 1], got {gibbs_weight}")
        if ties not in ("random", "first"):
            raise ValueError(f"ties must be 'random' or 'first', got {ties!r}")
        self.tau, self.gibbs_weight, self.ties = tau, gibbs_weight, ties
        self._levels_key: tuple | None = None
        self._levels: tuple[Tensor, Tensor] = ()  # type: ignore[assignment]
        self.generator = torch.Generator(device=device).manual_seed(seed)
        # run_seeds: each run (row) its own stream, so a run's actions do not depend on which
        # other runs share its batch (a study's α grid equals separate jobs)
        self.run_generators = [
            torch.Generator(device=device).manual_seed(seed * 1_000_003 + s)
            for s in (run_seeds or [])
        ]
        self._block: Tensor | None = None  # [runs, BLOCK, A] Exp(1) draws, used row by row
        self._used = torch.zeros(len(self.run_generators), dtype=torch.long)  # per run

    def probabilities(self, action_value: Tensor, epsilon: Tensor) -> Tensor:
        return self._probabilities(action_value, epsilon)[0]

    def _probabilities(self, action_value: Tensor, epsilon: Tensor) -> tuple[Tensor, Tensor]:
        """π(·|s) ``[runs, A]`` and which actions are greedy ``[runs, A]`` (every tied maximum)."""
        low, high = self._epsilon_greedy_levels(epsilon, action_value)
        greedy = action_value == action_value.amax(-1, keepdim=True)
        if self.ties == "first":  # TorchRL's QValueActor: the first tied maximum only
            greedy = torch.zeros_like(greedy).scatter_(
                -1, action_value.argmax(-1, keepdim=True), True
            )
        # ε/A everywhere, plus (1 − ε) shared by the tied greedy actions: ties at random, drawn
        # by the same race as every action, so a tie costs no extra draw
        share = (high - low) / greedy.sum(-1, keepdim=True).clamp_min(1)
        eps_greedy = torch.addcmul(low, greedy.to(action_value.dtype), share)
        if self.gibbs_weight == 0.0:
            return eps_greedy, greedy
        logits = action_value if self.tau == 1.0 else action_value / self.tau  # x/1 is x
        gibbs = torch.softmax(logits, dim=-1)
        return self.gibbs_weight * gibbs + (1.0 - self.gibbs_weight) * eps_greedy, greedy

    def _epsilon_greedy_levels(
        self, epsilon: Tensor, action_value: Tensor
    ) -> tuple[Tensor, Tensor]:
        """ε/A and ε/A + (1 − ε), ``[runs, 1]``: kept while ``epsilon`` is the very same,
        unmodified tensor (the trainer changes ε only between episodes)."""
        key = (
            epsilon,
            getattr(epsilon, "_version", None),
            action_value.shape,
            action_value.dtype,
            action_value.device,
        )
        cached = self._levels_key
        if cached is None or cached[0] is not epsilon or cached[1:] != key[1:]:
            n_actions = action_value.shape[-1]
            eps = torch.as_tensor(epsilon, dtype=action_value.dtype, device=action_value.device)
            eps = eps.reshape(-1, 1).expand(action_value.shape[0], 1)
            low = eps / n_actions
            self._levels = (low, low + (1.0 - eps))
            # holding the tensor keeps its id from being reused by another one
            self._levels_key = key if isinstance(epsilon, Tensor) else None
        return self._levels

    def forward(
        self, action_value: Tensor, epsilon: Tensor, draws: Tensor | None = None
    ) -> tuple[Tensor, Tensor]:
        """``draws`` (with ``run_seeds``): bool ``[runs]``, the runs whose action is used, whose
        own stream moves on (None: every run); the others' actions come from their next draw
        without using it up, so a run's stream never depends on when the others act."""
        probs, greedy = self._probabilities(action_value, epsilon)
        action = self._sample(probs, draws)
        return action, ~greedy.gather(-1, action.unsqueeze(-1)).squeeze(-1)

    def _sample(self, probs: Tensor, draws: Tensor | None = None) -> Tensor:
        """One action per row of ``probs``: argmax p / q with q ~ Exp(1), the exponential race
        that ``torch.multinomial(probs, 1)`` runs (same generator draws, same actions), without
        its validity checks and host syncs (``probs`` is built here, so it is valid)."""
        if self.run_generators:
            return (probs / self._run_race(probs, draws)).argmax(-1)
        race = torch.empty_like(probs).exponential_(1.0, generator=self.generator)
        return torch.div(probs, race, out=race).argmax(-1)

    def _run_race(self, probs: Tensor, draws: Tensor | None) -> Tensor:
        """Every run's next Exp(1) row of its own stream (drawn :attr:`BLOCK` rows at a time);
        the runs in ``draws`` (all: None) use theirs up."""
        runs, actions = probs.shape
        if runs != len(self.run_generators):
            raise ValueError(
                f"this policy has {len(self.run_generators)} run streams (run_seeds), the "
                f"action values {runs} runs"
            )
        if self._block is None or self._block.shape[2] != actions:
            self._block = probs.new_empty(runs, self.BLOCK, actions, dtype=torch.float64)
            self._used.fill_(self.BLOCK)  # every run refills below
        for r in torch.nonzero(self._used >= self.BLOCK).flatten().tolist():
            self._block[r].exponential_(1.0, generator=self.run_generators[r])
            self._used[r] = 0
        race = self._block[torch.arange(runs), self._used].to(probs.dtype)
        self._used += 1 if draws is None else torch.as_tensor(draws, dtype=torch.long).cpu()
        return race

    def get_rng_state(self) -> Tensor | dict[str, Any]:
        if not self.run_generators:
            return self.generator.get_state()
        return {
            "runs": torch.stack([g.get_state() for g in self.run_generators]),
            "block": self._block,
            "used": self._used.clone(),
        }

    def set_rng_state(self, state: Tensor | dict[str, Any]) -> None:
        if isinstance(state, Tensor):
            self.generator.set_state(state)
            return
        for g, one in zip(self.run_generators, state["runs"], strict=True):
            g.set_state(one.clone())  # (a view of the stacked states crashes set_state)
        self._block, self._used = state["block"], state["used"].clone()
