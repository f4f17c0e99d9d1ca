"""``WorkerVectorEnv``: a few processes, each stepping a contiguous slice of the envs (and
optionally the caller's own process the first slice), and the byte protocol they answer in.

Each worker runs a ``SyncVectorEnv`` with same-step autoreset over its slice, so the results are
those of one ``SyncVectorEnv`` over all the envs, with one message per worker per step. A step's
arrays travel as one block of raw bytes, never pickled (:mod:`.worker_protocol`).
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import pickle
import signal
import traceback
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from gymnasium.vector import AutoresetMode, SyncVectorEnv, VectorEnv
from gymnasium.vector.utils import CloudpickleWrapper, batch_space

from torch_homing.trainers.worker_protocol import _concat, _merge_infos, _pack, _plan, _unpack


def default_workers(runs: int) -> int:
    """One worker process per core this process may use, plus one, at most one per run.

    The extra worker fills the cores while the trainer's own process receives and acts: on
    2 cores at 10 runs, 3 workers trained at 1,739 agent-steps/s against 1,581 for 2.
    """
    return max(1, min(runs, usable_cores() + 1))


def default_split(runs: int) -> tuple[int, int]:
    """``(local, workers)``: how many envs the trainer's own process steps, and how many worker
    processes step the rest, for ``runs`` envs on this machine's cores.

    With at least one env per core, the trainer steps a core's share itself and one worker per
    other core steps the rest: no process waits for a wake-up on a core another one needs, and
    one slice's results need no message. With fewer envs than cores (runs = 1 on 2 cores) the
    envs all step in workers, so the learner's update overlaps with every env step.
    """
    cores = usable_cores()
    if runs < cores or cores < 2:
        return 0, default_workers(runs)
    return runs // cores, cores - 1


def usable_cores() -> int:
    """The cores this process may run on (all of them where the OS cannot say)."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


@contextlib.contextmanager
def _bare_preparation():
    """Start workers without this process's ``__main__`` or start method.

    A worker needs neither (its code is importable, its env factories travel by value), and
    both can break it: an unguarded script's ``__main__`` would run again in it, and inside a
    launcher's process (Hydra's joblib/loky) the start method is one a fresh interpreter lacks.
    """
    from multiprocessing import spawn

    original = spawn.get_preparation_data

    def preparation(name: str) -> dict[str, Any]:
        data = original(name)
        data.pop("init_main_from_name", None)
        data.pop("init_main_from_path", None)
        if data.get("start_method") not in mp.get_all_start_methods():
            data.pop("start_method", None)
        return data

    spawn.get_preparation_data = preparation
    try:
        yield
    finally:
        spawn.get_preparation_data = original


def _keep_keys(obs: Any, keys: tuple[str, ...] | None) -> Any:
    return {k: obs[k] for k in keys} if keys and isinstance(obs, dict) else obs


def _keep_info(info: dict[str, Any], keys: tuple[str, ...]) -> dict[str, Any]:
    """The entries ``keys`` of a vector info (with their ``_`` masks), and the final ones."""
    out = {}
    for key, value in info.items():
        name = key[1:] if key.startswith("_") else key
        if name in keys or name == "final_obs":
            out[key] = value
        elif name == "final_info":
            out[key] = _keep_info(value, keys) if key == "final_info" else value
    return out


def _keep(result: tuple, obs_keys: tuple[str, ...] | None, info_keys: tuple[str, ...] | None):
    """A step's or reset's result with only the observation and info entries asked for."""
    info = result[-1]
    if obs_keys and "final_obs" in info:
        finals = info["final_obs"].copy()
        for j in np.flatnonzero(info["_final_obs"]):
            finals[j] = _keep_keys(finals[j], obs_keys)
        info["final_obs"] = finals
    if info_keys is not None:
        info = _keep_info(info, info_keys)
    return (_keep_keys(result[0], obs_keys), *result[1:-1], info)


def _copied(value: Any) -> Any:
    """``value`` with every numpy array in its dicts and tuples copied."""
    if isinstance(value, dict):
        return {k: _copied(v) for k, v in value.items()}
    if isinstance(value, tuple):
        return tuple(_copied(v) for v in value)
    return value.copy() if isinstance(value, np.ndarray) else value


