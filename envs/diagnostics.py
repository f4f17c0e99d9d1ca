"""Diagnostics of the homing world: Fig. 2, ψ calibration, the scripted optimal route, views.

Run ``python -m torch_homing.envs.diagnostics --help``:

* ``fig2 --out fig2.png``: NRB against the home view while turning in place at home, -90..+90 deg
  (the paper's Fig. 2), with the camera view at 0 deg.
* ``calibrate --out calib.json``: NRB on a grid of poses over the room versus at home, for σ̂² at
  its initial value and after random-policy episodes; proposes ψ_upper / ψ_lower (docs/env.md).
* ``route``: drive the designated optimal route with a scripted controller and count the steps.
* ``view --out view.png [--pose x y yaw_deg]``: save the camera view (and the room from above).
* ``probe-features``, ``imitate-route``, ``random-walk``, ``value-fit``: probes of what the
  features and ψ allow, without training (:mod:`torch_homing.envs.probes`).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

from torch_homing.envs import geometry as geo
from torch_homing.envs import probes
from torch_homing.envs.probes import RouteDriver

__all__ = [
    "turn_in_place_nrb",
    "single_peak_report",
    "scan_histograms",
    "nrb_for_sigma2",
    "sigma2_after_random_episodes",
    "calibrate",
    "RouteDriver",
    "drive_route",
    "main",
]


def _make_env(**kwargs: Any):  # imported lazily so --help works without a GL backend
    from torch_homing.envs.khepera_homing_v0 import KheperaHomingEnv

    return KheperaHomingEnv(**kwargs)


# ------------------------------------------------------------------------------------ Fig. 2
def turn_in_place_nrb(
    env: Any, step_deg: float = 2.0, span_deg: float = 90.0, view: int | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """(angles in deg, NRB) while the robot turns in place at home from -span to +span.

    NRB is against the home view (the central stored view) unless ``view`` names another, as in
    the paper's Fig. 2 (one stored view); σ̂² statistics are not touched.
    """
    hx, hy, hyaw = env.home_pose()
    j = env.n_views // 2 if view is None else view
    angles = np.arange(-span_deg, span_deg + 1e-9, step_deg)
    nrb = np.array(
        [env.nrb_at((hx, hy, hyaw + math.radians(a)))[1][j] for a in angles], dtype=float
    )
    return angles, nrb


def single_peak_report(
    angles: np.ndarray,
    values: np.ndarray,
    peak_tol_deg: float = 2.0,
    lobe_slack: float = 0.005,
    tail_slack: float = 0.03,
    min_drop: float = 0.05,
) -> dict[str, Any]:
    """Check that ``values`` (NRB over turning angles) has a single peak at 0 deg.

    With ``peak`` the maximum, ``base`` the minimum and ``half = (peak + base) / 2``:

    1. the maximum is within ``peak_tol_deg`` of 0 deg;
    2. the main lobe, from the peak outwards on each side until the curve first drops below
       ``half``, falls monotonically: no point rises more than ``lobe_slack`` above the lowest
       point before it (counted from the peak);
    3. outside the lobe nothing comes back up to ``half`` (no second peak of even half the
       height), and no bump anywhere rises more than ``tail_slack`` over the running minimum;
    4. both ends are at least ``min_drop`` below the peak.
    """
    angles, values = np.asarray(angles, float), np.asarray(values, float)
    i0 = int(np.argmax(values))
    peak, base = float(values[i0]), float(values.min())
    half = 0.5 * (peak + base)
    lobe_rise = tail_rise = 0.0
    second = False
    for side in (values[i0::-1], values[i0:]):
        rise = side - np.minimum.accumulate(side)
        below = np.nonzero(side < half)[0]
        end = int(below[0]) if len(below) else len(side)
        lobe_rise = max(lobe_rise, float(rise[:end].max()))
        tail_rise = max(tail_rise, float(rise.max()))
        second = second or bool(len(below) and (side[end:] >= half).any())
    drop = float(peak - max(values[0], values[-1]))
    checks = {
        "peak_at_zero": abs(float(angles[i0])) <= peak_tol_deg,
        "lobe_monotone": lobe_rise <= lobe_slack,
        "no_second_peak": (not second) and tail_rise <= tail_slack,
        "ends_low": drop >= min_drop,
    }
    return {
        "ok": all(checks.values()),
        **checks,
        "peak_deg": float(angles[i0]),
        "peak": peak,
        "half_height": half,
        "lobe_max_rise": lobe_rise,
        "max_rise": tail_rise,
        "drop_to_ends": drop,
    }


def fig2(out: str, step_deg: float = 2.0, **env_kwargs: Any) -> dict[str, Any]:
    """Write the Fig. 2 PNG (home view and NRB while turning in place); return the peak check."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    env = _make_env(**env_kwargs)
    angles, nrb = turn_in_place_nrb(env, step_deg=step_deg)
    report = single_peak_report(angles, nrb)
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.6), gridspec_kw={"width_ratios": [1, 1.6]})
    ax[0].imshow(env.stored_views[env.n_views // 2])
    ax[0].set_title("(a) home view (stored view at 0°)")
    ax[0].axis("off")
    ax[1].plot(angles, nrb, "o-", ms=3)
    ax[1].axhline(env.psi_upper, color="r", ls="--", lw=1, label=f"ψ_upper {env.psi_upper:.3f}")
    ax[1].axhline(env.psi_lower, color="g", ls=":", lw=1, label=f"ψ_lower {env.psi_lower:.3f}")
    ax[1].set_xlabel("rotation at home (deg; + is to the left)")
    ax[1].set_ylabel("NRB vs stored view")
    ax[1].set_title(f"(b) NRB turning in place, σ̂² = {float(env.features.sigma2):.3g}")
    ax[1].legend(loc="lower center", fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    env.close()
    return report


# ---------------------------------------------------------------------------- calibration
def scan_histograms(env: Any, poses: np.ndarray) -> np.ndarray:
    """Histograms ``[N, 3, B]`` of the views at ``poses`` ``[N, 3]`` (x, y, yaw)."""
    out = np.empty((len(poses), 3, env.features.n_bins))
    for i, p in enumerate(poses):
        out[i] = env.features.histogram_numpy(env.view_at(tuple(p)))
    return out


def nrb_for_sigma2(features: Any, hist: np.ndarray, sigma2: float) -> np.ndarray:
    """NRB of histograms under another σ̂² (the features' own state is left as it was)."""
    saved = features.sigma2.clone()
    try:
        features.sigma2.fill_(sigma2)
        phi = features.features_from_histograms(torch.from_numpy(hist)).to(torch.float64)
        return features.nrb(phi).numpy()
    finally:
        features.sigma2.copy_(saved)


def sigma2_after_random_episodes(
    n_episodes: int = 5, max_steps: int = 1000, seed: int = 0, **env_kwargs: Any
) -> list[float]:
    """σ̂² after each of ``n_episodes`` uniform-random-policy episodes from the training start."""
    env = _make_env(**env_kwargs)
    rng = np.random.default_rng(seed)
    values = []
    env.reset(seed=seed)
    for _ in range(n_episodes):
        for _ in range(max_steps):  # home, or the time limit
            _, _, term, _, _ = env.step(int(rng.integers(3)))
            if term:
                break
        env.reset()
        values.append(float(env.features.sigma2))
    env.close()
    return values


def _grid_poses(env: Any, spacing: float, yaw_step_deg: float) -> np.ndarray:
    (x0, x1), (y0, y1) = geo.ARENA_BOUNDS
    m = geo.ROBOT_RADIUS + 0.005
    xs = np.arange(x0 + m, x1 - m + 1e-9, spacing)
    ys = np.arange(y0 + m, y1 - m + 1e-9, spacing)
    yaws = np.radians(np.arange(-180, 180, yaw_step_deg))
    out = [(x, y, a) for x in xs for y in ys if geo.is_free(env.obstacles, x, y, m) for a in yaws]
    return np.array(out)


def _home_neighbourhood(env: Any, radius: float, step: float, yaw_span: float, yaw_step: float):
    out = []
    for vx, vy, vyaw in env.stored_view_poses():
        for dx in np.arange(-radius, radius + 1e-9, step):
            for dy in np.arange(-radius, radius + 1e-9, step):
                if math.hypot(dx, dy) > radius + 1e-9:
                    continue
                for da in np.arange(-yaw_span, yaw_span + 1e-9, yaw_step):
                    out.append((vx + dx, vy + dy, vyaw + math.radians(da)))
    return np.array(out)


def _home_distance(env: Any, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per pose and stored view: distance (m) and heading error (deg), ``[N, m]`` each."""
    vp = np.array(env.stored_view_poses())
    d = np.hypot(poses[:, None, 0] - vp[None, :, 0], poses[:, None, 1] - vp[None, :, 1])
    ang = np.degrees(np.abs(geo.wrap_angle(poses[:, None, 2] - vp[None, :, 2])))
    return d, ang


def _near(d: np.ndarray, ang: np.ndarray, radius: float, yaw_deg: float) -> np.ndarray:
    """Poses within ``radius`` and ``yaw_deg`` of at least one stored-view pose."""
    return ((d <= radius) & (ang <= yaw_deg)).any(axis=1)


def calibrate(
    spacing: float = 0.04,
    yaw_step_deg: float = 15.0,
    n_random_episodes: int = 3,
    random_max_steps: int = 1000,
    term_radius: float = 0.05,
    term_yaw_deg: float = 15.0,
    hap_radius: float = 0.20,
    hap_yaw_deg: float = 45.0,
    margin: float = 0.002,
    seed: int = 0,
    **env_kwargs: Any,
) -> dict[str, Any]:
    """NRB at home vs. anywhere else, for the σ̂² values training goes through; propose ψ.

    Poses: a grid over the free floor (``spacing`` m, ``yaw_step_deg``) plus a fine grid around
    each stored-view pose (within 10 cm and 30 deg, at 1 cm and 5 deg).  σ̂²: its initial value
    (the stored views' spread, episode 1 only) and the values after each of
    ``n_random_episodes`` random-policy episodes (the "operating" σ̂²: the running mean changes
    slowly after them).  Proposal, at the operating σ̂² (worst case over them):

    * ψ_upper = the highest NRB of any pose farther than ``term_radius`` or turned more than
      ``term_yaw_deg`` from every stored-view pose, plus ``margin``: termination only near home;
    * ψ_lower = the same outside ``hap_radius`` / ``hap_yaw_deg`` (home-at-perspective is the
      neighbourhood of home with the desired orientation), capped at ψ_upper - margin.
    """
    env = _make_env(**env_kwargs)
    sig0 = float(env.features.sigma2)
    sig_rand = sigma2_after_random_episodes(
        n_random_episodes, random_max_steps, seed=seed, **env_kwargs
    )
    poses = np.concatenate(
        [
            _grid_poses(env, spacing, yaw_step_deg),
            _home_neighbourhood(env, 0.10, 0.01, 30.0, 5.0),
        ]
    )
    hist = scan_histograms(env, poses)
    d_all, a_all = _home_distance(env, poses)
    outside_term = ~_near(d_all, a_all, term_radius, term_yaw_deg)
    outside_hap = ~_near(d_all, a_all, hap_radius, hap_yaw_deg)
    # for reporting: the stored view a pose is closest to (position first, then heading)
    j = np.argmin(d_all / 0.03 + a_all / 12.0, axis=1)
    zones = {
        "poses": poses,
        "outside_term": outside_term,
        "outside_hap": outside_hap,
        "at_home": _near(d_all, a_all, 1e-6, 1e-6),
        "beyond_30cm": (d_all > 0.30).all(axis=1),
        "dist": d_all[np.arange(len(poses)), j],
        "dyaw": a_all[np.arange(len(poses)), j],
    }
    labelled = [("initial", sig0)] + [
        (f"after {k + 1} random episodes", v) for k, v in enumerate(sig_rand)
    ]
    nrbs = {label: nrb_for_sigma2(env.features, hist, s2) for label, s2 in labelled}
    operating = [label for label, _ in labelled[1:]] or ["initial"]
    psi_upper = max(float(nrbs[k][outside_term].max()) for k in operating) + margin
    psi_lower = max(float(nrbs[k][outside_hap].max()) for k in operating) + margin
    psi_lower = min(psi_lower, psi_upper - margin)
    rows = [
        _calibration_row(label, s2, nrbs[label], zones, psi_upper, psi_lower)
        for label, s2 in labelled
    ]
    env.close()
    return {
        "psi_upper": round(psi_upper, 4),
        "psi_lower": round(psi_lower, 4),
        "n_poses": len(poses),
        "settings": {
            "spacing_m": spacing,
            "yaw_step_deg": yaw_step_deg,
            "term_zone": [term_radius, term_yaw_deg],
            "hap_zone": [hap_radius, hap_yaw_deg],
            "margin": margin,
            "n_random_episodes": n_random_episodes,
            "random_max_steps": random_max_steps,
            "env_kwargs": env_kwargs,
        },
        "per_sigma2": rows,
    }


def _calibration_row(
    label: str, s2: float, nrb: np.ndarray, zones: dict[str, np.ndarray], upper: float, lower: float
) -> dict[str, Any]:
    """One σ̂²'s line of the calibration report: NRB at home, the highest NRB outside each zone,
    and how far from a stored view the poses that would terminate (NRB >= ``upper``) or be at
    home-at-perspective (>= ``lower``) lie."""
    dist, dyaw = zones["dist"], zones["dyaw"]
    i_out = int(np.argmax(np.where(zones["outside_term"], nrb, -np.inf)))
    term, hap = nrb >= upper, nrb >= lower
    return {
        "sigma2_label": label,
        "sigma2": s2,
        "nrb_at_stored_view_poses": float(nrb[zones["at_home"]].min()),
        "max_nrb_outside_term_zone": float(nrb[i_out]),
        "its_pose": [round(float(v), 4) for v in zones["poses"][i_out]],
        "max_nrb_outside_hap_zone": float(nrb[zones["outside_hap"]].max()),
        "max_nrb_beyond_30cm": float(nrb[zones["beyond_30cm"]].max()),
        "terminating_poses": int(term.sum()),
        "terminating_max_dist_m": float(dist[term].max()) if term.any() else None,
        "terminating_max_dyaw_deg": float(dyaw[term].max()) if term.any() else None,
        "hap_max_dist_m": float(dist[hap].max()) if hap.any() else None,
        "hap_max_dyaw_deg": float(dyaw[hap].max()) if hap.any() else None,
    }


# ---------------------------------------------------------------------------- scripted route
def drive_route(max_steps: int = 400, **env_kwargs: Any) -> dict[str, Any]:
    """Drive the optimal route from the training start; steps to termination and to home."""
    env = _make_env(**env_kwargs)
    driver = RouteDriver(env)
    _, info = env.reset(seed=0)
    hx, hy, _ = env.home_pose()
    steps_home = None
    poses = [info["pose"]]
    out: dict[str, Any] = {"terminated": False}
    for t in range(1, max_steps + 1):
        _, _, term, _, info = env.step(driver(info["pose"]))
        poses.append(info["pose"])
        if steps_home is None and math.hypot(info["pose"][0] - hx, info["pose"][1] - hy) < 0.01:
            steps_home = t
        if term or t == max_steps:  # home, or the time limit
            out.update(terminated=term, steps=t, final_pose=[float(v) for v in info["pose"]])
            break
    out["steps_to_within_1cm_of_home"] = steps_home
    p = np.array(poses)
    out["path_length_m"] = float(np.linalg.norm(np.diff(p[:, :2], axis=0), axis=1).sum())
    r = env.route()
    out["route_length_m"] = float(np.linalg.norm(np.diff(r, axis=0), axis=1).sum())
    out["positional_rms_m"] = float(
        np.sqrt(np.mean([geo.positional_error(r, q[:2]) ** 2 for q in p]))
    )
    env.close()
    return out


# ------------------------------------------------------------------------------------ CLI
def _view(out: str, pose: Sequence[float] | None, **env_kwargs: Any) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    env = _make_env(render_mode="rgb_array", **env_kwargs)
    env.reset(seed=0)
    if pose is not None:
        env.reset(options={"pose": (pose[0], pose[1], math.radians(pose[2]))})
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    ax[0].imshow(env.camera.render(env.data))
    ax[0].set_title("camera")
    ax[1].imshow(env.render())
    ax[1].set_title("room from above")
    for a in ax:
        a.axis("off")
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
    env.close()


def main(argv: Sequence[str] | None = None) -> int:
    """Command line entry point (see the module docstring)."""
    p = argparse.ArgumentParser(prog="python -m torch_homing.envs.diagnostics")
    sub = p.add_subparsers(dest="cmd", required=True)
    f = sub.add_parser("fig2", help="NRB turning in place at home (Fig. 2) as a PNG")
    f.add_argument("--out", default="fig2.png")
    f.add_argument("--step-deg", type=float, default=2.0)
    c = sub.add_parser("calibrate", help="NRB at home vs elsewhere; propose psi_upper/lower")
    c.add_argument("--out", default=None, help="write the full report as JSON")
    c.add_argument("--spacing", type=float, default=0.04)
    c.add_argument("--yaw-step", type=float, default=15.0)
    c.add_argument("--episodes", type=int, default=3)
    c.add_argument("--episode-steps", type=int, default=1000)
    sub.add_parser("route", help="drive the optimal route with a scripted controller")
    v = sub.add_parser("view", help="save the camera view and the room from above as a PNG")
    v.add_argument("--out", default="view.png")
    v.add_argument("--pose", type=float, nargs=3, metavar=("X", "Y", "YAW_DEG"))
    for q in (f, c, v):
        q.add_argument("--camera", type=int, nargs=2, default=(80, 60), metavar=("W", "H"))
    probes.add_parsers(sub)
    args = p.parse_args(argv)
    if getattr(args, "probe", None) is not None:
        return probes.run(args)
    kw = {}
    if getattr(args, "camera", None) is not None:
        kw = {"camera_width": args.camera[0], "camera_height": args.camera[1]}
    if args.cmd == "fig2":
        rep = fig2(args.out, step_deg=args.step_deg, **kw)
        print(json.dumps(rep, indent=2))
        return 0 if rep["ok"] else 1
    if args.cmd == "calibrate":
        rep = calibrate(
            spacing=args.spacing,
            yaw_step_deg=args.yaw_step,
            n_random_episodes=args.episodes,
            random_max_steps=args.episode_steps,
            **kw,
        )
        text = json.dumps(rep, indent=2)
        if args.out:
            with open(args.out, "w") as fh:
                fh.write(text + "\n")
        print(text)
        return 0
    if args.cmd == "route":
        print(json.dumps(drive_route(), indent=2))
        return 0
    if args.cmd == "view":
        _view(args.out, args.pose, **kw)
        print(args.out)
        return 0
    return 2


if __name__ == "__main__":
    sys.exit(main())
