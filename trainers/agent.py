"""The learner's side of ``homing-train``'s loop: φ, the Q-network, the TD-conj loss and the
policy (:class:`Agent`), and each run's α_ep and ε_ep (:class:`Schedule`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from omegaconf import DictConfig

from torch_homing import transforms
from torch_homing.conj import ConjStep, reading_parts
from torch_homing.loss import DivergenceError, TDConjLoss, nonfinite_runs
from torch_homing.policy import GibbsEpsilonGreedy, decay_schedule
from torch_homing.qnet import LinearQNetwork
from torch_homing.trainers import study
from torch_homing.trainers.adapters import observation


@dataclass
class Agent:
    """The learner's side of the loop: φ, the Q-network, the TD-conj loss and the policy."""

    q: LinearQNetwork
    loss: TDConjLoss
    policy: GibbsEpsilonGreedy
    phi: Any  # a torch_homing.transforms module making φ from the raw observation, or None
    n_features: int
    n_actions: int
    device: torch.device
    dtype: torch.dtype
    # binary inputs: the last features() and the tile coder's indices of their ones
    _ones: tuple[torch.Tensor, torch.Tensor] | None = field(default=None, init=False, repr=False)

    @classmethod
    def build(cls, cfg: DictConfig, envs, device: torch.device) -> Agent:
        dtype = getattr(torch, cfg.dtype)
        reading = cfg.algo.get("reading", "gradient")
        parts = reading_parts(reading, cfg.algo.get("lambda_from"), cfg.algo.get("update_rows"))
        n_actions = int(envs.single_action_space.n)
        # φ(s): the env's own features, or a transform of its raw observation (env.features)
        space = envs.single_observation_space
        phi = transforms.from_config(cfg.env, space, device)
        n_features = (
            phi.n_features
            if phi is not None
            else int(np.prod(observation(space, cfg.env.features_key).shape))
        )
        sparse = bool(cfg.env.features.get("sparse", False))  # checked by config.validate
        q = LinearQNetwork(
            n_features,
            n_actions,
            cfg.runs,
            bias=cfg.bias,
            dtype=dtype,
            device=device,
            center=cfg.feature_centering,
            center_bias=cfg.centering_bias,
        )
        # θ moves by step_weight × the step: each run's α_ep is its step_weight (alpha=1.0)
        loss = TDConjLoss(
            q,
            form=cfg.algo.form,
            lam=cfg.algo.lam,
            gamma=cfg.gamma,
            bounds=cfg.algo.bounds,
            xi=cfg.algo.xi,
            trace=cfg.algo.trace,
            alpha=1.0,
            reading=reading,
            lambda_from=parts[0],
            update_rows=parts[1],
            binary_inputs=sparse,
        )
        policy = GibbsEpsilonGreedy(cfg.tau, cfg.gibbs_weight, seed=cfg.seed, device=device)
        return cls(q, loss, policy, phi, n_features, n_actions, device, dtype)

    def features(self, array: np.ndarray) -> torch.Tensor:
        """φ of every run's observation entry, ``[runs, n_features]`` in θ's dtype."""
        x, active = torch.as_tensor(array, device=self.device), None
        if self.phi is not None and self.loss.binary_inputs:  # a tile coder (config.validate)
            x, active = self.phi.features_and_active(x)
        elif self.phi is not None:
            x = self.phi.features(x)
        x = x.to(self.dtype).reshape(self.q.num_runs, self.n_features)
        self._ones = None if active is None else (x, active.reshape(self.q.num_runs, -1))
        return x

    def net_input(self, features: torch.Tensor) -> torch.Tensor:
        """Q's input u for φ; with binary inputs, the tile coder's indices of the ones of the
        last :meth:`features` (and the bias input's) go to the loss with it."""
        u = self.q.net_input(features)
        if self._ones is not None and self._ones[0] is features:
            active = self._ones[1]
            if self.q.has_bias:  # the bias input (≥ 1) is u's last entry
                bias = active.new_full((active.shape[0], 1), self.n_features)
                active = torch.cat([active, bias], -1)
            self.loss.remember_active(u, active)
        return u

    def act(self, u: torch.Tensor, eps: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
        """Each run's action at Q's input ``u`` with its ε, and whether it explored."""
        with torch.no_grad():
            values = self.q.values(u, self.loss.active_of(u))
            return self.policy(values, torch.as_tensor(eps, device=self.device, dtype=self.dtype))

    def look_ahead(self, features: torch.Tensor, eps: torch.Tensor):
        """At s′: Q's input u′, Q(s′,·) (a DivergenceError where θ is no longer finite), and
        Sarsa's a′ from the θ before this step's update, with whether it explored."""
        u_next = self.net_input(features)
        with torch.no_grad():
            next_values = self.q.values(u_next, self.loss.active_of(u_next))
            if bad := nonfinite_runs(next_values):
                raise DivergenceError(f"θ became non-finite for runs {bad}")
            next_action, next_explored = self.policy(next_values, eps)
        return u_next, next_values, next_action, next_explored

    def learn(
        self, u, action, reward, terminated, done, next_values, next_action, weight
    ) -> ConjStep:
        """One TD-conj step per run, θ in place by ``weight`` × the step (0: a frozen run)."""
        device, dtype = self.device, self.dtype
        return self.loss.step_(
            u,
            action,
            torch.as_tensor(reward, device=device, dtype=dtype),
            torch.as_tensor(terminated, device=device),
            torch.as_tensor(done, device=device),
            next_values,
            next_action,
            weight,
        )


@dataclass
class EpisodeValues:
    """Each run's values for the episode it plays: they change only where an episode ends."""

    active: np.ndarray  # the run still has episodes to play
    alpha: np.ndarray
    eps: np.ndarray
    weight: torch.Tensor  # α_ep where active, else 0: how far θ moves
    eps_t: torch.Tensor
    active_t: torch.Tensor  # float64, for the accumulator and the feature mean
    counted: torch.Tensor | None = field(init=False)  # whose features count; None: every run

    def __post_init__(self) -> None:
        self.counted = None if self.active.all() else self.active_t


@dataclass
class Schedule:
    """α_ep and ε_ep of every episode number (from 1), looked up per run; α₀ is per run (a
    study, else ``alpha0`` for all)."""

    alpha0: np.ndarray
    alpha_table: np.ndarray  # [EP + 1, runs]
    epsilon_table: np.ndarray  # [EP + 1]
    episodes: int

    @classmethod
    def from_config(cls, cfg: DictConfig) -> Schedule:
        numbers = torch.arange(1, cfg.episodes + 2)
        epsilon = decay_schedule(cfg.epsilon0, cfg.n0_epsilon * cfg.episodes, numbers).numpy()
        return cls(study.run_alpha0(cfg), study.alpha_table(cfg), epsilon, cfg.episodes)

    def alpha(self, ep: np.ndarray) -> np.ndarray:  # ep: the episode being played, from 1
        runs = np.arange(self.alpha_table.shape[1])
        return self.alpha_table[np.minimum(ep, self.episodes + 1) - 1, runs]

    def epsilon(self, ep: np.ndarray) -> np.ndarray:
        return self.epsilon_table[np.minimum(ep, self.episodes + 1) - 1]

    def at(self, completed: np.ndarray, device, dtype) -> EpisodeValues:
        """The values of the episodes the runs play after ``completed`` episodes."""
        active = completed < self.episodes
        alpha, eps = self.alpha(completed + 1), self.epsilon(completed + 1)
        return EpisodeValues(
            active,
            alpha,
            eps,
            torch.as_tensor(alpha * active, device=device, dtype=dtype),
            torch.as_tensor(eps, device=device, dtype=dtype),
            torch.as_tensor(active, device=device, dtype=torch.float64),
        )
