"""``homing-train``: Sarsa-conj(0) / Sarsa(λ) on the homing robot (or any Gymnasium env).

One Hydra app for every algorithm: ``homing-train algo=td_conj_fr``,
``homing-train algo=sarsa_lambda algo.lam=0.8 runs=10 episodes=500``. ``runs`` independent agents
learn side by side as one batch (own parameters, traces, episode counters and envs). The loop
below reads top to bottom: act, step, learn, log, checkpoint.
"""

from __future__ import annotations

import functools
import logging
import math
import signal
import sys
import time
from pathlib import Path
from typing import Any

import hydra
import numpy as np
import torch
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf
from tensordict import TensorDict

from torch_homing.config import register_configs
from torch_homing.loss import DivergenceError, TDConjLoss
from torch_homing.policy import GibbsEpsilonGreedy, decay_schedule
from torch_homing.qnet import LinearQNetwork
from torch_homing.trainers import vector
from torch_homing.trainers.checkpoint import (
    CHECKPOINT_NAME,
    CheckpointError,
    load_checkpoint,
    save_checkpoint,
)
from torch_homing.trainers.evaluate import check_theta, evaluate
from torch_homing.trainers.metrics import EpisodeAccumulator, RunLogger
from torch_homing.trainers.summary import print_summary

log = logging.getLogger("torch_homing.train")


class TrainingStopped(Exception):
    """Raised inside the loop by SIGINT/SIGTERM; the loop checkpoints and exits cleanly."""


def resolve_device(name: str) -> torch.device:
    device = torch.device(name)
    if device.type == "cuda" and not torch.cuda.is_available():
        raise ValueError(f"device={name} was asked for, but no CUDA GPU is visible: use device=cpu")
    return device


def fingerprint(cfg: DictConfig, n_features: int, n_actions: int) -> dict[str, Any]:
    """What a resumed run must share with the checkpoint it resumes."""
    return {
        "runs": cfg.runs, "episodes": cfg.episodes, "seed": cfg.seed, "env": cfg.env.id,
        "n_features": n_features, "n_actions": n_actions, "form": cfg.algo.form,
        "lam": cfg.algo.lam, "bounds": cfg.algo.bounds, "dtype": cfg.dtype, "bias": cfg.bias,
        "feature_centering": cfg.feature_centering,
        **({"centering_bias": cfg.centering_bias} if cfg.feature_centering else {}),
        # absent = accumulating, so checkpoints from before trace kinds existed still resume
        **({"trace": cfg.algo.trace} if cfg.algo.trace != "accumulating" else {}),
    }  # fmt: skip


def _flush_denormal(fn):
    """Run ``fn`` with subnormal floats flushed to zero, then restore the default (off).

    Traces of actions not taken decay by γλ every step into subnormals, and every multiply with
    one takes the CPU's slow path. The flag is process-wide, so it must not outlive the run.
    """

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        torch.set_flush_denormal(True)
        try:
            return fn(*args, **kwargs)
        finally:
            torch.set_flush_denormal(False)

    return wrapper


