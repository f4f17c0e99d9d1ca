"""One Gymnasium env per run, as a vector env that resets finished episodes in the same step.

``AutoresetMode.SAME_STEP`` hands back the next episode's first observation at once and keeps
the last one in ``info["final_obs"]``; Sarsa needs both (s' to bootstrap a truncation, the
reset view to choose the next episode's first action).

Four kinds (``vector=``): ``sync`` steps every env in this process; ``async`` is Gymnasium's
one process per env; ``workers`` (:class:`WorkerVectorEnv`) gives each of a few processes (one
per core by default) a contiguous slice of the envs. Both process kinds can ``step_async``, so
the trainer learns while they step. ``native`` is the id's own batched vector env (its
``vector_entry_point``: ``torch_homing/MountainCar-v0``, ``torch_homing/Acrobot-v1``), one set of
tensor ops for all runs.
"""

from __future__ import annotations

import contextlib
import inspect
import math
import multiprocessing as mp
import os
import pickle
import signal
import traceback
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from gymnasium.vector import AsyncVectorEnv, AutoresetMode, SyncVectorEnv, VectorEnv
from gymnasium.vector.utils import CloudpickleWrapper, batch_space
from omegaconf import DictConfig, OmegaConf

HOMING_INFO = ("reactive", "positional_error", "vectorial_error", "pose")
CLASSIC_EXTRA = ("steps_beyond_terminated", "last_u")  # classic-control attributes besides state


class ClassicState(gym.Wrapper):
    """Gives an env without ``sim_state`` one, from its ``unwrapped.state`` (Gymnasium's
    classic-control envs), its ``np_random`` and every ``TimeLimit``'s step count, so a resumed
    run continues the interrupted episodes exactly. ``None`` where the env has no ``state``."""

    def _time_limits(self) -> list[gym.Wrapper]:
        found, env = [], self.env
        while isinstance(env, gym.Wrapper):
            if hasattr(env, "_elapsed_steps"):
                found.append(env)
            env = env.env
        return found

    @property
    def sim_state(self) -> dict[str, Any] | None:
        u = self.env.unwrapped
        if not hasattr(u, "state"):
            return None
        return {
            "state": None if u.state is None else np.array(u.state, dtype=np.float64),
            "np_random": u.np_random.bit_generator.state,
            "extra": {k: getattr(u, k) for k in CLASSIC_EXTRA if hasattr(u, k)},
            "elapsed_steps": [w._elapsed_steps for w in self._time_limits()],
        }

    @sim_state.setter
    def sim_state(self, value: dict[str, Any] | None) -> None:
        if value is None:
            raise ValueError(
                f"{self.env.spec.id if self.env.spec else self.env} keeps no restorable state "
                "(neither sim_state nor a classic-control state): its checkpoints cannot resume"
            )
        u = self.env.unwrapped
        state = value["state"]
        u.state = None if state is None else np.asarray(torch.as_tensor(state).numpy())
        u.np_random.bit_generator.state = value["np_random"]
        for k, v in value["extra"].items():
            setattr(u, k, v)
        for wrapper, steps in zip(self._time_limits(), value["elapsed_steps"], strict=True):
            wrapper._elapsed_steps = steps


class Pausable(gym.Wrapper):
    """An env that a vector env can hold still: while ``paused`` a step returns the last
    observation with reward 0, neither terminating nor truncating, and simulates and renders
    nothing. The next reset wakes it.

    Why: a vector env steps all its envs, and a job's runs reach their last episode at different
    times (a run that homes early finishes in half the steps of one that does not); without a
    pause a finished run's env would simulate and render for nothing until the slowest is done.
    """

    def __init__(self, env: gym.Env):
        super().__init__(env)
        self.paused = False
        self._last: tuple[Any, dict[str, Any]] | None = None  # (obs, info) of the last step/reset

    def reset(self, **kwargs: Any):
        self.paused = False
        self._last = self.env.reset(**kwargs)
        return self._last

    def step(self, action: Any):
        if self.paused and self._last is not None:
            return self._last[0], 0.0, False, False, self._last[1]
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._last = (obs, info)
        return obs, reward, terminated, truncated, info


def pause(envs: VectorEnv, paused: np.ndarray) -> None:
    """Hold still the envs where ``paused`` is true (:class:`Pausable`), wake the others."""
    envs.set_attr("paused", [bool(p) for p in paused])


