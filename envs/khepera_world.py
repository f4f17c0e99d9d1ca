"""The MuJoCo side of KheperaHoming-v0: the compiled room, the robot's drive and IR layer, the
furniture's footprints and the observation space; what the env builds once, in its constructor.
"""

from __future__ import annotations

import hashlib
import math
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces

from torch_homing.envs.geometry import Obstacle
from torch_homing.rendering import import_mujoco

mujoco = import_mujoco()

__all__ = [
    "IR_NAMES",
    "IR_RANGE",
    "compile_world",
    "render_assets",
    "ir_addresses",
    "wheel_commands",
    "static_obstacles",
    "ir_override",
    "observation_space",
]

WHEEL_RADIUS = 0.01  # m, as in the MJCF
WHEEL_BASE = 0.053  # m, distance between the wheels
# IR sensors in MJCF order, angle from the heading (deg): l90 l45 l10 r10 r45 r90 r170 l170.
IR_NAMES = ("ir_l90", "ir_l45", "ir_l10", "ir_r10", "ir_r45", "ir_r90", "ir_r170", "ir_l170")
IR_RANGE = 0.10  # m; readings beyond it (or no hit) read as the range


def world_file(xml_file: str | None) -> str:
    """The MJCF to build: ``xml_file``, or the shipped room when None."""
    if xml_file is None:
        return str(resources.files("torch_homing.envs") / "assets" / "khepera_homing.xml")
    return xml_file


def render_assets(xml_file: str | None, offscreen: tuple[int, int]) -> str:
    """What a renderer uploads from :func:`compile_world`'s model, as a digest: the MJCF (which
    includes no other file) and the offscreen buffer's size; envs with the same digest can
    share one renderer (:func:`torch_homing.rendering.shared_camera`)."""
    content = Path(world_file(xml_file)).read_bytes()
    return hashlib.sha1(content + repr(tuple(offscreen)).encode()).hexdigest()


def compile_world(
    xml_file: str | None, offscreen: tuple[int, int], timestep: float
) -> tuple[Any, Any]:
    """(model, data) of the MJCF (the shipped room when None), edited through MjSpec before
    compiling: the offscreen buffer sized ``offscreen`` (w, h), the physics ``timestep``."""
    spec = mujoco.MjSpec.from_file(world_file(xml_file))
    spec.visual.global_.offwidth, spec.visual.global_.offheight = offscreen
    spec.option.timestep = timestep
    model = spec.compile()
    return model, mujoco.MjData(model)


def ir_addresses(model: Any) -> np.ndarray:
    """Where the IR sensors' readings lie in ``data.sensordata``, in :data:`IR_NAMES` order."""
    return np.array([model.sensor_adr[model.sensor(n).id] for n in IR_NAMES], dtype=np.intp)


def wheel_commands(forward_speed: float, turn_rate: float) -> np.ndarray:
    """Per action (0-2, then the IR layer's 3 spin left, 4 spin right): the servo command
    (v m/s, w rad/s) of the differential drive's wheel speeds."""
    v = forward_speed
    dv = math.radians(turn_rate) * WHEEL_BASE / 2
    spin = 2 * dv  # the IR layer turns in place at twice the actions' turn rate
    wheels = (
        np.array(
            [
                [v - dv, v + dv],  # Left_Forward
                [v + dv, v - dv],  # Right_Forward
                [v, v],  # Go_Forward
                [-spin, spin],  # IR layer: spin left
                [spin, -spin],  # IR layer: spin right
            ]
        )
        / WHEEL_RADIUS
    )  # rad/s, (left, right)
    lin = WHEEL_RADIUS * (wheels[:, 0] + wheels[:, 1]) / 2
    ang = WHEEL_RADIUS * (wheels[:, 1] - wheels[:, 0]) / WHEEL_BASE
    return np.stack([lin, ang], axis=1)


def static_obstacles(model: Any) -> list[Obstacle]:
    """Footprints of the collidable furniture: ("box", centre, half sizes) or ("disc", c, r)."""
    out = []
    for g in range(model.ngeom):
        if model.geom_bodyid[g] != 0 or model.geom_contype[g] == 0:
            continue
        gtype = model.geom_type[g]
        if gtype == mujoco.mjtGeom.mjGEOM_PLANE:
            continue
        centre = model.geom_pos[g][:2].copy()
        if gtype == mujoco.mjtGeom.mjGEOM_BOX:
            out.append(("box", centre, model.geom_size[g][:2].copy()))
        else:
            out.append(("disc", centre, np.array([model.geom_rbound[g]])))
    return out


def ir_override(ir: np.ndarray, front: float, diag: float, side: float) -> int | None:
    """The IR layer: None (let the policy act) or 3/4, spin left/right away from the obstacle.

    It takes over when something is closer than ``front`` ahead (±10°), ``diag`` at ±45° or
    ``side`` at ±90°, and turns in place towards the freer side.
    """
    l90, l45, l10, r10, r45, r90 = ir[:6]
    if not (min(l10, r10) < front or min(l45, r45) < diag or min(l90, r90) < side):
        return None
    left = (IR_RANGE - l90) + (IR_RANGE - l45) + (IR_RANGE - l10)
    right = (IR_RANGE - r90) + (IR_RANGE - r45) + (IR_RANGE - r10)
    return 4 if left > right else 3


def observation_space(height: int, width: int, n_features: int, pose: bool) -> spaces.Dict:
    """The env's Dict observation: image, features, NRB (and the true pose where ``pose``)."""
    return spaces.Dict(
        {
            "image": spaces.Box(0, 255, (height, width, 3), dtype=np.uint8),
            "features": spaces.Box(0.0, 1.0, (n_features,), dtype=np.float32),
            "nrb": spaces.Box(0.0, 1.0, (1,), dtype=np.float32),
            **({"pose": spaces.Box(-np.pi, np.pi, (3,), dtype=np.float32)} if pose else {}),
        }
    )
