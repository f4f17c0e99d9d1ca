"""``torch_homing/Acrobot-v1``: Gymnasium's Acrobot-v1, N episodes in one batched env."""

from __future__ import annotations

import numpy as np
import torch
from gymnasium import spaces
from numpy import pi

from torch_homing.envs.classic_batched import Backend, BatchedClassicEnv

__all__ = ["AcrobotVectorEnv"]


class AcrobotVectorEnv(BatchedClassicEnv):
    """``num_envs`` Acrobot-v1 episodes stepped together by tensor ops.

    The dynamics are Gymnasium's ``AcrobotEnv`` with its defaults (Sutton, 1996; Sutton & Barto,
    2018, §10.4 / the book's equations, ``book_or_nips="book"``; no torque noise): one RK4 step
    of dt = 0.2 s, the angles wrapped into [−π, π], the angular velocities bounded, all in
    float64 and in the same order of operations; the vector-env behaviour is
    :class:`~torch_homing.envs.classic_batched.BatchedClassicEnv`'s. Made by
    ``gym.make_vec("torch_homing/Acrobot-v1", num_envs=N,
    vectorization_mode="vector_entry_point")``; ``gym.make`` of the same id gives Gymnasium's
    own single env.

    ## Observation space (per env)

    ``Box(-high, high, (6,), float32)``, high = [1, 1, 1, 1, 4π, 9π]

    | Num | Observation    | Min  | Max |
    |-----|----------------|------|-----|
    | 0   | cos θ1         | -1   | 1   |
    | 1   | sin θ1         | -1   | 1   |
    | 2   | cos θ2         | -1   | 1   |
    | 3   | sin θ2         | -1   | 1   |
    | 4   | θ1' (rad/s)    | -4π  | 4π  |
    | 5   | θ2' (rad/s)    | -9π  | 9π  |

    θ1 = 0: the first link hangs down; θ2 is relative to the first link.

    ## Action space (per env)

    ``Discrete(3)``: torque −1, 0, +1 on the joint between the links.

    ## Reward

    −1 every step that does not terminate, 0 on the terminating step.

    ## Starting state

    θ1, θ2, θ1', θ2' ~ U(−0.1, 0.1), drawn as float32 from the env's own generator (``options``
    ``low``/``high`` change the bounds): the numbers Gymnasium's env draws from the same seed.

    ## Episode end

    Termination: the free end is above the bar, −cos θ1 − cos(θ2 + θ1) > 1. Truncation: the
    env's ``max_episode_steps``-th step (Gymnasium's TimeLimit).

    ## Arguments

    | argument | default | meaning |
    |---|---|---|
    | ``num_envs`` | 1 | episodes stepped together |
    | ``max_episode_steps`` | 500 | per-env step limit (None: no limit) |
    | ``device`` | ``"cpu"`` | where the state lives and the steps run (``"cuda"``) |
    | ``backend`` | ``"auto"`` | numpy on the CPU (bit-exact), torch elsewhere |

    Example:
        >>> import gymnasium as gym
        >>> import numpy as np
        >>> import torch_homing.envs  # noqa: F401  (registers the ids)
        >>> envs = gym.make_vec("torch_homing/Acrobot-v1", num_envs=4,
        ...                     vectorization_mode="vector_entry_point")
        >>> obs, _ = envs.reset(seed=0)
        >>> obs.shape, bool(np.array_equal(obs[2], gym.make("Acrobot-v1").reset(seed=2)[0]))
        ((4, 6), True)
    """

    state_dim = 4
    reset_bounds = (-0.1, 0.1)
    dt = 0.2
    LINK_LENGTH_1 = 1.0
    LINK_MASS_1 = 1.0
    LINK_MASS_2 = 1.0
    LINK_COM_POS_1 = 0.5
    LINK_COM_POS_2 = 0.5
    LINK_MOI = 1.0
    MAX_VEL_1 = 4 * pi
    MAX_VEL_2 = 9 * pi
    AVAIL_TORQUE = (-1.0, 0.0, +1.0)

    def __init__(
        self,
        num_envs: int = 1,
        max_episode_steps: int | None = 500,
        device: torch.device | str = "cpu",
        backend: Backend = "auto",
        render_mode: str | None = None,
    ) -> None:
        high = np.array([1.0, 1.0, 1.0, 1.0, self.MAX_VEL_1, self.MAX_VEL_2], dtype=np.float32)
        self.single_observation_space = spaces.Box(low=-high, high=high, dtype=np.float32)
        self.single_action_space = spaces.Discrete(3)
        super().__init__(num_envs, max_episode_steps, device, backend, render_mode)
        self._torques = self._array(self.AVAIL_TORQUE)

    def _draw_initial_state(self, rng: np.random.Generator, low: float, high: float) -> np.ndarray:
        return rng.uniform(low=low, high=high, size=(4,)).astype(np.float32)

    def _reset_obs(self, states: np.ndarray) -> np.ndarray:
        s = states.astype(np.float32)  # AcrobotEnv's first observation: float32 sin and cos
        return np.stack(
            [np.cos(s[:, 0]), np.sin(s[:, 0]), np.cos(s[:, 1]), np.sin(s[:, 1]), s[:, 2], s[:, 3]],
            1,
        ).astype(np.float32)

    def _observe(self, state):
        xp, s0, s1 = self.xp, state[:, 0], state[:, 1]
        return xp.stack(
            [xp.cos(s0), xp.sin(s0), xp.cos(s1), xp.sin(s1), state[:, 2], state[:, 3]], axis=1
        )

    def _dynamics(self, state, action):
        xp = self.xp
        torque = self._torques[action]
        s_augmented = xp.concatenate([state, torque[:, None]], axis=1)
        ns = self._rk4(s_augmented)
        theta1 = _wrap(xp, ns[:, 0], -pi, pi)
        theta2 = _wrap(xp, ns[:, 1], -pi, pi)
        dtheta1 = xp.clip(ns[:, 2], -self.MAX_VEL_1, self.MAX_VEL_1)
        dtheta2 = xp.clip(ns[:, 3], -self.MAX_VEL_2, self.MAX_VEL_2)
        terminated = -xp.cos(theta1) - xp.cos(theta2 + theta1) > 1.0
        reward = xp.where(terminated, 0.0, -1.0)
        if xp is torch:
            reward = reward.to(state.dtype)
        return xp.stack([theta1, theta2, dtheta1, dtheta2], axis=1), reward, terminated

    def _rk4(self, y0):
        """One step of Gymnasium's ``rk4`` over [0, dt] (its ``t = [0, dt]``)."""
        dt = self.dt - 0
        dt2 = dt / 2.0
        k1 = self._dsdt(y0)
        k2 = self._dsdt(y0 + dt2 * k1)
        k3 = self._dsdt(y0 + dt2 * k2)
        k4 = self._dsdt(y0 + dt * k3)
        return (y0 + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4))[:, :4]

    def _dsdt(self, s_augmented):
        """AcrobotEnv._dsdt (the book's equations), term for term, on every row."""
        m1 = self.LINK_MASS_1
        m2 = self.LINK_MASS_2
        l1 = self.LINK_LENGTH_1
        lc1 = self.LINK_COM_POS_1
        lc2 = self.LINK_COM_POS_2
        I1 = self.LINK_MOI  # noqa: N806  (the physics' names)
        I2 = self.LINK_MOI  # noqa: N806
        g = 9.8
        xp, cos, sin, square = self.xp, self.xp.cos, self.xp.sin, self.square
        a = s_augmented[:, -1]
        theta1, theta2 = s_augmented[:, 0], s_augmented[:, 1]
        dtheta1, dtheta2 = s_augmented[:, 2], s_augmented[:, 3]
        d1 = m1 * lc1**2 + m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * cos(theta2)) + I1 + I2
        d2 = m2 * (lc2**2 + l1 * lc2 * cos(theta2)) + I2
        phi2 = m2 * lc2 * g * cos(theta1 + theta2 - pi / 2.0)
        phi1 = (
            -m2 * l1 * lc2 * square(dtheta2) * sin(theta2)
            - 2 * m2 * l1 * lc2 * dtheta2 * dtheta1 * sin(theta2)
            + (m1 * lc1 + m2 * l1) * g * cos(theta1 - pi / 2)
            + phi2
        )
        ddtheta2 = (a + d2 / d1 * phi1 - m2 * l1 * lc2 * square(dtheta1) * sin(theta2) - phi2) / (
            m2 * lc2**2 + I2 - square(d2) / d1
        )
        ddtheta1 = -(d2 * ddtheta2 + phi1) / d1
        return xp.stack([dtheta1, dtheta2, ddtheta1, ddtheta2, xp.zeros_like(a)], axis=1)


def _wrap(xp, x, m: float, big_m: float):
    """Gymnasium's ``wrap``: add or subtract the period until m <= x <= M (no modulo, so the
    same roundings)."""
    diff = big_m - m
    while bool((x > big_m).any()):
        x = xp.where(x > big_m, x - diff, x)
    while bool((x < m).any()):
        x = xp.where(x < m, x + diff, x)
    return x