def _check_kwargs(env_id: str, kwargs: dict[str, Any], vector_entry: bool = False) -> None:
    """Unknown constructor arguments fail here with the accepted list, not deep in gym.make."""
    spec = gym.spec(env_id)
    entry = spec.vector_entry_point if vector_entry else spec.entry_point
    if isinstance(entry, str):
        module, _, name = entry.partition(":")
        entry = getattr(__import__(module, fromlist=[name]), name)
    params = inspect.signature(entry).parameters
    if any(p.kind is p.VAR_KEYWORD for p in params.values()):
        return
    unknown = sorted(set(kwargs) - set(params))
    if unknown:
        accepted = ", ".join(p for p in params if p not in ("self", "num_envs"))
        raise ValueError(
            f"env {env_id} takes no argument(s) {', '.join(unknown)}: fix env.kwargs; "
            f"accepted are {accepted}"
        )


def make(
    env_cfg: DictConfig,
    runs: int,
    mode: str = "sync",
    workers: int = 0,
    obs_keys: tuple[str, ...] | None = None,
    info_keys: tuple[str, ...] | None = None,
    **overrides: Any,
) -> VectorEnv:
    """``runs`` copies of ``env_cfg.id`` built with ``env_cfg.kwargs`` (plus ``overrides``).

    ``mode`` is ``sync``, ``async`` or ``workers`` (``workers`` processes; 0: one per core);
    ``obs_keys`` and ``info_keys`` are the Dict-observation and info entries a ``workers`` env
    sends back (None: all; ``final_obs`` and ``final_info`` always, filtered alike).
    """
    import torch_homing.envs  # noqa: F401  (registers torch_homing/* ids)

    kwargs = {**OmegaConf.to_container(env_cfg.kwargs, resolve=True), **overrides}
    try:
        gym.spec(env_cfg.id)
    except gym.error.Error as err:  # unknown id or namespace
        raise ValueError(f"unknown env id {env_cfg.id!r}: {err}") from err
    if mode == "native":  # one batched env for all runs: its own time limit, pause, sim_state
        return _make_native(env_cfg.id, runs, kwargs)
    limit = kwargs.pop("max_episode_steps", None)
    _check_kwargs(env_cfg.id, kwargs)

    spec = gym.spec(env_cfg.id)
    creator = gym.envs.registration.load_env_creator(spec.entry_point)
    native_limit = "max_episode_steps" in inspect.signature(creator).parameters

    if native_limit and limit is not None:
        kwargs["max_episode_steps"] = limit

    def factory():
        if native_limit:  # the env counts its own steps (and keeps them in its sim_state);
            return Pausable(creator(**{**spec.kwargs, **kwargs}))  # gym.make would eat the arg
        env = gym.make(env_cfg.id, disable_env_checker=True, max_episode_steps=limit, **kwargs)
        return Pausable(env if hasattr(env.unwrapped, "sim_state") else ClassicState(env))

    if mode not in VECTOR_KINDS:
        raise ValueError(f"vector must be one of {', '.join(VECTOR_KINDS)}, got {mode!r}")
    if mode == "workers":
        return WorkerVectorEnv(
            [factory] * runs, workers or default_workers(runs), obs_keys, info_keys
        )
    cls = SyncVectorEnv if mode == "sync" else AsyncVectorEnv
    return cls([factory] * runs, autoreset_mode=AutoresetMode.SAME_STEP)


VECTOR_KINDS = ("sync", "async", "workers", "native")


def _make_native(env_id: str, runs: int, kwargs: dict[str, Any]) -> VectorEnv:
    """``gym.make_vec(env_id, runs, vectorization_mode="vector_entry_point", **kwargs)``: a
    batched env with same-step autoreset, ``sim_state`` and ``paused`` (``torch_homing.envs``)."""
    natives = ", ".join(sorted(
        k for k, s in gym.registry.items() if str(s.vector_entry_point).startswith("torch_homing.")
    ))  # fmt: skip
    if gym.spec(env_id).vector_entry_point is None:
        raise ValueError(
            f"vector=native needs an env with a batched twin, and {env_id} has none: use one "
            f"of {natives}, or vector=sync"
        )
    if kwargs.get("max_episode_steps", 0) is None:
        kwargs.pop("max_episode_steps")  # the spec's limit, as gym.make(max_episode_steps=None)
    _check_kwargs(env_id, kwargs, vector_entry=True)
    envs = gym.make_vec(env_id, num_envs=runs, vectorization_mode="vector_entry_point", **kwargs)
    if envs.metadata.get("autoreset_mode") is not AutoresetMode.SAME_STEP:
        envs.close()
        raise ValueError(
            f"{env_id}'s batched env resets in {envs.metadata.get('autoreset_mode')} mode, the "
            f"trainer needs same-step autoreset: use one of {natives}, or vector=sync"
        )
    return envs


