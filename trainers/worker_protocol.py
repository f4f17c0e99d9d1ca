"""The byte protocol of :class:`~torch_homing.trainers.workers.WorkerVectorEnv`: a step's
arrays travel from a worker as one block of raw bytes (:func:`_pack`, :func:`_unpack`), never
pickled, and the slices' answers are joined into one vector env's (:func:`_concat`,
:func:`_merge_infos`)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np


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
    elif (
        isinstance(value, np.ndarray)
        and value.ndim == 1
        and value.size
        and isinstance(value[0], np.generic)
        and all(type(v) is type(value[0]) for v in value)
    ):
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