@_flush_denormal
def train(cfg: DictConfig, run_dir: Path) -> dict[str, Any]:
    """Train ``cfg.runs`` agents for ``cfg.episodes`` episodes each, evaluate, return results."""
    run_dir = Path(run_dir)
    resume = cfg.resume
    if resume == "auto":  # a sweep restarted in its own folder: each job goes on where it was
        done = _read_json(run_dir / "results.json")
        if done.get("status") in ("finished", "diverged"):
            log.info("resume=auto: %s already %s; nothing to do", run_dir, done["status"])
            return done
        resume = run_dir if (run_dir / CHECKPOINT_NAME).is_file() else None
    device = resolve_device(cfg.device)
    dtype = getattr(torch, cfg.dtype)
    runs, episodes = cfg.runs, cfg.episodes
    if runs < 1 or episodes < 1:
        raise ValueError(
            f"runs and episodes must be positive, got runs={runs}, episodes={episodes}"
        )
    check_theta(cfg.eval.theta)  # now, not after hours of training
    torch.manual_seed(cfg.seed)
    # Per-step tensors are tiny: extra intra-op threads only spin against the renderer and
    # other jobs (2 processes on 2 cores ran 6x slower with torch's default threads).
    torch.set_num_threads(cfg.torch_threads)
    homing, fkey = cfg.env.homing, cfg.env.features_key

    # -- the world, the learner, the policy -------------------------------------------------
    envs = vector.make(cfg.env, runs, cfg.vector, cfg.vector_workers, **vector.loop_keys(cfg.env))
    # with worker processes the envs take a' and step while the learner updates (Sarsa's a'
    # comes from the pre-update θ, so the results are the same as one after the other)
    pipelined = cfg.pipeline and vector.can_step_async(envs)
    n_actions = int(envs.single_action_space.n)
    # φ(s): the env's own features, or a transform of its raw observation (env.features)
    phi = vector.feature_transform(cfg.env, envs.single_observation_space, device)
    space = envs.single_observation_space
    n_features = (
        phi.n_features if phi is not None else int(np.prod(vector.observation(space, fkey).shape))
    )
    q = LinearQNetwork(n_features, n_actions, runs, bias=cfg.bias, dtype=dtype, device=device,
                       center=cfg.feature_centering,
                       center_bias=cfg.centering_bias)  # fmt: skip
    # alpha=1.0 is the SGD lr below; each run's α_ep enters as its step_weight
    loss = TDConjLoss(q, form=cfg.algo.form, lam=cfg.algo.lam, gamma=cfg.gamma,
                      bounds=cfg.algo.bounds, xi=cfg.algo.xi, trace=cfg.algo.trace,
                      alpha=1.0, lambda_from=cfg.algo.lambda_from,
                      update_rows=cfg.algo.update_rows)  # fmt: skip
    optimizer = torch.optim.SGD(q.parameters(), lr=1.0)  # α_ep enters per run as step_weight
    policy = GibbsEpsilonGreedy(cfg.tau, cfg.gibbs_weight, seed=cfg.seed, device=device)

    # α_ep and ε_ep of every episode number (from 1), looked up per run
    numbers = torch.arange(1, episodes + 2)
    alpha_table = decay_schedule(cfg.alpha0, cfg.n0 * episodes, numbers).numpy()
    epsilon_table = decay_schedule(cfg.epsilon0, cfg.n0_epsilon * episodes, numbers).numpy()

    def alpha_of(ep: np.ndarray) -> np.ndarray:  # ep: the episode being played, from 1
        return alpha_table[np.minimum(ep, episodes + 1) - 1]

    def epsilon_of(ep: np.ndarray) -> np.ndarray:
        return epsilon_table[np.minimum(ep, episodes + 1) - 1]

    def features(array: np.ndarray) -> torch.Tensor:
        x = torch.as_tensor(array, device=device)
        return (phi.features(x) if phi is not None else x).to(dtype).reshape(runs, n_features)

    def act(feats: torch.Tensor, eps: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
        with torch.no_grad():
            return policy(q(feats), torch.as_tensor(eps, device=device, dtype=dtype))

    # -- state of the loop: fresh, or from a checkpoint --------------------------------------
    fp = fingerprint(cfg, n_features, n_actions)
    completed = np.zeros(runs, dtype=np.int64)  # episodes finished, per run
    acc = EpisodeAccumulator(runs)
    total_steps, wall_before = 0, 0.0
    samples: dict[str, list[dict[str, float]]] = {}
    rows: list[dict[str, Any]] = []
    obs, _ = envs.reset(seed=[cfg.seed * 10_007 + r for r in range(runs)])
    feats = features(vector.observation(obs, fkey))
    if resume:
        ckpt = load_checkpoint(resume, fp)
        q.load_state_dict(ckpt["q"])
        loss.load_state_dict(ckpt["loss"])
        optimizer.load_state_dict(ckpt["optimizer"])
        policy.set_rng_state(ckpt["policy_rng"])
        torch.set_rng_state(ckpt["torch_rng"])
        vector.set_states(envs, ckpt["env_states"])
        feats = ckpt["features"].to(device=device, dtype=dtype)
        action, explored = ckpt["action"].to(device), ckpt["explored"].to(device)
        completed = np.asarray(ckpt["completed"], dtype=np.int64)
        total_steps, wall_before = ckpt["total_steps"], ckpt["wall_time"]
        samples, rows = ckpt["samples"], ckpt["rows"]
        acc.load_state(ckpt["accumulator"], time.perf_counter(), ckpt["episode_elapsed"])
        log.info("resumed from %s at %s episodes per run", resume, completed.tolist())
        if (completed >= episodes).any():
            vector.pause(envs, completed >= episodes)
    else:
        acc.reset(np.ones(runs, dtype=bool), time.perf_counter())
        action, explored = act(feats, epsilon_of(completed + 1))
    logger = RunLogger(run_dir, runs, cfg.logger.tensorboard, cfg.logger.csv, rows, homing)
    sample_eps = {e if e > 0 else (episodes if e == -1 else max(1, episodes // 2))
                  for e in cfg.logger.sample_episodes}  # fmt: skip
    sample_runs = {r for r in cfg.logger.sample_runs if r < runs}
    t0 = time.perf_counter()

    def checkpoint() -> Path:
        now = time.perf_counter()
        return save_checkpoint(run_dir / CHECKPOINT_NAME, {
            "fingerprint": fp, "config": OmegaConf.to_container(cfg, resolve=True),
            "q": q.state_dict(), "loss": loss.state_dict(), "optimizer": optimizer.state_dict(),
            "policy_rng": policy.get_rng_state(), "torch_rng": torch.get_rng_state(),
            "env_states": vector.get_states(envs), "features": feats.cpu(),
            "action": action.cpu(), "explored": explored.cpu(), "completed": completed.tolist(),
            "total_steps": total_steps, "wall_time": wall_before + now - t0,
            "samples": samples, "rows": logger.rows, "accumulator": acc.state(),
            "episode_elapsed": (now - acc.start_time).tolist(),
        })  # fmt: skip

    stop = {"signal": None}

    def on_signal(signum, _frame):
        stop["signal"] = signal.Signals(signum).name

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    progress = _progress(cfg, runs * episodes, int(completed.sum()))
    next_checkpoint = _next_multiple(completed.min(), cfg.checkpoint_every)
    status = "finished"
    checkpoint_every, stop_after = cfg.checkpoint_every, cfg.stop_after_episodes
    in_flight = False  # the envs are already stepping with `action` (sent before learning)
    try:
        while (completed < episodes).any():
            active = completed < episodes
            alpha, eps = alpha_of(completed + 1), epsilon_of(completed + 1)

            # -- act in the world; s' is the final observation where an episode ended ---------
            if in_flight:
                obs, reward, terminated, truncated, info = envs.step_wait()
            else:
                obs, reward, terminated, truncated, info = envs.step(action.cpu().numpy())
            done = terminated | truncated
            next_feats_np = vector.final_observation(obs, info, done, fkey)
            next_feats = features(next_feats_np)
            next_action, next_explored = act(next_feats, eps)
            # a' is the next action unless an episode ended (its run starts afresh below, from
            # the updated θ): then send it now, and learn while the envs step
            in_flight = pipelined and not done.any() and stop["signal"] is None
            if in_flight:
                envs.step_async(next_action.cpu().numpy())

            # -- learn: one TD-conj step per run (a frozen run gets weight 0) ---------------
            td = TensorDict({
                "features": feats, "action": action, "step_weight":
                    torch.as_tensor(alpha * active, device=device, dtype=dtype),
                "next": {"features": next_feats, "action": next_action,
                         "reward": torch.as_tensor(reward, device=device, dtype=dtype),
                         "terminated": torch.as_tensor(terminated, device=device),
                         "done": torch.as_tensor(done, device=device)},
            }, batch_size=[runs])  # fmt: skip
            out = loss(td)
            optimizer.zero_grad()
            out["loss_td"].backward()
            optimizer.step()
            if not _all_finite(q.weight):
                bad = (~torch.isfinite(q.weight)).flatten(1).any(1).nonzero().flatten().tolist()
                raise DivergenceError(f"θ became non-finite for runs {bad}")
            total_steps += 1
            q.observe_features(feats, torch.as_tensor(active, device=device))

            # -- measure ----------------------------------------------------------------------
            delta = out["td_error"].detach().cpu().numpy()
            lam = out["lambda"].cpu().numpy()
            trace_l1 = loss.applied_trace().abs().sum(-1).cpu().numpy()
            acc.ret += reward * active
            acc.steps += active
            acc.dtheta += alpha * active * np.abs(delta) * trace_l1
            acc.explored += explored.cpu().numpy() * active
            acc.lam += lam * active
            acc.oob += out["lambda_clipped"].cpu().numpy() * active
            if homing:
                step_info = vector.step_info(info, done)
                step_info["nrb"] = vector.final_observation(obs, info, done, "nrb").reshape(-1)
                acc.reactive += step_info["reactive"] * active
                acc.pos2 += step_info["positional_error"] ** 2 * active
                acc.vec2 += step_info["vectorial_error"] ** 2 * active
            for r in sample_runs:
                if active[r] and completed[r] + 1 in sample_eps:
                    pose = step_info["pose"][r] if homing else (math.nan,) * 3
                    samples.setdefault(f"{r}:{completed[r] + 1}", []).append({
                        "t": int(acc.steps[r]), "alpha": float(alpha[r]), "epsilon": float(eps[r]),
                        "td_error": float(delta[r]), "lambda": float(lam[r]),
                        "lambda_raw": float(out["lambda_raw"][r]), "action": int(action[r]),
                        "explored": int(explored[r]), "reward": float(reward[r]),
                        "reactive": int(step_info["reactive"][r]) if homing else 0,
                        "nrb": float(step_info["nrb"][r]) if homing else math.nan,
                        "x": float(pose[0]), "y": float(pose[1]), "yaw": float(pose[2]),
                    })  # fmt: skip

            # -- episode ends: log the row, start the next episode with its own ε -------------
            ended = done & active
            if ended.any():
                now = time.perf_counter()
                sigma2 = vector.sigma2(envs) if homing else [math.nan] * runs
                for r in np.flatnonzero(ended):
                    ep = int(completed[r]) + 1
                    row = {"run": int(r), "episode": ep, "success": int(terminated[r]),
                           "alpha": float(alpha[r]), "epsilon": float(eps[r]),
                           "sigma2": float(sigma2[r]), "total_steps": total_steps,
                           **acc.row(r, now)}  # fmt: skip
                    logger.log_episode(row)
                    if f"{r}:{ep}" in samples:
                        logger.log_sample_episode(int(r), ep, samples.pop(f"{r}:{ep}"))
                    progress.update(1)
                    progress.set_postfix(
                        run=int(r),
                        ret=f"{row['return']:.1f}",
                        steps=row["steps"],
                        sps=f"{total_steps / max(now - t0, 1e-9):.0f}",
                    )
                completed[ended] += 1
                acc.reset(ended, now)
                q.end_episode(torch.as_tensor(ended, device=device))
                if (completed[ended] >= episodes).any():  # a run is done: its env stops
                    vector.pause(envs, completed >= episodes)  # (the evaluation's reset wakes it)
            feats = features(vector.observation(obs, fkey))  # the reset obs where an episode ended
            if done.any():
                fresh_action, fresh_explored = act(
                    feats, epsilon_of(np.minimum(completed + 1, episodes))
                )
                done_t = torch.as_tensor(done, device=device)
                action = torch.where(done_t, fresh_action, next_action)
                explored = torch.where(done_t, fresh_explored, next_explored)
            else:
                action, explored = next_action, next_explored

            # -- checkpoint, stop -------------------------------------------------------------
            if checkpoint_every and completed.min() >= next_checkpoint:
                checkpoint()
                next_checkpoint = _next_multiple(completed.min(), checkpoint_every)
            if stop["signal"] is not None and not in_flight:  # else stop after the next step
                raise TrainingStopped(stop["signal"])
            if stop_after is not None and completed.min() >= stop_after:
                raise TrainingStopped(f"stop_after_episodes={stop_after}")
    except TrainingStopped as why:
        path = checkpoint()
        status = "interrupted"
        log.warning("stopped by %s: checkpoint %s; continue with resume=%s", why, path, run_dir)
    except DivergenceError as err:
        status = "diverged"
        log.error("%s. The last good checkpoint is kept in %s; lower alpha0 and rerun "
                  "(or resume from it with a smaller step size).", err, run_dir)  # fmt: skip
        raise
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        progress.close()
        if status != "finished":
            logger.close()
            envs.close()

    path = run_dir / CHECKPOINT_NAME if status == "interrupted" else checkpoint()
    wall = wall_before + time.perf_counter() - t0
    results = {"status": status, "total_steps": total_steps, "wall_time": wall,
               "steps_per_second": total_steps / max(wall, 1e-9),  # over every session
               "checkpoint": str(path), "completed": completed.tolist()}  # fmt: skip
    if status == "interrupted":
        _write_json(run_dir / "results.json", results)
        return results
    results["evaluation"] = evaluate(cfg, q, envs, logger, device)
    if cfg.logger.plots:
        from torch_homing.trainers.plots import write_training_plots

        write_training_plots(run_dir, logger, envs if homing else None)
    logger.log_scalars("train", {"wall_time": wall, "total_steps": total_steps})
    logger.close()
    envs.close()
    _write_json(run_dir / "results.json", results)
    return results


def _all_finite(x: torch.Tensor) -> bool:
    """``isfinite(x).all()`` in one pass: a float64 sum of float32 (or smaller) values is
    finite exactly when all of them are (it cannot overflow); ~5x faster at 32 runs."""
    if x.dtype in (torch.float32, torch.float16, torch.bfloat16):
        return bool(torch.isfinite(x.sum(dtype=torch.float64)))
    return bool(torch.isfinite(x).all())


def _next_multiple(value: int, every: int) -> int:
    return (int(value) // every + 1) * every if every else sys.maxsize


def _progress(cfg: DictConfig, total: int, initial: int):
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, unit="ep", disable=not cfg.progress, leave=False,
                desc=f"{cfg.algo.name} x{cfg.runs}")  # fmt: skip


def _write_json(path: Path, data: dict[str, Any]) -> None:
    import json

    path.write_text(json.dumps(data, indent=2, default=float))


def _read_json(path: Path) -> dict[str, Any]:
    import json

    return json.loads(path.read_text()) if path.is_file() else {}


register_configs()


@hydra.main(config_path="pkg://torch_homing.conf", config_name="config", version_base="1.3")
def main(cfg: DictConfig) -> float | None:
    """Hydra entry point: train in Hydra's run folder; a clear one-line error on bad input."""
    hydra_cfg = HydraConfig.get()
    run_dir = Path(hydra_cfg.runtime.output_dir)
    try:
        results = train(cfg, run_dir)
    except DivergenceError as err:
        # recorded, so a report shows it and resume=auto does not rerun a deterministic failure
        _write_json(run_dir / "results.json", {"status": "diverged", "error": str(err)})
        log.error("DivergenceError: %s", err)
        if hydra_cfg.mode == RunMode.MULTIRUN:
            return None  # one diverging job of a sweep must not stop the others
        raise SystemExit(2) from err
    except (CheckpointError, ValueError, RuntimeError) as err:
        log.error("%s: %s", type(err).__name__, err)
        raise SystemExit(2) from err
    ev = results.get("evaluation") or {}
    print_summary(results, run_dir, cfg.env.homing)  # the numbers are in results.json
    return ev.get("train_start", {}).get("mean_steps")


if __name__ == "__main__":
    main()