def loop_keys(env_cfg: DictConfig) -> dict[str, tuple[str, ...]]:
    """``obs_keys`` and ``info_keys`` of :func:`make`: what the trainer and the evaluation read
    (φ's entry, the homing env's NRB and measures; no image)."""
    if env_cfg.homing:
        return {"obs_keys": (env_cfg.features_key, "nrb"), "info_keys": HOMING_INFO}
    return {"obs_keys": (env_cfg.features_key,), "info_keys": ()}


def default_workers(runs: int) -> int:
    """One worker process per core this process may use, plus one, at most one per run.

    The extra worker fills the cores while the trainer's own process receives and acts: on
    2 cores at 10 runs, 3 workers trained at 1,739 agent-steps/s against 1,581 for 2.
    """
    return max(1, min(runs, usable_cores() + 1))


def usable_cores() -> int:
    """The cores this process may run on (all of them where the OS cannot say)."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def can_step_async(envs: VectorEnv) -> bool:
    """Whether ``envs`` step in other processes (``step_async`` then ``step_wait``)."""
    return isinstance(envs, (AsyncVectorEnv, WorkerVectorEnv))


def _concat(parts: list[Any]) -> Any:
    """Batched observations of consecutive env slices, joined (dicts and tuples per entry)."""
    first = parts[0]
    if isinstance(first, dict):
        return {k: _concat([p[k] for p in parts]) for k in first}
    if isinstance(first, tuple):
        return tuple(_concat(list(p)) for p in zip(*parts, strict=True))
    return np.concatenate(parts)


def _merge_infos(parts: list[dict[str, Any]], sizes: list[int]) -> dict[str, Any]:
    """Vector-env infos of consecutive env slices as one vector env would have made them.

    A key a slice lacks gets that slice's share of Gymnasium's blank (zeros, or None in an
    object array such as ``final_obs``), and its ``_key`` mask stays False there.
    """
    out: dict[str, Any] = {}
    for key in dict.fromkeys(k for p in parts for k in p):
        values = [p.get(key) for p in parts]
        like = next(v for v in values if v is not None)
        if isinstance(like, dict):
            out[key] = _merge_infos([{} if v is None else v for v in values], sizes)
            continue
        out[key] = np.concatenate(
            [_blank(like, n) if v is None else v for v, n in zip(values, sizes, strict=True)]
        )
    return out


def _blank(like: np.ndarray, n: int) -> np.ndarray:
    if like.dtype == object:
        return np.full(n, None, dtype=object)
    return np.zeros((n, *like.shape[1:]), dtype=like.dtype)


def _flatten(value: Any, path: tuple, arrays: list, rest: dict) -> None:
    """Sort a result's leaves: plain numpy arrays (and object arrays of one numpy scalar type,
    which Gymnasium makes of numpy bools) into ``arrays``, everything else into ``rest``."""
    if isinstance(value, dict) and value:
        for key, item in value.items():
            _flatten(item, (*path, key), arrays, rest)
    elif isinstance(value, np.ndarray) and value.dtype != object:
        arrays.append((path, "a", np.ascontiguousarray(value)))
    elif (isinstance(value, np.ndarray) and value.ndim == 1 and value.size
          and isinstance(value[0], np.generic)
          and all(type(v) is type(value[0]) for v in value)):  # fmt: skip
        arrays.append((path, "o", value.astype(type(value[0]))))
    else:
        rest[path] = value


def _pack(result: tuple) -> tuple[tuple, bytes, dict]:
    """``(layout, block, rest)``: the arrays of ``result`` as one block of bytes, and the rest."""
    arrays, rest = [], {}
    for i, part in enumerate(result):
        _flatten(part, (i,), arrays, rest)
    layout = tuple((path, kind, a.dtype.str, a.shape) for path, kind, a in arrays)
    return layout, b"".join(a.data for _, _, a in arrays), rest


def _plan(layout: tuple) -> list[tuple]:
    """Each array of ``layout`` and where it lies: (path, kind, dtype, count, shape, offset)."""
    plan, offset = [], 0
    for path, kind, dtype, shape in layout:
        dtype, count = np.dtype(dtype), math.prod(shape)
        plan.append((path, kind, dtype, count, shape, offset))
        offset += count * dtype.itemsize
    return plan


def _unpack(plan: list[tuple], block: bytearray, rest: dict, parts: int) -> tuple:
    """The result :func:`_pack` packed, its arrays as (writable) views of ``block``."""
    root: dict = {}

    def put(path: tuple, value: Any) -> None:
        node = root
        for key in path[:-1]:
            node = node.setdefault(key, {})
        node[path[-1]] = value

    for path, kind, dtype, count, shape, offset in plan:
        array = np.frombuffer(block, dtype, count, offset).reshape(shape)
        if kind == "o":
            objects = np.empty(shape, dtype=object)
            objects[:] = list(array)  # numpy scalars, as the env made them
            array = objects
        put(path, array)
    for path, value in rest.items():
        put(path, value)
    return tuple(root[i] for i in range(parts))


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
        pipe.send(("ok", (envs.single_observation_space, envs.single_action_space,
                          envs.metadata, envs.spec)))  # fmt: skip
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
                info = result[-1]
                if obs_keys and "final_obs" in info:
                    finals = info["final_obs"].copy()
                    for j in np.flatnonzero(info["_final_obs"]):
                        finals[j] = _keep_keys(finals[j], obs_keys)
                    info["final_obs"] = finals
                if info_keys is not None:
                    info = _keep_info(info, info_keys)
                result = (_keep_keys(result[0], obs_keys), *result[1:-1], info)
                layout, block, rest = _pack(result)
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

    Workers are forked from a clean server process (``forkserver``, which imports the homing
    env once), never from the caller, whose GL contexts and threads must not be inherited.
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
    ) -> None:
        self.num_envs = len(env_fns)
        workers = max(1, min(int(workers), self.num_envs))
        bounds = np.linspace(0, self.num_envs, workers + 1).round().astype(int)
        self._slices = [slice(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
        self._sizes = [int(s.stop - s.start) for s in self._slices]
        if context is None:  # forkserver where the platform has it (not on Windows)
            context = "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"
        ctx = mp.get_context(context)
        if context == "forkserver":
            ctx.set_forkserver_preload(["torch_homing.envs.khepera_homing_v0"])
        self._pipes, self._procs, self._waiting = [], [], False
        self._plans: list[list[tuple]] = [[] for _ in self._slices]
        self.closed = False
        keys = tuple(obs_keys) if obs_keys else None
        for sl in self._slices:
            parent, child = ctx.Pipe()
            proc = ctx.Process(target=_worker, daemon=True,
                               args=(child, CloudpickleWrapper(env_fns[sl]), keys,
                                     None if info_keys is None else tuple(info_keys)))  # fmt: skip
            with _bare_preparation():
                proc.start()
            child.close()
            self._pipes.append(parent)
            self._procs.append(proc)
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

    def _split(self, values: Any) -> list[Any]:
        return [values[sl] for sl in self._slices]

    # ------------------------------------------------------------------------- VectorEnv
    def reset(self, *, seed: int | list[int | None] | None = None, options: dict | None = None):
        if seed is None or isinstance(seed, int):
            seed = [None if seed is None else seed + i for i in range(self.num_envs)]
        self._send("reset", [(s, options) for s in self._split(list(seed))])
        parts = self._receive(2)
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
        self._waiting = True

    def step_wait(self):
        """The results of the last :meth:`step_async`, as ``SyncVectorEnv.step`` gives them."""
        if not self._waiting:
            raise RuntimeError("step_wait called without step_async")
        self._waiting = False
        parts = self._receive(5)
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
        return tuple(v for part in self._receive() for v in part)

    def get_attr(self, name: str) -> tuple[Any, ...]:
        self._send("get_attr", [name] * len(self._pipes))
        return tuple(v for part in self._receive() for v in part)

    def set_attr(self, name: str, values: list[Any] | tuple[Any, ...] | Any) -> None:
        if not isinstance(values, (list, tuple)):
            values = [values] * self.num_envs
        if len(values) != self.num_envs:
            raise ValueError(f"set_attr needs {self.num_envs} values, got {len(values)}")
        self._send("set_attr", [(name, list(v)) for v in self._split(list(values))])
        self._receive()

    def close_extras(self, **kwargs: Any) -> None:
        if self._waiting:  # a step in flight when the trainer stopped (an error): let it land
            try:
                self._receive(5)
            except Exception:
                pass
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


def observation(obs: Any, key: str) -> Any:
    """The entry ``key`` of a dict observation (or Dict space); a plain array is itself."""
    return obs[key] if isinstance(obs, (dict, gym.spaces.Dict)) else obs


def final_observation(obs: dict | np.ndarray, info: dict, done: np.ndarray, key: str) -> np.ndarray:
    """s' of every run: the step's observation, or the episode's last one where it ended."""
    values = observation(obs, key)
    if done.any():
        values = values.copy()
        for i in np.flatnonzero(done):
            values[i] = observation(info["final_obs"][i], key)
    return values


