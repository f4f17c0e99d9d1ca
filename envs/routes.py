"""Shortest routes home in the homing world: the fewest env steps from any pose (ground truth).

The robot has three actions (Left_Forward, Right_Forward, Go_Forward), all moving forward, so the
shortest route is a min-time problem on (x, y, heading). :func:`plan_routes` solves it once per
world by value iteration backwards from the home set on a lattice (5 mm cells, 84 headings: one
turn step is one heading bin), with bilinear interpolation of the cost at the continuous end of
each move (a semi-Lagrangian scheme: no rounding drift for moves that are not on the grid):

* **Moves**: each action's displacement per step in the robot's frame, measured by stepping the
  env itself at steady speed (:func:`motion_primitives`). The motion is deterministic; only the
  first step from rest (6.7 mm instead of 7.5 mm) and a direct Left→Right switch (3.4° instead of
  4.3°) differ from the steady step, which a closed-loop driver absorbs.
* **Allowed poses**: the body clear of every wall and piece of furniture, and the IR layer
  silent (:func:`ir_fires`, the env's own thresholds on rangefinder rays cast in the plane), so
  the route is the robot's own actions only, never the reactive layer's turns; with a margin of
  1 cm on the IR thresholds (5 mm on the body), so that a driver a cell off the route does not
  wake the layer either.
* **Home**: the lattice poses near the stored views whose view has NRB ≥ ψ_upper at the given
  σ̂² (rendered): the env's own termination test.

The table is cached under the user's cache directory (``$XDG_CACHE_HOME/torch_homing/routes``),
keyed by the world, the camera and feature settings, σ̂² and the lattice. :class:`RouteTable`
answers steps home, the best action and the shortest route's first moves at any pose;
:class:`PlannerPolicy` drives it in closed loop (the true pose: an oracle, the reference line).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from torch_homing.envs import geometry as geo
from torch_homing.envs import khepera_world as world

if TYPE_CHECKING:
    from torch_homing.envs.khepera_homing_v0 import KheperaHomingEnv

__all__ = [
    "RouteTable",
    "PlannerPolicy",
    "plan_routes",
    "motion_primitives",
    "ir_fires",
    "cache_dir",
]

#: "no route (yet)" inside the value iteration: more steps than any route (read back as inf)
_FAR = 1000.0
#: routes keep this much (m) more than the IR layer's trigger distances (half of it more than
#: the body's radius): a route skims the obstacles, and a driver one lattice cell off it must
#: not wake the layer
_MARGIN = 0.01
_PAD = 3  # cells of padding: a step (7.5 mm) moves at most 2 cells of 5 mm
_FORMAT = 5
#: the value iteration stops when no cost changes by more than this (steps) in a sweep
_TOL = 1e-3


def cache_dir() -> Path:
    """Where route tables are cached: ``$XDG_CACHE_HOME/torch_homing/routes`` (``~/.cache``)."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "torch_homing" / "routes"


def motion_primitives(env: KheperaHomingEnv) -> np.ndarray:
    """``[3, 3]``: each action's steady step in the robot's frame (forward m, left m, turn rad),
    measured in ``env`` (the robot is moved; do not call mid-episode)."""
    out = np.zeros((3, 3))
    for a in range(3):
        env.reset(options={"pose": (-0.1, -0.25, 0.0)})  # open floor
        for _ in range(3):  # reach steady speed
            env.step(a)
        p = env.pose()
        env.step(a)
        q = env.pose()
        c, s = math.cos(p[2]), math.sin(p[2])
        d = q[:2] - p[:2]
        out[a] = (c * d[0] + s * d[1], -s * d[0] + c * d[1], float(geo.wrap_angle(q[2] - p[2])))
    return out


