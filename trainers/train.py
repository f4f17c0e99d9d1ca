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

from torch_homing import transforms
from torch_homing.config import ConfigError, register_configs, validate
from torch_homing.loss import DivergenceError, TDConjLoss, reading_parts
from torch_homing.policy import GibbsEpsilonGreedy, decay_schedule
from torch_homing.qnet import LinearQNetwork
from torch_homing.trainers import homing as homing_hooks
from torch_homing.trainers import study, vector
from torch_homing.trainers.checkpoint import (
    CHECKPOINT_NAME,
    CheckpointError,
    config_fingerprint,
    get_states,
    load_checkpoint,
    resume_folder,
    save_checkpoint,
    set_states,
)
from torch_homing.trainers.evaluate import evaluate
from torch_homing.trainers.launch import (
    ExitCode,
    finished_status,
    register_resolvers,
    schema_defaults,
    source_commit,
)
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
    """What a resumed run must share with the checkpoint it resumes: every setting but the
    ``checkpoint.RESUMABLE`` ones, and the shapes the env gave."""
    config = config_fingerprint(OmegaConf.to_container(cfg, resolve=True))
    return {**config, "n_features": n_features, "n_actions": n_actions}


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
    validate(cfg)  # every range and choice, now, not after hours of training
    resume = cfg.resume
    if resume == "auto":  # a sweep restarted in its own folder: each job goes on where it was
        if status := finished_status(run_dir):
            log.info("resume=auto: %s already %s; nothing to do", run_dir, status)
            return _read_json(run_dir / "results.json")
        resume = run_dir if (run_dir / CHECKPOINT_NAME).is_file() else None
    elif resume is not None and _other_folder(resume, run_dir):
        log.warning("resume=%s continues in another folder, %s: the history logged before the "
                    "checkpoint (TensorBoard events, samples) stays in %s", resume, run_dir,
                    resume_folder(resume))  # fmt: skip
    device = resolve_device(cfg.device)
    dtype = getattr(torch, cfg.dtype)
    runs, episodes = cfg.runs, cfg.episodes
    parts = reading_parts(cfg.algo.get("reading", "gradient"), cfg.algo.get("lambda_from"),
                          cfg.algo.get("update_rows"))  # fmt: skip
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
    phi = transforms.from_config(cfg.env, envs.single_observation_space, device)
    space = envs.single_observation_space
    n_features = (
        phi.n_features if phi is not None else int(np.prod(vector.observation(space, fkey).shape))
    )
    q = LinearQNetwork(n_features, n_actions, runs, bias=cfg.bias, dtype=dtype, device=device,
                       center=cfg.feature_centering,
                       center_bias=cfg.centering_bias)  # fmt: skip
    # θ moves by step_weight × the step: each run's α_ep is its step_weight (alpha=1.0)
    loss = TDConjLoss(q, form=cfg.algo.form, lam=cfg.algo.lam, gamma=cfg.gamma,
                      bounds=cfg.algo.bounds, xi=cfg.algo.xi, trace=cfg.algo.trace,
                      alpha=1.0, reading=cfg.algo.get("reading", "gradient"),
                      lambda_from=parts[0], update_rows=parts[1])  # fmt: skip
    policy = GibbsEpsilonGreedy(cfg.tau, cfg.gibbs_weight, seed=cfg.seed, device=device)

    # α_ep and ε_ep of every episode number (from 1), looked up per run; α₀ is per run (a study)
    numbers = torch.arange(1, episodes + 2)
    alpha0 = study.run_alpha0(cfg)
    alpha_table = study.alpha_table(cfg)  # [EP + 1, runs]
    epsilon_table = decay_schedule(cfg.epsilon0, cfg.n0_epsilon * episodes, numbers).numpy()

    def alpha_of(ep: np.ndarray) -> np.ndarray:  # ep: the episode being played, from 1
        return alpha_table[np.minimum(ep, episodes + 1) - 1, np.arange(runs)]

    def epsilon_of(ep: np.ndarray) -> np.ndarray:
        return epsilon_table[np.minimum(ep, episodes + 1) - 1]

    def features(array: np.ndarray) -> torch.Tensor:
        x = torch.as_tensor(array, device=device)
        return (phi.features(x) if phi is not None else x).to(dtype).reshape(runs, n_features)

    def act(u: torch.Tensor, eps: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
        with torch.no_grad():
            return policy(q.values(u), torch.as_tensor(eps, device=device, dtype=dtype))

    # -- state of the loop: fresh, or from a checkpoint --------------------------------------
    fp = fingerprint(cfg, n_features, n_actions)
    completed = np.zeros(runs, dtype=np.int64)  # episodes finished, per run
    diverged_at = np.zeros(runs, dtype=np.int64)  # a study's run stopped in this episode (0: not)
    acc = EpisodeAccumulator(runs, device)
    total_steps, wall_before = 0, 0.0
    samples: dict[str, list[dict[str, float]]] = {}
    rows: list[dict[str, Any]] = []
    obs, _ = envs.reset(seed=study.run_seeds(cfg))
    feats = features(vector.observation(obs, fkey))
    if resume:
        ckpt = load_checkpoint(resume, fp, schema_defaults())
        q.load_state_dict(ckpt["q"])
        loss.load_state_dict(ckpt["loss"])
        policy.set_rng_state(ckpt["policy_rng"])
        torch.set_rng_state(ckpt["torch_rng"])
        set_states(envs, ckpt["env_states"])
        feats = ckpt["features"].to(device=device, dtype=dtype)
        action, explored = ckpt["action"].to(device), ckpt["explored"].to(device)
        completed = np.asarray(ckpt["completed"], dtype=np.int64)
        diverged_at = np.asarray(ckpt.get("diverged_at", diverged_at), dtype=np.int64)
        total_steps, wall_before = ckpt["total_steps"], ckpt["wall_time"]
        samples, rows = ckpt["samples"], ckpt["rows"]
        acc.load_state(ckpt["accumulator"], time.perf_counter(), ckpt["episode_elapsed"])
        log.info("resumed from %s at %s episodes per run", resume, completed.tolist())
        if (completed >= episodes).any():
            vector.pause(envs, completed >= episodes)
    else:
        acc.reset(np.ones(runs, dtype=bool), time.perf_counter())
        action, explored = act(q.net_input(feats), epsilon_of(completed + 1))
    logger = RunLogger(run_dir, runs, cfg.logger.backend, cfg.logger.csv, rows, homing,
                       project=cfg.logger.project, offline=cfg.logger.offline,
                       tracking_uri=cfg.logger.tracking_uri)  # fmt: skip
    sample_eps = {e if e > 0 else (episodes if e == -1 else max(1, episodes // 2))
                  for e in cfg.logger.sample_episodes}  # fmt: skip
    sample_runs = {r for r in cfg.logger.sample_runs if r < runs}
    t0 = time.perf_counter()

    def checkpoint() -> Path:
        now = time.perf_counter()
        return save_checkpoint(run_dir / CHECKPOINT_NAME, {
            "fingerprint": fp, "config": OmegaConf.to_container(cfg, resolve=True),
            "q": q.state_dict(), "loss": loss.state_dict(),
            "policy_rng": policy.get_rng_state(), "torch_rng": torch.get_rng_state(),
            "env_states": get_states(envs), "features": feats.cpu(),
            "action": action.cpu(), "explored": explored.cpu(), "completed": completed.tolist(),
            "diverged_at": diverged_at.tolist(), "total_steps": total_steps,
            "wall_time": wall_before + now - t0,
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
    in_study = study.is_study(cfg)
    in_flight = False  # the envs are already stepping with `action` (sent before learning)
    u = q.net_input(feats)  # Q's input for s: φ (centred) and the bias input
    stale = True  # the per-run α_ep, ε_ep and active runs change only where an episode ends
    try:
        while (completed < episodes).any():
            if stale:
                stale, active = False, completed < episodes
                alpha, eps = alpha_of(completed + 1), epsilon_of(completed + 1)
                weight = torch.as_tensor(alpha * active, device=device, dtype=dtype)
                eps_t = torch.as_tensor(eps, device=device, dtype=dtype)
                active_t = torch.as_tensor(active, device=device, dtype=torch.float64)

            # -- act in the world; s' is the final observation where an episode ended ---------
            if in_flight:
                obs, reward, terminated, truncated, info = envs.step_wait()
            else:
                obs, reward, terminated, truncated, info = envs.step(action.cpu().numpy())
            done = terminated | truncated
            next_feats = features(vector.final_observation(obs, info, done, fkey))
            u_next = q.net_input(next_feats)
            with torch.no_grad():
                next_values = q.values(u_next)
                if not torch.isfinite(next_values).all():
                    bad = (~torch.isfinite(next_values)).any(-1).nonzero().flatten().tolist()
                    raise DivergenceError(f"θ became non-finite for runs {bad}")
                next_action, next_explored = policy(next_values, eps_t)
            # a' is the next action unless an episode ended (its run starts afresh below, from
            # the updated θ): then send it now, and learn while the envs step
            in_flight = pipelined and not done.any() and stop["signal"] is None
            if in_flight:
                envs.step_async(next_action.cpu().numpy())

            # -- learn: one TD-conj step per run, θ in place (a frozen run has weight 0) ------
            step = loss.step_(
                u, action, torch.as_tensor(reward, device=device, dtype=dtype),
                torch.as_tensor(terminated, device=device), torch.as_tensor(done, device=device),
                next_values, next_action, weight,
            )  # fmt: skip
            if in_study:  # a diverging α is a result of the study: its run stops, the rest go on
                gone = study.diverged_runs(q.theta, cfg.study.divergence_bound) & active
                if gone.any():
                    study.freeze_runs(q, loss, gone)
                    diverged_at[gone], completed[gone] = completed[gone] + 1, episodes
                    active = completed < episodes
                    stale = True  # the stopped runs' weight is 0 from the next step on
                    if not in_flight:  # (else its env is paused when the next run finishes)
                        vector.pause(envs, ~active)
                    log.warning("runs %s diverged (alpha0 %s): stopped", np.flatnonzero(gone)
                                .tolist(), alpha0[gone].tolist())  # fmt: skip
            total_steps += 1
            q.observe_features(feats, active_t)

            # -- measure: sums per run, read where an episode ends ----------------------------
            step_info = homing_hooks.step_info(info, done) if homing else {}
            acc.add_env(reward, active, step_info)
            acc.add_learner(torch.stack([
                weight * step.td_error.abs() * loss.applied_trace_l1(), explored,
                step.lam, step.out_of_bounds | step.degenerate]), active_t)  # fmt: skip
            if sampling := [r for r in sample_runs if active[r] and completed[r] + 1 in sample_eps]:
                if homing:
                    step_info["nrb"] = vector.final_observation(obs, info, done, "nrb").reshape(-1)
                _sample(samples, sampling, completed, acc.steps, alpha, eps, step, action,
                        explored, reward, step_info)  # fmt: skip

            # -- episode ends: log the row, start the next episode with its own ε -------------
            ended = done & active
            if ended.any():
                now = time.perf_counter()
                sigma2 = homing_hooks.sigma2(envs) if homing else [math.nan] * runs
                for r, measures in acc.rows(np.flatnonzero(ended), now).items():
                    ep = int(completed[r]) + 1
                    row = {"run": r, "episode": ep, "success": int(terminated[r]),
                           "alpha": float(alpha[r]), "alpha0": float(alpha0[r]),
                           "epsilon": float(eps[r]),
                           "sigma2": float(sigma2[r]), "total_steps": total_steps,
                           **measures}  # fmt: skip
                    logger.log_episode(row)
                    if f"{r}:{ep}" in samples:
                        logger.log_sample_episode(r, ep, samples.pop(f"{r}:{ep}"))
                    progress.update(1)
                    progress.set_postfix(
                        run=r,
                        ret=f"{row['return']:.1f}",
                        steps=row["steps"],
                        sps=f"{total_steps / max(now - t0, 1e-9):.0f}",
                    )
                completed[ended] += 1
                stale = True  # α_ep, ε_ep and the active runs change
                acc.reset(ended, now)
                q.end_episode(torch.as_tensor(ended, device=device))
                if (completed[ended] >= episodes).any():  # a run is done: its env stops
                    vector.pause(envs, completed >= episodes)  # (the evaluation's reset wakes it)
            if done.any():  # the reset observation where an episode ended
                feats = features(vector.observation(obs, fkey))
                u = q.net_input(feats)
                fresh_action, fresh_explored = act(
                    u, epsilon_of(np.minimum(completed + 1, episodes))
                )
                done_t = torch.as_tensor(done, device=device)
                action = torch.where(done_t, fresh_action, next_action)
                explored = torch.where(done_t, fresh_explored, next_explored)
            else:
                feats, u = next_feats, u_next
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
        log.error("DivergenceError: %s. %s", err, _divergence_advice(cfg, run_dir, completed))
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
               "checkpoint": str(path), "completed": completed.tolist(),
               "commit": source_commit(),
               **({"diverged_at": diverged_at.tolist()} if in_study else {})}  # fmt: skip
    if status == "interrupted":
        _write_json(run_dir / "results.json", results)
        return results
    results["evaluation"] = evaluate(cfg, q, envs, logger, device)
    if cfg.logger.plots:
        from torch_homing.trainers.plots import write_training_plots

        write_training_plots(run_dir, logger, envs if homing else None)
    logger.log_scalars("train", {"wall_time": wall, "total_steps": total_steps})
    logger.log_hparams(cfg, results)
    logger.close()
    envs.close()
    _write_json(run_dir / "results.json", results)
    return results


def _other_folder(resume: str, run_dir: Path) -> bool:
    folder = resume_folder(resume)
    return folder is not None and folder.resolve() != run_dir.resolve()


def _divergence_advice(cfg: DictConfig, run_dir: Path, completed: np.ndarray) -> str:
    """What a diverged run left behind, and what to do next."""
    path = run_dir / CHECKPOINT_NAME
    kept = (
        f"The last good checkpoint, {path}, is kept (from before episode "
        f"{int(completed.min()) + 1}); a resume would diverge the same way, and resume=auto "
        "skips this run"
        if path.is_file()
        else f"No checkpoint was written before (checkpoint_every={cfg.checkpoint_every})"
    )
    return (
        f"{kept}. Start a new run (without resume=) with a smaller alpha0 than "
        f"{cfg.alpha0:g}, e.g. alpha0={cfg.alpha0 / 10:g}, or check the rewards' scale"
    )


def _sample(samples, runs, completed, steps, alpha, eps, step, action, explored, reward, info):
    """Append this step of each sampled run to its sample episode (SAMPLE_COLUMNS)."""
    values = {k: getattr(step, k).tolist() for k in ("td_error", "lam", "lam_raw")}
    action, explored = action.tolist(), explored.tolist()
    for r in runs:
        pose = info["pose"][r] if "pose" in info else (math.nan,) * 3
        samples.setdefault(f"{r}:{completed[r] + 1}", []).append({
            "t": int(steps[r]), "alpha": float(alpha[r]), "epsilon": float(eps[r]),
            "td_error": values["td_error"][r], "lambda": values["lam"][r],
            "lambda_raw": values["lam_raw"][r], "action": action[r],
            "explored": int(explored[r]), "reward": float(reward[r]),
            "reactive": int(info["reactive"][r]) if "reactive" in info else 0,
            "nrb": float(info["nrb"][r]) if "nrb" in info else math.nan,
            "x": float(pose[0]), "y": float(pose[1]), "yaw": float(pose[2]),
        })  # fmt: skip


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
register_resolvers()


@hydra.main(config_path="pkg://torch_homing.conf", config_name="config", version_base="1.3")
def main(cfg: DictConfig) -> float | None:
    """Hydra entry point: train in Hydra's run folder, exit with a :class:`ExitCode`.

    In a ``-m`` sweep a diverged or interrupted job returns None instead, so the other jobs go
    on; each job's ``results.json`` records its status.
    """
    hydra_cfg = HydraConfig.get()
    run_dir = Path(hydra_cfg.runtime.output_dir)
    sweep = hydra_cfg.mode == RunMode.MULTIRUN
    try:
        results = train(cfg, run_dir)
    except DivergenceError as err:
        # recorded, so a report shows it and resume=auto does not rerun a deterministic failure
        _write_json(run_dir / "results.json", {"status": "diverged", "error": str(err)})
        results = {"status": "diverged"}
    except (ConfigError, CheckpointError, ValueError, RuntimeError) as err:
        log.error("%s: %s", type(err).__name__, err)
        raise SystemExit(ExitCode.BAD_INPUT) from err
    status = results.get("status")
    if status != "finished":
        if sweep:
            return None  # one diverging or stopped job of a sweep must not stop the others
        raise SystemExit(ExitCode.DIVERGED if status == "diverged" else ExitCode.INTERRUPTED)
    ev = results.get("evaluation") or {}
    print_summary(results, run_dir, cfg.env.homing)  # the numbers are in results.json
    return ev.get("train_start", {}).get("mean_steps")


if __name__ == "__main__":
    main()