def feature_transform(env_cfg: DictConfig, space: gym.Space, device: torch.device | str = "cpu"):
    """The ``torch_homing.transforms`` module that turns raw observations into φ(s).

    ``None`` for ``env.features.kind=none`` (the env computes φ itself, under ``features_key``).
    Bounds default to the observation space's; an unbounded dimension needs ``low``/``high``.
    """
    from torch_homing.transforms import GaussianRBF, TileCoding

    f = env_cfg.features
    if f.kind == "none":
        return None
    if f.kind not in ("tile_coding", "rbf"):
        raise ValueError(f"env.features.kind must be none, tile_coding or rbf, got {f.kind!r}")
    box = space[env_cfg.features_key] if isinstance(space, gym.spaces.Dict) else space
    if not isinstance(box, gym.spaces.Box):
        raise ValueError(f"{f.kind} features need a Box observation, got {box}")
    low = np.asarray(box.low if f.low is None else list(f.low), dtype=np.float64)
    high = np.asarray(box.high if f.high is None else list(f.high), dtype=np.float64)
    if not (np.isfinite(low).all() and np.isfinite(high).all()):
        raise ValueError(
            f"env {env_cfg.id}: observation bounds low={low.tolist()}, high={high.tolist()} are "
            "not all finite: set env.features.low and env.features.high"
        )
    if f.kind == "tile_coding":
        tiles = list(f.tiles) if len(f.tiles) > 1 else int(f.tiles[0])
        module = TileCoding(low, high, n_tilings=f.n_tilings, tiles=tiles)
    else:
        centers = list(f.centers) if len(f.centers) > 1 else int(f.centers[0])
        module = GaussianRBF(low, high, centers=centers, sigma=f.sigma)
    return module.to(device)


