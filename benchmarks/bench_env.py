"""Benchmark: bare render frames/s of the arena vs full env steps/s, and their ratio.

    python benchmarks/bench_env.py [--steps 3000] [--camera 80 60] [--cores N] [--json out.json]

"Bare render" is the env's own renderer (scene update + render + read-back of the robot's
camera, no physics, no features) while the robot moves along a recorded random-policy path, so
both loops draw the same scenes; ``mujoco.Renderer`` (which also flips and copies each frame) is
printed for reference.  The env loop is ``KheperaHomingEnv.step`` with random actions
(physics, IR layer, render, histogram-RBF features, reward, info), resetting when an episode ends.
``--cores N`` also runs both loops in N processes at once (one env each) and sums their rates.
Target (issue 3): env >= 70% of the bare render rate.  ``benchmarks/run_all.py`` runs this too.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import time

import numpy as np
from gymnasium.wrappers import TimeLimit

import torch_homing.envs  # noqa: F401  (headless GL set-up)
from torch_homing.envs.khepera_homing_v0 import KheperaHomingEnv, mujoco


def make_env(width: int, height: int) -> TimeLimit:
    """The env with its registered 1000-step time limit."""
    return TimeLimit(KheperaHomingEnv(camera_width=width, camera_height=height), 1000)


def random_path(env: TimeLimit, steps: int, seed: int) -> tuple[np.ndarray, list]:
    """Random actions, and the poses (qpos) of their first 1000 steps, for the render loops."""
    actions = np.random.default_rng(seed).integers(0, 3, steps)
    env.reset(seed=seed)
    qpos = []
    for a in actions[: min(steps, 1000)]:  # also the warm-up
        env.step(int(a))
        qpos.append(env.unwrapped.data.qpos.copy())
    return actions, [qpos[i % len(qpos)] for i in range(steps)]


class Clock:
    """Wall time and this process's CPU time (which other jobs on the machine do not inflate)."""

    def __enter__(self) -> Clock:
        self.wall, self.cpu = time.perf_counter(), time.process_time()
        return self

    def __exit__(self, *exc) -> None:
        self.wall, self.cpu = time.perf_counter() - self.wall, time.process_time() - self.cpu


def env_time(env: TimeLimit, actions: np.ndarray, seed: int | None) -> Clock:
    """Env steps along ``actions``, resetting where an episode ends; the time they took.

    ``seed``: reset the env with it first (None: go on from where the last call stopped).
    """
    if seed is not None:
        env.reset(seed=seed)
    with Clock() as clock:
        for a in actions:
            _, _, term, trunc, _ = env.step(int(a))
            if term or trunc:
                env.reset()
    return clock


def render_time(env: TimeLimit, poses: list, renderer=None) -> Clock:
    """The env's camera renderer (or a ``mujoco.Renderer``) at ``poses``; the time it took."""
    env = env.unwrapped
    data = mujoco.MjData(env.model)
    with Clock() as clock:
        for q in poses:
            data.qpos[:] = q
            mujoco.mj_kinematics(env.model, data)
            mujoco.mj_camlight(env.model, data)
            if renderer is None:
                env.camera.render_raw(data)
            else:
                renderer.update_scene(data, "eye")
                renderer.render()
    return clock