# ---------------------------------------------------------------- the IR layer, in the plane
def _ray_targets(model: Any, data: Any, z: float) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """What a horizontal ray at height ``z`` can hit: the world body's geoms crossing that height,
    as ("box", centre, [hx, hy, cos, sin]) or ("disc", centre, [r]) (radius measured by rays)."""
    from torch_homing.rendering import import_mujoco

    mujoco = import_mujoco()
    robot = model.body("robot").id
    out = []
    for g in range(model.ngeom):
        if model.geom_bodyid[g] != 0 or model.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE:
            continue
        c = data.geom_xpos[g]
        if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX:
            size, mat = model.geom_size[g], data.geom_xmat[g].reshape(3, 3)
            if abs(mat[2, 2]) < 0.999:
                continue  # tilted (a poster on a wall): inside a wall's footprint anyway
            if abs(z - c[2]) > size[2]:
                continue
            out.append(("box", c[:2].copy(), np.array([*size[:2], mat[0, 0], mat[1, 0]])))
            continue
        hits = []  # the horizontal radius at height z, from 4 rays aimed at the centre
        for ang in np.linspace(0, 2 * np.pi, 4, endpoint=False):
            u = np.array([math.cos(ang), math.sin(ang), 0.0])
            gid = np.array([-1], dtype=np.int32)
            dist = mujoco.mj_ray(
                model,
                data,
                c + 0.3 * u * np.array([1, 1, 0]) + [0, 0, z - c[2]],
                -u,
                None,
                1,
                robot,
                gid,
            )
            if dist >= 0 and gid[0] == g:
                hits.append(0.3 - dist)
        if hits:
            out.append(("disc", c[:2].copy(), np.array([max(hits)])))
    return out