def step_info(info: dict, done: np.ndarray) -> dict[str, np.ndarray]:
    """This step's homing measures per run, taken from ``final_info`` where an episode ended."""
    out = {}
    final = info.get("final_info", {})
    for key in (*HOMING_INFO, "nrb"):
        if key not in info:
            continue
        values = np.asarray(info[key], dtype=float)
        if done.any() and key in final:
            values = values.copy()
            values[done] = np.asarray(final[key], dtype=float)[done]
        out[key] = values
    return out


def sigma2(envs: VectorEnv) -> list[float]:
    return [float(s["sigma2"]) for s in envs.call("feature_state")]


def _to_safe(value: Any) -> Any:
    """numpy → torch so a checkpoint loads with ``weights_only=True``."""
    if isinstance(value, np.ndarray):
        return torch.from_numpy(value.copy())
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, dict):
        return {k: _to_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return type(value)(_to_safe(v) for v in value)
    return value


def get_states(envs: VectorEnv) -> list[Any]:
    """Every sub-env's full simulation state (``sim_state``), checkpoint-safe."""
    return [_to_safe(s) for s in envs.get_attr("sim_state")]


def set_states(envs: VectorEnv, states: list[Any]) -> None:
    """Restore :func:`get_states`; a ValueError where an env has no restorable state."""
    if len(states) != envs.num_envs:
        raise ValueError(f"checkpoint holds {len(states)} env states, this run has {envs.num_envs}")
    envs.set_attr("sim_state", list(states))


def mean_feature_state(envs: VectorEnv) -> dict[str, float | int]:
    """The runs' feature state with σ̂² averaged: what the mean θ is evaluated with."""
    states = envs.call("feature_state")
    mean = dict(states[0])
    mean["sigma2"] = float(np.mean([s["sigma2"] for s in states]))
    return mean


def freeze_features(
    envs: VectorEnv, state: dict[str, float | int] | list[dict[str, float | int]]
) -> None:
    """Load ``state`` into every env, or ``state[i]`` into env i (a list: each run's own σ̂²);
    envs made with ``sigma2_freeze_after=0`` then keep it."""
    if isinstance(state, list):
        envs.set_attr("features_state", state)
    else:
        envs.call("load_feature_state", state)