def bench(steps: int, width: int, height: int, seed: int = 0, block: int = 250) -> dict:
    """The three loops in this process, taking turns in blocks of ``block`` steps (so a
    machine that speeds up or slows down, as a shared one does, changes all three alike);
    frames or steps per second of wall time, and (``*_cpu``) of this process's CPU time."""
    env = make_env(width, height)
    actions, poses = random_path(env, steps, seed)
    ref = mujoco.Renderer(env.unwrapped.model, height, width)
    total = {"env": [0.0, 0.0], "bare": [0.0, 0.0], "ref": [0.0, 0.0]}
    for start in range(0, steps, block):
        part = slice(start, start + block)
        clocks = {
            "env": env_time(env, actions[part], seed if start == 0 else None),
            "bare": render_time(env, poses[part]),
            "ref": render_time(env, poses[part], ref),
        }
        for key, clock in clocks.items():
            total[key][0] += clock.wall
            total[key][1] += clock.cpu
    ref.close()
    env.close()
    (env_w, env_c), (bare_w, bare_c), (ref_w, _) = total["env"], total["bare"], total["ref"]
    return {
        "camera": f"{width}x{height}",
        "steps": steps,
        "bare_render_fps": steps / bare_w,
        "mujoco_renderer_fps": steps / ref_w,
        "env_steps_per_s": steps / env_w,
        "ratio_env_to_bare": bare_w / env_w,
        "bare_render_fps_cpu": steps / bare_c,
        "env_steps_per_s_cpu": steps / env_c,
        "ratio_env_to_bare_cpu": bare_c / env_c,
    }


def _process(kind: str, steps: int, width: int, height: int, seed: int, barrier, queue) -> None:
    env = make_env(width, height)
    actions, poses = random_path(env, steps, seed)
    barrier.wait()
    t0 = time.monotonic()
    env_time(env, actions, seed) if kind == "env" else render_time(env, poses)
    queue.put((t0, time.monotonic()))
    env.close()


def bench_parallel(kind: str, processes: int, steps: int, width: int, height: int) -> float:
    """``kind`` ("env" or "render") in ``processes`` processes at once: total per second.

    Each process has its own env, records its own path and starts at a common barrier; the
    rate is all frames (steps) over the time from the first start to the last finish.
    """
    ctx = mp.get_context("spawn")  # fresh processes: no GL state inherited from this one
    barrier, queue = ctx.Barrier(processes), ctx.Queue()
    procs = [
        ctx.Process(target=_process, args=(kind, steps, width, height, seed, barrier, queue))
        for seed in range(processes)
    ]
    for p in procs:
        p.start()
    spans = [queue.get() for _ in procs]
    for p in procs:
        p.join()
    return processes * steps / (max(t1 for _, t1 in spans) - min(t0 for t0, _ in spans))


def main() -> None:
    """Print the numbers (and optionally write them as JSON)."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--steps", type=int, default=3000)
    p.add_argument("--camera", type=int, nargs=2, default=(80, 60), metavar=("W", "H"))
    p.add_argument("--cores", type=int, default=0, help="also run N processes at once")
    p.add_argument("--json", default=None)
    args = p.parse_args()
    r = bench(args.steps, *args.camera)
    print(f"camera                      {r['camera']}")
    print(f"bare render (env renderer)  {r['bare_render_fps']:8.0f} frames/s")
    print(f"mujoco.Renderer (reference) {r['mujoco_renderer_fps']:8.0f} frames/s")
    print(f"env steps                   {r['env_steps_per_s']:8.0f} steps/s")
    print(f"ratio env / bare render     {r['ratio_env_to_bare']:8.2f}  (target >= 0.70)")
    print(
        f"  the same in CPU time: bare render {r['bare_render_fps_cpu']:.0f} frames/s, env "
        f"{r['env_steps_per_s_cpu']:.0f} steps/s, ratio {r['ratio_env_to_bare_cpu']:.2f}"
    )
    if args.cores:
        for kind, key in (("render", "bare_render_fps"), ("env", "env_steps_per_s")):
            r[f"{key}_{args.cores}_processes"] = bench_parallel(
                kind, args.cores, args.steps, *args.camera
            )
        r["ratio_env_to_bare_all_processes"] = (
            r[f"env_steps_per_s_{args.cores}_processes"]
            / r[f"bare_render_fps_{args.cores}_processes"]
        )
        print(
            f"{args.cores} processes: bare render "
            f"{r[f'bare_render_fps_{args.cores}_processes']:.0f} frames/s, env "
            f"{r[f'env_steps_per_s_{args.cores}_processes']:.0f} steps/s, ratio "
            f"{r['ratio_env_to_bare_all_processes']:.2f}"
        )
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(r, fh, indent=2)


if __name__ == "__main__":
    main()