def _ray_lengths(targets, origins: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """Distance along ``direction`` from each of ``origins`` ``[n, 2]`` to the nearest target."""
    best = np.full(len(origins), np.inf)
    for kind, c, s in targets:
        q = origins - c
        if kind == "box":
            hx, hy, cs, sn = s
            qx, qy = cs * q[:, 0] + sn * q[:, 1], -sn * q[:, 0] + cs * q[:, 1]
            ex, ey = cs * direction[0] + sn * direction[1], -sn * direction[0] + cs * direction[1]
            with np.errstate(divide="ignore", invalid="ignore"):
                tx1, tx2 = (-hx - qx) / ex, (hx - qx) / ex
                ty1, ty2 = (-hy - qy) / ey, (hy - qy) / ey
            if abs(ex) < 1e-12:
                tx1, tx2 = np.where(np.abs(qx) <= hx, -np.inf, np.inf), np.full(len(q), np.inf)
            if abs(ey) < 1e-12:
                ty1, ty2 = np.where(np.abs(qy) <= hy, -np.inf, np.inf), np.full(len(q), np.inf)
            t_in = np.maximum(np.minimum(tx1, tx2), np.minimum(ty1, ty2))
            t_out = np.minimum(np.maximum(tx1, tx2), np.maximum(ty1, ty2))
            hit = (t_out >= np.maximum(t_in, 0.0)) & np.isfinite(t_out)
            t = np.where(hit, np.maximum(t_in, 0.0), np.inf)
        else:
            b = q @ direction
            disc = b * b - ((q * q).sum(1) - s[0] ** 2)
            root = np.sqrt(np.maximum(disc, 0.0))
            t_near, t_far = -b - root, -b + root
            t = np.where((disc >= 0) & (t_far >= 0), np.maximum(t_near, 0.0), np.inf)
        np.minimum(best, t, out=best)
    return best


class _IRModel:
    """The 6 IR rays the reactive layer reads (sensor origin and direction in the robot frame)
    and what they can hit; :meth:`fires` is the layer's trigger at many poses at once."""

    def __init__(self, env: KheperaHomingEnv) -> None:
        from torch_homing.rendering import import_mujoco

        mujoco = import_mujoco()
        model, data = env.model, env.data
        env._mujoco_reset_pose((0.0, 0.0, 0.0))
        sites = [model.site(n).id for n in world.IR_NAMES[:6]]
        self.origins = data.site_xpos[sites, :2].copy()
        self.dirs = data.site_xmat[sites].reshape(-1, 3, 3)[:, :2, 2].copy()
        self.dirs /= np.linalg.norm(self.dirs, axis=1, keepdims=True)
        z = float(data.site_xpos[sites[0], 2])
        mujoco.mj_forward(model, data)
        self.targets = _ray_targets(model, data, z)
        self.front, self.diag, self.side = env.ir_front, env.ir_diag, env.ir_side

    def widened(self, margin: float) -> _IRModel:
        """This model with every trigger distance ``margin`` m longer."""
        import copy

        out = copy.copy(self)
        out.front, out.diag, out.side = self.front + margin, self.diag + margin, self.side + margin
        return out

    def within_reach(self, xy: np.ndarray) -> np.ndarray:
        """Whether any target lies within a sensor's offset plus the longest trigger distance of
        each position, at any heading: elsewhere :meth:`fires` is False (a ray shorter than its
        trigger ends within that distance of the robot's centre)."""
        reach = float(np.linalg.norm(self.origins, axis=1).max())
        reach += max(self.front, self.diag, self.side) + 1e-6
        near = np.zeros(len(xy), dtype=bool)
        for kind, c, s in self.targets:
            q = xy - c
            if kind == "box":
                hx, hy, cs, sn = s
                dx = np.maximum(np.abs(cs * q[:, 0] + sn * q[:, 1]) - hx, 0.0)
                dy = np.maximum(np.abs(-sn * q[:, 0] + cs * q[:, 1]) - hy, 0.0)
                dist = np.hypot(dx, dy)
            else:
                dist = np.hypot(q[:, 0], q[:, 1]) - s[0]
            near |= dist <= reach
        return near

    def ranges(self, xy: np.ndarray, yaw: float) -> np.ndarray:
        """``[n, 6]`` IR ranges (m, capped) at positions ``xy`` with heading ``yaw``."""
        c, s = math.cos(yaw), math.sin(yaw)
        rot = np.array([[c, -s], [s, c]])
        out = np.empty((len(xy), 6))
        for k in range(6):
            origin, direction = rot @ self.origins[k], rot @ self.dirs[k]
            out[:, k] = _ray_lengths(self.targets, xy + origin, direction)
        return np.minimum(out, world.IR_RANGE)

    def fires(self, xy: np.ndarray, yaw: float) -> np.ndarray:
        """Whether the IR layer overrides the policy at each position (``ir_override``'s test)."""
        r = self.ranges(xy, yaw)  # l90 l45 l10 r10 r45 r90
        return (
            (np.minimum(r[:, 2], r[:, 3]) < self.front)
            | (np.minimum(r[:, 1], r[:, 4]) < self.diag)
            | (np.minimum(r[:, 0], r[:, 5]) < self.side)
        )


def ir_fires(env: KheperaHomingEnv, poses: np.ndarray) -> np.ndarray:
    """Whether the env's IR layer would override the policy at each (x, y, yaw) of ``poses``,
    from rays cast in the plane (no physics step; moves the robot)."""
    ir = _IRModel(env)
    poses = np.asarray(poses, dtype=float).reshape(-1, 3)
    return np.array([ir.fires(p[None, :2], float(p[2]))[0] for p in poses])


# ------------------------------------------------------------------------ the route table
@dataclass
class RouteTable:
    """The fewest env steps home from every lattice pose, and what follows from it.

    Attributes:
        cost: ``[H, ny, nx]`` steps home (inf: forbidden or no route), headings ``2πh/H``.
        origin: (x, y) of cell (0, 0); ``cell``: the spacing (m).
        motion: :func:`motion_primitives` the table was built with.
        info: how it was built (σ̂², ψ_upper, home-set size, iterations, seconds).
    """

    cost: np.ndarray
    origin: tuple[float, float]
    cell: float
    motion: np.ndarray
    info: dict[str, Any]

    @property
    def n_headings(self) -> int:
        return self.cost.shape[0]

    def _bilinear(self, h: int, x: float, y: float) -> float:
        ny, nx = self.cost.shape[1:]
        fx, fy = (x - self.origin[0]) / self.cell, (y - self.origin[1]) / self.cell
        i, j = math.floor(fx), math.floor(fy)
        if not (0 <= i < nx - 1 and 0 <= j < ny - 1):
            return math.inf
        wx, wy = fx - i, fy - j
        c = self.cost[h % self.n_headings, j : j + 2, i : i + 2]
        w = np.array([[(1 - wx) * (1 - wy), wx * (1 - wy)], [(1 - wx) * wy, wx * wy]])
        finite = np.isfinite(c)
        den = float(w[finite].sum())  # over the allowed corners, as the value iteration
        return float((w[finite] * c[finite]).sum() / den) if den >= 0.5 else math.inf

    def steps_home(self, pose) -> float:
        """Fewest steps home from the continuous ``pose`` (interpolated; inf: none)."""
        x, y, yaw = (float(v) for v in pose)
        fh = (yaw % (2 * math.pi)) / (2 * math.pi / self.n_headings)
        h = math.floor(fh)
        w = fh - h
        a, b = self._bilinear(h, x, y), self._bilinear(h + 1, x, y)
        if math.isinf(a) or math.isinf(b):
            return a if w < 0.5 else b
        return (1 - w) * a + w * b

    def move(self, pose, action: int) -> tuple[float, float, float]:
        """The pose after one steady step of ``action`` (the table's motion model)."""
        x, y, yaw = (float(v) for v in pose)
        fwd, left, turn = self.motion[action]
        c, s = math.cos(yaw), math.sin(yaw)
        return (x + c * fwd - s * left, y + s * fwd + c * left, float(geo.wrap_angle(yaw + turn)))

    def action_costs(self, pose) -> np.ndarray:
        """``[3]``: 1 + steps home after each action (inf: it leads nowhere allowed)."""
        return np.array([1.0 + self.steps_home(self.move(pose, a)) for a in range(3)])

    def best_action(self, pose) -> int:
        """The first action of a shortest route from ``pose`` (ties: the lower index)."""
        return int(np.argmin(self.action_costs(pose)))

    def route(self, pose, steps: int) -> np.ndarray:
        """``[k + 1, 3]``: the shortest route's first ``k ≤ steps`` poses in the motion model
        (stops at home or where no route is left)."""
        out = [tuple(float(v) for v in pose)]
        for _ in range(steps):
            if self.steps_home(out[-1]) < 0.5:
                break
            costs = self.action_costs(out[-1])
            if not np.isfinite(costs.min()):
                break
            out.append(self.move(out[-1], int(np.argmin(costs))))
        return np.array(out)

    def save(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f"{path.stem}.{os.getpid()}.tmp.npz")  # one per writer
        np.savez_compressed(
            tmp,
            cost=self.cost.astype(np.float32),
            origin=np.array(self.origin),
            cell=self.cell,
            motion=self.motion,
            info=json.dumps(self.info),
        )
        os.replace(tmp, path)

    @classmethod
    def load(cls, path: Path) -> RouteTable:
        with np.load(path) as f:
            return cls(
                f["cost"],
                tuple(f["origin"].tolist()),
                float(f["cell"]),
                f["motion"],
                json.loads(str(f["info"])),
            )


class PlannerPolicy:
    """Drives the shortest route in closed loop from the true pose (``info["pose"]``): the
    oracle reference line of the catchment evaluation, not a visual method."""

    name = "shortest_route"
    uses_pose = True

    def __init__(self, table: RouteTable) -> None:
        self.table = table

    def reset(self, obs: dict, info: dict) -> None:
        pass

    def __call__(self, obs: dict, info: dict) -> int:
        return self.table.best_action(info["pose"])


def _cache_key(
    env: KheperaHomingEnv, sigma2: float, cell: float, n_headings: int, bounds: np.ndarray
) -> str:
    src = Path(world.world_file(getattr(env, "xml_file", None))).read_bytes()
    settings = {
        "format": _FORMAT,
        "cell": cell,
        "n_headings": n_headings,
        "sigma2": f"{sigma2:.4g}",
        "bounds": np.round(bounds, 4).tolist(),
        "psi_upper": env.psi_upper,
        "views": env.view_angles,
        "nrb": env.features.nrb_reduce,
        "camera": (env.camera_width, env.camera_height),
        "bin": env.features.bin_size,
        "speeds": (env.forward_speed, env.turn_rate, env.control_period, env.frame_skip),
        "ir": (env.ir_front, env.ir_diag, env.ir_side),
    }
    return hashlib.sha1(src + json.dumps(settings, sort_keys=True).encode()).hexdigest()[:16]


def plan_routes(
    env: KheperaHomingEnv,
    sigma2: float | None = None,
    cell: float = 0.005,
    n_headings: int = 84,
    cache: bool = True,
    max_sweeps: int = 3000,
    bounds: np.ndarray | None = None,
) -> RouteTable:
    """The fewest steps home from every pose of ``env``'s world (see the module docstring).

    Args:
        env: a homing env (moved around; its σ̂² state is put back).
        sigma2: σ̂² for the home set (None: the env's current one), rounded to 2 digits.
        cell, n_headings: the lattice (m, bins per turn).
        cache: read and write the table under :func:`cache_dir`.
        max_sweeps: a bound on the value iteration's sweeps.
        bounds: ``[[x0, x1], [y0, y1]]``, a part of the room to plan in (routes may not leave
            it; for quick checks), or None: the whole room.
    """
    import time

    saved = env.feature_state
    # two significant digits: runs whose σ̂² differ by less share one table (the home set moves
    # by less than a lattice cell); the episodes themselves end by the env's own test
    sigma2 = float(f"{float(saved['sigma2'] if sigma2 is None else sigma2):.2g}")
    bounds = geo.ARENA_BOUNDS if bounds is None else np.asarray(bounds, dtype=float)
    path = cache_dir() / f"{_cache_key(env, sigma2, cell, n_headings, bounds)}.npz"
    if cache and path.is_file():
        return RouteTable.load(path)
    started = time.perf_counter()
    motion = motion_primitives(env)
    (x0, x1), (y0, y1) = bounds
    xs = np.arange(x0, x1 + 1e-9, cell)
    ys = np.arange(y0, y1 + 1e-9, cell)
    gx, gy = np.meshgrid(xs, ys)  # [ny, nx]
    xy = np.stack([gx.ravel(), gy.ravel()], axis=1)
    body_free = geo.clearance(env.obstacles, xy) >= geo.ROBOT_RADIUS + _MARGIN / 2
    ir = _IRModel(env).widened(_MARGIN)
    d_h = 2 * math.pi / n_headings
    allowed = np.zeros((n_headings, *gx.shape), dtype=bool)
    test = body_free & ir.within_reach(xy)  # elsewhere the IR layer stays silent
    for h in range(n_headings):
        ok = body_free.copy()
        ok[test] = ~ir.fires(xy[test], h * d_h)
        allowed[h] = ok.reshape(gx.shape)
    try:
        home = _home_set(env, sigma2, xs, ys, d_h, allowed)
    finally:
        env.feature_state = saved
    cost, sweeps = _value_iteration(allowed, home, motion, cell, d_h, max_sweeps)
    cost = cost.astype(np.float32)
    info = {
        "sigma2": sigma2,
        "psi_upper": env.psi_upper,
        "home_poses": int(home.sum()),
        "allowed_share": float(allowed.mean()),
        "sweeps": sweeps,
        "seconds": round(time.perf_counter() - started, 1),
    }
    table = RouteTable(cost, (float(xs[0]), float(ys[0])), cell, motion, info)
    if cache:
        table.save(path)
    return table


def _home_set(env, sigma2: float, xs, ys, d_h: float, allowed: np.ndarray) -> np.ndarray:
    """Allowed lattice poses whose rendered view is home (NRB ≥ ψ_upper at ``sigma2``): a flood
    fill from the stored views' poses over neighbouring lattice poses (x, y ± 1 cell, heading
    ± 1 bin), so only home and its rim are rendered (the calibration found no NRB ≥ 0.942 more
    than 30 cm from home, so no part of home lies apart from the stored views)."""
    env.feature_state = {**env.feature_state, "sigma2": sigma2}
    n_h, ny, nx = allowed.shape
    home = np.zeros_like(allowed)
    seen = np.zeros_like(allowed)
    cell = xs[1] - xs[0]
    todo = []
    for vx, vy, vyaw in env.stored_view_poses():
        i, j = int(round((vx - xs[0]) / cell)), int(round((vy - ys[0]) / cell))
        h = int(round(vyaw / d_h)) % n_h
        for dh in (-1, 0, 1):  # the lattice poses next to the view: home, unless it is tiny
            todo += [((h + dh) % n_h, j + dj, i + di) for dj in (-1, 0, 1) for di in (-1, 0, 1)]
    while todo:
        h, j, i = todo.pop()
        if not (0 <= j < ny and 0 <= i < nx) or seen[h, j, i]:
            continue
        seen[h, j, i] = True
        if not allowed[h, j, i]:
            continue
        nrb, _ = env.nrb_at((xs[i], ys[j], h * d_h))
        if nrb < env.psi_upper:
            continue
        home[h, j, i] = True
        for dh, dj, di in ((1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)):
            todo.append(((h + dh) % n_h, j + dj, i + di))
    return home


def _value_iteration(allowed, home, motion, cell: float, d_h: float, max_sweeps: int):
    """Bellman sweeps V(s) = 1 + min_a V(move(s, a)), V = 0 at home, from V = _FAR ("no route
    yet") down, until nothing changes by more than ``_TOL`` steps.

    V at a move's end is bilinear in (x, y) on its heading's layer over the corners that have a
    route (weights renormalised), so a forbidden cell or a dead end (a pose too close to a wall
    to turn away) does not leak its cost into its neighbours; a move that ends closer to such
    cells than to routed ones (routed weight < 1/2) is no move.

    Gauss-Seidel: each heading layer is updated in place and the layers after it in the same
    sweep read its new values, heading order alternating up and down, so a chain of turns
    either way travels within one sweep. Jacobi sweeps (every layer from the last sweep's
    values) took about 4x as many sweeps and, stopped at 0.01, were still up to 0.2 steps above
    their own fixed point; these stop within a few thousandths of it."""
    n_h, ny, nx = allowed.shape
    shape = (n_h, ny + 2 * _PAD, nx + 2 * _PAD)
    inner = (slice(_PAD, _PAD + ny), slice(_PAD, _PAD + nx))
    v = np.full(shape, _FAR, dtype=np.float32)
    v[(slice(None), *inner)][home] = 0.0
    routed = (v < _FAR).astype(np.float32)  # the corners with a route, kept up to date
    known = v * routed

    def corners(layer, ix, iy, weights):
        r0, c0 = _PAD + iy, _PAD + ix
        w00, w10, w01, w11 = weights
        return (
            w00 * layer[r0 : r0 + ny, c0 : c0 + nx]
            + w10 * layer[r0 : r0 + ny, c0 + 1 : c0 + 1 + nx]
            + w01 * layer[r0 + 1 : r0 + 1 + ny, c0 : c0 + nx]
            + w11 * layer[r0 + 1 : r0 + 1 + ny, c0 + 1 : c0 + 1 + nx]
        )

    moves = []  # per heading, per action: target layer, integer shift, bilinear weights
    for h in range(n_h):
        per = []
        for fwd, left, turn in motion:
            yaw = h * d_h
            dx = (math.cos(yaw) * fwd - math.sin(yaw) * left) / cell
            dy = (math.sin(yaw) * fwd + math.cos(yaw) * left) / cell
            ix, iy = math.floor(dx), math.floor(dy)
            wx, wy = dx - ix, dy - iy
            weights = ((1 - wx) * (1 - wy), wx * (1 - wy), (1 - wx) * wy, wx * wy)
            per.append(((h + round(turn / d_h)) % n_h, ix, iy, weights))
        moves.append(per)
    blocked = ~allowed | home
    far = np.float32(_FAR)
    version = [0] * n_h  # bumped whenever a layer's routed corners change
    dens = {}  # (h, action) -> (target's version, no move there, the clamped routed weight)
    sweep = 0
    while sweep < max_sweeps:
        sweep += 1
        change = 0.0
        for h in range(n_h) if sweep % 2 else range(n_h - 1, -1, -1):
            best = None
            for a, (target, ix, iy, weights) in enumerate(moves[h]):
                cached = dens.get((h, a))
                if cached is None or cached[0] != version[target]:
                    den = corners(routed[target], ix, iy, weights)
                    cached = (version[target], den < 0.5, np.maximum(den, np.float32(0.5)))
                    dens[h, a] = cached
                _, no_move, den = cached
                q = corners(known[target], ix, iy, weights)
                q /= den
                np.copyto(q, far, where=no_move)
                best = q if best is None else np.minimum(best, q, out=best)
            best += np.float32(1.0)
            new = np.minimum(best, far, out=best)
            old = v[h][inner]
            np.copyto(new, old, where=blocked[h])
            change = max(change, float(np.abs(new - old).max()))
            v[h][inner] = new
            now = v[h] < _FAR
            if not np.array_equal(now, routed[h]):
                routed[h] = now
                version[h] += 1
            np.multiply(v[h], routed[h], out=known[h])
        if change < _TOL:
            break
    cost = v[(slice(None), *inner)].copy()
    cost[~allowed | (cost >= _FAR - 0.5)] = np.inf
    return cost, sweep