class _LocalSlice:
    """The first envs of a :class:`WorkerVectorEnv`, stepped in the caller's own process.

    A result keeps the entries a worker would send, in arrays of its own: the observation and
    the final ones are copied (the SyncVectorEnv's buffer and the envs' own arrays), so no
    later step overwrites them; the rest is new at every step.
    """

    def __init__(self, env_fns: list, obs_keys, info_keys) -> None:
        # no copy of the whole observation: only the entries kept are copied, in answer()
        self.envs = SyncVectorEnv(env_fns, autoreset_mode=AutoresetMode.SAME_STEP, copy=False)
        self.obs_keys, self.info_keys = obs_keys, info_keys

    def answer(self, result: tuple) -> tuple:
        obs, *middle, info = _keep(result, self.obs_keys, self.info_keys)
        if "final_obs" in info:  # an object array of the envs' own observations
            finals = info["final_obs"].copy()
            for j in np.flatnonzero(info["_final_obs"]):
                finals[j] = _copied(finals[j])
            info["final_obs"] = finals
        return (_copied(obs), *middle, info)


def _worker(
    pipe,
    env_fns: CloudpickleWrapper,
    obs_keys: tuple[str, ...] | None,
    info_keys: tuple[str, ...] | None,
) -> None:
    """A worker process: a SyncVectorEnv over its slice, driven by commands on ``pipe``.

    Steps and resets answer with one message of raw bytes: ``P``, a header (the layout only
    when it changed, and the non-array rest) and the block of arrays itself, never pickled.
    Other commands, and errors, answer with a pickled ``(status, value)``.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is for the trainer: it checkpoints
    torch.set_num_threads(1)  # through this process, so this process must outlive it
    envs, last_layout = None, None
    try:
        # no copies: each result is sent before the next step overwrites its buffers
        envs = SyncVectorEnv(env_fns.fn, autoreset_mode=AutoresetMode.SAME_STEP, copy=False)
        pipe.send(
            (
                "ok",
                (envs.single_observation_space, envs.single_action_space, envs.metadata, envs.spec),
            )
        )
        while True:
            message = pipe.recv_bytes()
            if message[:1] == b"S":  # a step's actions, raw: b"S", dtype (3 bytes), values
                command, arg = "step", np.frombuffer(message, message[1:4].decode(), offset=4)
            else:
                command, arg = pickle.loads(message)
            if command == "close":
                break
            if command in ("step", "reset"):
                if command == "step":
                    result = envs.step(arg)
                else:
                    result = envs.reset(seed=arg[0], options=arg[1])
                layout, block, rest = _pack(_keep(result, obs_keys, info_keys))
                header = b""  # most steps: the same layout and nothing else to pickle
                if layout != last_layout or rest:
                    header = pickle.dumps((None if layout == last_layout else layout, rest), -1)
                last_layout = layout
                # one message (header length, header, block): one wake-up of the trainer
                pipe.send_bytes(b"".join((b"P", len(header).to_bytes(8, "little"), header, block)))
                continue
            if command == "call":
                result = envs.call(arg[0], *arg[1], **arg[2])
            elif command == "get_attr":
                result = envs.get_attr(arg)
            else:  # set_attr
                result = envs.set_attr(*arg)
            pipe.send(("ok", result))
    except (EOFError, BrokenPipeError, KeyboardInterrupt):
        pass  # the trainer is gone
    except Exception as err:  # handed to the trainer, which raises it
        try:
            pipe.send(("error", (err, traceback.format_exc())))
        except Exception:
            pipe.send(("error", (RuntimeError(repr(err)), traceback.format_exc())))
    finally:
        if envs is not None:
            envs.close()
        pipe.close()


class WorkerVectorEnv(VectorEnv):
    """``len(env_fns)`` envs stepped by ``workers`` processes, each owning a contiguous slice.

    Each worker runs a ``SyncVectorEnv`` (same-step autoreset) over its slice, so the results
    (observations, ``final_obs``, infos and their masks) are those of one ``SyncVectorEnv``
    over all the envs. Fewer processes than envs keep the per-step messages few: one per
    worker. ``step_async`` returns at once, so the caller can work while the envs step.
    With ``local`` > 0 the first ``local`` envs step in the caller's process, in
    :meth:`step_wait`, while the workers step theirs (:func:`default_split`).

    Workers are forked from a clean server process (``forkserver``, which imports the modules
    ``preload`` names once, e.g. the env's own), never from the caller, whose GL contexts and
    threads must not be inherited.
    A step's arrays travel as one block of bytes (the layout only when it changes); with
    ``obs_keys`` a Dict observation keeps only those entries (the trainer needs no images), with
    ``info_keys`` the info only those (plus ``final_obs``/``final_info``, filtered alike).
    """

    def __init__(
        self,
        env_fns: list,
        workers: int,
        obs_keys: tuple[str, ...] | None = None,
        info_keys: tuple[str, ...] | None = None,
        context: str | None = None,
        preload: Sequence[str] = (),
        local: int = 0,
    ) -> None:
        self.num_envs = len(env_fns)
        if not 0 <= local < self.num_envs:
            raise ValueError(
                f"local must be in [0, {self.num_envs}) for {self.num_envs} envs "
                f"(the workers need at least one), got {local}"
            )
        self.local = int(local)
        workers = max(1, min(int(workers), self.num_envs - self.local))
        bounds = np.linspace(self.local, self.num_envs, workers + 1).round().astype(int)
        self._slices = [slice(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
        # every slice's size, the local one first (where there is one): the merge's order
        self._sizes = [int(s.stop - s.start) for s in self._slices]
        if self.local:
            self._sizes.insert(0, self.local)
        if context is None:  # forkserver where the platform has it (not on Windows)
            context = "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"
        ctx = mp.get_context(context)
        if context == "forkserver":
            ctx.set_forkserver_preload(list(preload))
        self._pipes, self._procs, self._waiting = [], [], False
        self._plans: list[list[tuple]] = [[] for _ in self._slices]
        self.closed = False
        keys = tuple(obs_keys) if obs_keys else None
        for sl in self._slices:
            parent, child = ctx.Pipe()
            proc = ctx.Process(
                target=_worker,
                daemon=True,
                args=(
                    child,
                    CloudpickleWrapper(env_fns[sl]),
                    keys,
                    None if info_keys is None else tuple(info_keys),
                ),
            )
            with _bare_preparation():
                proc.start()
            child.close()
            self._pipes.append(parent)
            self._procs.append(proc)
        # after the workers started: their server process must not inherit a GL context
        self._local = (
            _LocalSlice(env_fns[: self.local], keys, info_keys and tuple(info_keys))
            if self.local
            else None
        )
        first, *_ = self._receive()
        obs_space, act_space, self.metadata, self.spec = first
        if keys and isinstance(obs_space, gym.spaces.Dict):
            obs_space = gym.spaces.Dict({k: obs_space[k] for k in keys})
        self.metadata = {**self.metadata, "autoreset_mode": AutoresetMode.SAME_STEP}
        self.autoreset_mode = AutoresetMode.SAME_STEP
        self.single_observation_space, self.single_action_space = obs_space, act_space
        self.observation_space = batch_space(obs_space, self.num_envs)
        self.action_space = batch_space(act_space, self.num_envs)
        self.render_mode = None

    # ------------------------------------------------------------------------- messaging
    def _send(self, command: str, args: list[Any]) -> None:
        for pipe, arg in zip(self._pipes, args, strict=True):
            pipe.send_bytes(pickle.dumps((command, arg), -1))

    def _receive(self, parts: int = 0) -> list[Any]:
        """Every worker's answer; a packed result (``parts`` long) is rebuilt from its block."""
        replies = []
        for i, pipe in enumerate(self._pipes):
            message = pipe.recv_bytes()
            if message[:1] != b"P":  # a pickled (status, value): not a step or reset
                replies.append(pickle.loads(message))
                continue
            size = int.from_bytes(message[1:9], "little")
            layout, rest = pickle.loads(message[9 : 9 + size]) if size else (None, {})
            if layout is not None:
                self._plans[i] = _plan(layout)
            block = bytearray(message[9 + size :])  # a copy the caller may write to
            replies.append(("ok", _unpack(self._plans[i], block, rest, parts)))
        for i, (status, value) in enumerate(replies):
            if status == "error":
                err, trace = value
                raise err from RuntimeError(f"in vector-env worker {i}:\n{trace}")
        return [value for _, value in replies]

    def _drain(self, parts: int = 0) -> None:
        """Receive and drop every worker's answer (after an error in the local slice)."""
        try:
            self._receive(parts)
        except Exception:
            pass

    def _split(self, values: Any) -> list[Any]:
        """The workers' shares of ``values``, one per env (the local share is ``[:local]``)."""
        return [values[sl] for sl in self._slices]

    def _with_local(self, local: Any, parts: list[Any]) -> list[Any]:
        return parts if self._local is None else [local, *parts]

    # ------------------------------------------------------------------------- VectorEnv
    def reset(self, *, seed: int | list[int | None] | None = None, options: dict | None = None):
        if seed is None or isinstance(seed, int):
            seed = [None if seed is None else seed + i for i in range(self.num_envs)]
        self._send("reset", [(s, options) for s in self._split(list(seed))])
        if self._local is not None:
            try:
                local = self._local.answer(
                    self._local.envs.reset(seed=list(seed[: self.local]), options=options)
                )
            except BaseException:
                self._drain(2)
                raise
        parts = self._with_local(local if self._local is not None else None, self._receive(2))
        if len(parts) == 1:
            return parts[0]
        return _concat([p[0] for p in parts]), _merge_infos([p[1] for p in parts], self._sizes)

    def step_async(self, actions: np.ndarray) -> None:
        """Send ``actions``; the workers step while the caller goes on (then :meth:`step_wait`)."""
        if self._waiting:
            raise RuntimeError("step_async called twice without step_wait")
        actions = np.asarray(actions)
        if actions.ndim == 1 and actions.dtype.kind in "iub" and len(actions.dtype.str) == 3:
            for pipe, part in zip(self._pipes, self._split(actions), strict=True):
                pipe.send_bytes(b"S" + actions.dtype.str.encode() + part.tobytes())
        else:
            self._send("step", self._split(actions))
        # the local envs step in step_wait: the caller's own work comes first
        self._local_actions = actions[: self.local].copy() if self.local else None
        self._waiting = True

    def step_wait(self):
        """The results of the last :meth:`step_async`, as ``SyncVectorEnv.step`` gives them."""
        if not self._waiting:
            raise RuntimeError("step_wait called without step_async")
        self._waiting = False
        local = None
        if self._local is not None:  # while the workers step theirs
            try:
                local = self._local.answer(self._local.envs.step(self._local_actions))
            except BaseException:
                self._drain(5)  # the workers' answers, so the pipes stay in step
                raise
        parts = self._with_local(local, self._receive(5))
        if len(parts) == 1:
            return parts[0]
        obs = _concat([p[0] for p in parts])
        reward, terminated, truncated = (np.concatenate([p[i] for p in parts]) for i in (1, 2, 3))
        return obs, reward, terminated, truncated, _merge_infos([p[4] for p in parts], self._sizes)

    def step(self, actions: np.ndarray):
        self.step_async(actions)
        return self.step_wait()

    def call(self, name: str, *args: Any, **kwargs: Any) -> tuple[Any, ...]:
        self._send("call", [(name, args, kwargs)] * len(self._pipes))
        local = self._local.envs.call(name, *args, **kwargs) if self._local is not None else ()
        return (*local, *(v for part in self._receive() for v in part))

    def get_attr(self, name: str) -> tuple[Any, ...]:
        self._send("get_attr", [name] * len(self._pipes))
        local = self._local.envs.get_attr(name) if self._local is not None else ()
        return (*local, *(v for part in self._receive() for v in part))

    def set_attr(self, name: str, values: list[Any] | tuple[Any, ...] | Any) -> None:
        if not isinstance(values, (list, tuple)):
            values = [values] * self.num_envs
        if len(values) != self.num_envs:
            raise ValueError(f"set_attr needs {self.num_envs} values, got {len(values)}")
        self._send("set_attr", [(name, list(v)) for v in self._split(list(values))])
        if self._local is not None:
            self._local.envs.set_attr(name, list(values[: self.local]))
        self._receive()

    def close_extras(self, **kwargs: Any) -> None:
        if self._waiting:  # a step in flight when the trainer stopped (an error): let it land
            self._drain(5)
            self._waiting = False
        for pipe in self._pipes:
            try:
                pipe.send(("close", None))
            except (BrokenPipeError, OSError):
                pass
        for proc in self._procs:
            proc.join(timeout=10)
            if proc.is_alive():
                proc.terminate()
        for pipe in self._pipes:
            pipe.close()
        if self._local is not None:
            self._local.envs.close()
