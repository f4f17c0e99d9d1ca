"""Planar geometry of the homing world: poses, free floor, the stored views, the designated
optimal route and the route errors.

Kept free of MuJoCo so the measurement code (SPEC §4: positional and vectorial error against the
optimal route) and the pose sampling of the diagnostics can be tested and reused on their own.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "ARENA_BOUNDS",
    "START_POSE",
    "HOME_POSE",
    "TV_SCREEN_XY",
    "ROUTE_ARC_RADIUS",
    "ROBOT_RADIUS",
    "Obstacle",
    "is_free",
    "clearance",
    "default_view_angles",
    "stored_view_poses",
    "optimal_route",
    "nearest_on_polyline",
    "positional_error",
    "vectorial_error",
    "wrap_angle",
    "RouteErrors",
]

#: Interior of the room, metres: ((x_min, x_max), (y_min, y_max)) -- 1.15 m x 1 m.
ARENA_BOUNDS = np.array([[-0.575, 0.575], [-0.5, 0.5]])
#: Training start (x, y, yaw): south-west, facing the west wall; the TV is behind the robot.
START_POSE = (-0.35, -0.30, math.pi)
#: Home (x, y, yaw): 25.75 cm in front of the TV screen, facing it (the central stored view).
HOME_POSE = (0.30, 0.20, math.pi / 2)
#: Centre of the TV screen in the floor plane; the stored views look at it from one distance.
TV_SCREEN_XY = (0.30, 0.4575)
#: Radius of the route's two turns (the robot's turning radius with the default wheel speeds).
ROUTE_ARC_RADIUS = 0.10
#: The robot's footprint radius (m), as in the MJCF.
ROBOT_RADIUS = 0.035

#: A furniture footprint in the floor plane: ("box", centre, half sizes) or ("disc", centre, [r]).
Obstacle = tuple[str, np.ndarray, np.ndarray]


def wrap_angle(a: float | np.ndarray) -> float | np.ndarray:
    """Angle wrapped to [-pi, pi)."""
    return (np.asarray(a) + math.pi) % (2 * math.pi) - math.pi


def is_free(obstacles: list[Obstacle], x: float, y: float, clear: float) -> bool:
    """Whether (x, y) is at least ``clear`` m from every footprint in ``obstacles``."""
    p = np.array([x, y])
    for kind, c, s in obstacles:
        if kind == "box":
            d = np.maximum(np.abs(p - c) - s, 0.0)
            if math.hypot(*d) < clear:
                return False
        elif math.hypot(*(p - c)) < clear + s[0]:
            return False
    return True


def clearance(obstacles: list[Obstacle], xy: np.ndarray) -> np.ndarray:
    """Distance (m) from each point of ``xy`` (``[n, 2]``) to the nearest footprint (0 inside);
    the vectorised form of :func:`is_free` (``is_free`` ⇔ ``clearance >= clear``)."""
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    out = np.full(len(xy), np.inf)
    for kind, c, s in obstacles:
        if kind == "box":
            d = np.linalg.norm(np.maximum(np.abs(xy - c) - s, 0.0), axis=1)
        else:
            d = np.maximum(np.linalg.norm(xy - c, axis=1) - s[0], 0.0)
        np.minimum(out, d, out=out)
    return out


def default_view_angles(m: int) -> tuple[float, ...]:
    """m angles (deg) evenly spread over [-20, 20] (0 alone for m = 1)."""
    if m == 1:
        return (0.0,)
    return tuple(float(a) for a in np.linspace(-20.0, 20.0, m))


def stored_view_poses(view_angles: tuple[float, ...]) -> list[tuple[float, float, float]]:
    """Poses of the stored home views: one distance from the TV screen (home's), at
    ``view_angles`` (deg) about it."""
    tx, ty = TV_SCREEN_XY
    hx, hy, hyaw = HOME_POSE
    dist = math.hypot(tx - hx, ty - hy)
    poses = []
    for a in view_angles:
        yaw = hyaw + math.radians(a)
        poses.append((tx - dist * math.cos(yaw), ty - dist * math.sin(yaw), yaw))
    return poses


def optimal_route(points_per_arc: int = 24) -> np.ndarray:
    """The designated optimal route from the training start to home, a ``[k, 2]`` polyline.

    From the start (facing west) a right turn of radius R through north to east, east along
    y = -0.10 passing south of the table, a left turn to north, and straight north into home, so
    the last segment arrives along the home heading.  About 1.22 m, R = 0.10 m.
    """
    r = ROUTE_ARC_RADIUS
    sx, sy, _ = START_POSE
    hx, hy, _ = HOME_POSE
    # Arc 1: centre north of the start, clockwise from -90 deg to -270 deg.
    c1 = np.array([sx, sy + r])
    phi1 = np.linspace(-math.pi / 2, -3 * math.pi / 2, points_per_arc)
    arc1 = c1 + r * np.stack([np.cos(phi1), np.sin(phi1)], axis=1)
    y_lane = sy + 2 * r
    # Arc 2: centre so that it ends at (hx, y_lane + r) heading north, counter-clockwise.
    c2 = np.array([hx - r, y_lane + r])
    phi2 = np.linspace(-math.pi / 2, 0.0, points_per_arc)
    arc2 = c2 + r * np.stack([np.cos(phi2), np.sin(phi2)], axis=1)
    route = np.concatenate([arc1, arc2, [[hx, hy]]], axis=0)
    return route


def nearest_on_polyline(route: np.ndarray, p: np.ndarray) -> tuple[float, int, np.ndarray]:
    """(distance, segment index, nearest point) from point ``p`` to the polyline ``route``."""
    a, b = route[:-1], route[1:]
    ab = b - a
    denom = np.maximum((ab * ab).sum(1), 1e-18)
    t = np.clip(((p - a) * ab).sum(1) / denom, 0.0, 1.0)
    q = a + t[:, None] * ab
    dist = np.linalg.norm(q - p, axis=1)
    i = int(np.argmin(dist))
    return float(dist[i]), i, q[i]


def positional_error(route: np.ndarray, xy: np.ndarray) -> float:
    """Distance (m) from the robot to the optimal route."""
    return RouteErrors(route)(np.asarray(xy, dtype=float), np.asarray(xy, dtype=float), 0.0)[0]


def vectorial_error(
    route: np.ndarray, xy: np.ndarray, prev_xy: np.ndarray, yaw: float, min_move: float = 1e-4
) -> float:
    """Angle (rad, in [0, pi]) between this step's movement and the route direction there.

    The route direction is that of the segment nearest to the robot.  When the robot hardly moved
    (less than ``min_move`` metres, e.g. turning in place) its heading stands for the movement.
    """
    errors = RouteErrors(route, min_move=min_move)
    return errors(np.asarray(xy, dtype=float), np.asarray(prev_xy, dtype=float), yaw)[1]


class RouteErrors:
    """Positional and vectorial error against one route, with its segments precomputed.

    Both errors from one nearest-segment search (this runs every env step).
    """

    def __init__(self, route: np.ndarray, min_move: float = 1e-4) -> None:
        self.route = np.asarray(route, dtype=float)
        self._a = self.route[:-1]
        self._ab = self.route[1:] - self._a
        self._inv = 1.0 / np.maximum((self._ab * self._ab).sum(1), 1e-18)
        self._seg_angle = np.arctan2(self._ab[:, 1], self._ab[:, 0])
        self.min_move = min_move

    def __call__(self, xy: np.ndarray, prev_xy: np.ndarray, yaw: float) -> tuple[float, float]:
        """(positional error m, vectorial error rad) of a step from ``prev_xy`` to ``xy``."""
        ap = xy - self._a
        t = (ap * self._ab).sum(1) * self._inv
        t = np.minimum(np.maximum(t, 0.0, out=t), 1.0, out=t)  # np.clip, without its wrappers
        d = ap - t[:, None] * self._ab
        d2 = (d * d).sum(1)
        i = int(np.argmin(d2))
        mx, my = xy[0] - prev_xy[0], xy[1] - prev_xy[1]
        if mx * mx + my * my < self.min_move * self.min_move:
            move_angle = yaw
        else:
            move_angle = math.atan2(my, mx)
        ang = (move_angle - self._seg_angle[i] + math.pi) % (2 * math.pi) - math.pi
        return math.sqrt(float(d2[i])), abs(ang)
