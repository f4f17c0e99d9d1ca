"""The MuJoCo visual homing world (issue 3): ``torch_homing/KheperaHoming-v0``; and batched
classic control: ``torch_homing/MountainCar-v0``, ``torch_homing/Acrobot-v1``.

Importing this package sets up headless rendering (:mod:`torch_homing.rendering`) and registers
the envs with Gymnasium::

    import gymnasium as gym
    import torch_homing.envs  # noqa: F401

    env = gym.make("torch_homing/KheperaHoming-v0")
    envs = gym.make_vec("torch_homing/MountainCar-v0", num_envs=256,
                        vectorization_mode="vector_entry_point")  # one batched env

The classic ids' ``entry_point`` is Gymnasium's own env (``gym.make`` and the ``sync`` and
``async`` vectorization modes give Gymnasium's envs), their ``vector_entry_point`` the batched
twin with the same dynamics (:mod:`torch_homing.envs.classic_batched`).
"""

from __future__ import annotations

import gymnasium

from torch_homing.rendering import configure_gl_backend

configure_gl_backend()  # before anything below imports mujoco

ENV_ID = "torch_homing/KheperaHoming-v0"

if ENV_ID not in gymnasium.registry:
    gymnasium.register(
        id=ENV_ID,
        entry_point="torch_homing.envs.khepera_homing_v0:KheperaHomingEnv",
        max_episode_steps=1000,  # Gymnasium's TimeLimit; the env itself never truncates
    )

# id: (Gymnasium's env, the batched twin, Gymnasium's step limit)
CLASSIC_IDS = {
    "torch_homing/MountainCar-v0": (
        "gymnasium.envs.classic_control.mountain_car:MountainCarEnv",
        "torch_homing.envs.mountain_car_batched:MountainCarVectorEnv",
        200,
    ),
    "torch_homing/Acrobot-v1": (
        "gymnasium.envs.classic_control.acrobot:AcrobotEnv",
        "torch_homing.envs.acrobot_batched:AcrobotVectorEnv",
        500,
    ),
}
for _id, (_entry, _vector_entry, _limit) in CLASSIC_IDS.items():
    if _id not in gymnasium.registry:
        gymnasium.register(
            id=_id, entry_point=_entry, vector_entry_point=_vector_entry, max_episode_steps=_limit
        )


def __getattr__(name: str):  # lazy: importing the package must not compile the world
    if name == "KheperaHomingEnv":
        from torch_homing.envs.khepera_homing_v0 import KheperaHomingEnv

        return KheperaHomingEnv
    raise AttributeError(name)


__all__ = ["CLASSIC_IDS", "ENV_ID", "KheperaHomingEnv"]
