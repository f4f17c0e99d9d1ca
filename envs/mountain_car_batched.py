"""``torch_homing/MountainCar-v0``: Gymnasium's MountainCar-v0, N episodes in one batched env."""

from __future__ import annotations

import numpy as np
import torch
from gymnasium import spaces

from torch_homing.envs.classic_batched import Backend, BatchedClassicEnv

__all__ = ["MountainCarVectorEnv"]


class MountainCarVectorEnv(BatchedClassicEnv):
    """``num_envs`` MountainCar-v0 episodes stepped together by tensor ops.

    The dynamics, reward, start and ends are Gymnasium's ``MountainCarEnv`` (Moore, 1990; Sutton
    & Barto, 2018, §10.1), in float64 as there; the vector-env behaviour (same-step autoreset,
    time limit, seeding, ``sim_state``, ``paused``) is :class:`~torch_homing.envs.classic_batched.\
BatchedClassicEnv`'s. Made by ``gym.make_vec("torch_homing/MountainCar-v0", num_envs=N,
    vectorization_mode="vector_entry_point")``; ``gym.make`` of the same id gives Gymnasium's own
    single env.

    ## Observation space (per env)

    ``Box([-1.2, -0.07], [0.6, 0.07], (2,), float32)``

    | Num | Observation | Min   | Max  |
    |-----|-------------|-------|------|
    | 0   | position    | -1.2  | 0.6  |
    | 1   | velocity    | -0.07 | 0.07 |

    ## Action space (per env)

    ``Discrete(3)``: 0 accelerate left, 1 none, 2 accelerate right.

    ## Transition

    velocity ← clip(velocity + (action − 1)·0.001 − cos(3·position)·0.0025, ±0.07);
    position ← clip(position + velocity, −1.2, 0.6); at the left wall (position = −1.2) a
    negative velocity becomes 0.

    ## Reward

    −1 every step.

    ## Starting state

    position ~ U(−0.6, −0.4) from the env's own generator (``options`` ``low``/``high`` change
    the bounds), velocity 0: the numbers Gymnasium's env draws from the same seed.

    ## Episode end

    Termination: position ≥ 0.5 and velocity ≥ ``goal_velocity``. Truncation: the env's
    ``max_episode_steps``-th step (Gymnasium's TimeLimit; both can hold in one step).

    ## Arguments

    | argument | default | meaning |
    |---|---|---|
    | ``num_envs`` | 1 | episodes stepped together |
    | ``max_episode_steps`` | 200 | per-env step limit (None: no limit) |
    | ``goal_velocity`` | 0 | the velocity needed at the flag (Gymnasium's argument) |
    | ``device`` | ``"cpu"`` | where the state lives and the steps run (``"cuda"``) |
    | ``backend`` | ``"auto"`` | numpy on the CPU (bit-exact), torch elsewhere |

    Example:
        >>> import gymnasium as gym
        >>> import numpy as np
        >>> import torch_homing.envs  # noqa: F401  (registers the ids)
        >>> envs = gym.make_vec("torch_homing/MountainCar-v0", num_envs=3,
        ...                     vectorization_mode="vector_entry_point")
        >>> obs, _ = envs.reset(seed=0)
        >>> single = gym.make("MountainCar-v0")
        >>> bool(np.array_equal(obs[1], single.reset(seed=1)[0]))
        True
        >>> obs, reward, terminated, truncated, info = envs.step(np.array([0, 1, 2]))
        >>> obs.shape, reward.tolist()
        ((3, 2), [-1.0, -1.0, -1.0])
    """

    state_dim = 2
    reset_bounds = (-0.6, -0.4)
    min_position, max_position, max_speed, goal_position = -1.2, 0.6, 0.07, 0.5
    force, gravity = 0.001, 0.0025

    def __init__(
        self,
        num_envs: int = 1,
        max_episode_steps: int | None = 200,
        goal_velocity: float = 0,
        device: torch.device | str = "cpu",
        backend: Backend = "auto",
        render_mode: str | None = None,
    ) -> None:
        self.goal_velocity = goal_velocity
        low = np.array([self.min_position, -self.max_speed], dtype=np.float32)
        high = np.array([self.max_position, self.max_speed], dtype=np.float32)
        self.single_observation_space = spaces.Box(low, high, dtype=np.float32)
        self.single_action_space = spaces.Discrete(3)
        super().__init__(num_envs, max_episode_steps, device, backend, render_mode)
        # (action - 1) * force of each action, as MountainCarEnv.step computes it
        self._push = self._array([(a - 1) * self.force for a in range(3)])

    def _draw_initial_state(self, rng: np.random.Generator, low: float, high: float) -> np.ndarray:
        return np.array([rng.uniform(low=low, high=high), 0])

    def _reset_obs(self, states: np.ndarray) -> np.ndarray:
        return states.astype(np.float32)

    def _observe(self, state):
        return state

    def _dynamics(self, state, action):
        xp = self.xp
        position, velocity = state[:, 0], state[:, 1]
        # MountainCarEnv.step's operations in its order, so the same roundings
        velocity = velocity + (self._push[action] + xp.cos(3 * position) * (-self.gravity))
        velocity = xp.clip(velocity, -self.max_speed, self.max_speed)
        position = xp.clip(position + velocity, self.min_position, self.max_position)
        velocity = xp.where((position == self.min_position) & (velocity < 0), 0.0, velocity)
        terminated = (position >= self.goal_position) & (velocity >= self.goal_velocity)
        reward = xp.full_like(position, -1.0)
        return xp.stack([position, velocity], axis=1), reward, terminated
