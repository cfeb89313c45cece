"""Batched step data in shared memory: a fixed layout of named arrays, and info dicts through it.

A worker process writes its env's results into row ``i`` of arrays that live in one shared buffer and the
main process reads them, so a step's data crosses no pipe. Info dicts get a layout learned from a
template info (:class:`InfoLayout`); the batch it builds is exactly what Gymnasium's
``VectorEnv._add_info`` builds from the same per-env dicts (same keys and order, dtypes and masks).
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["InfoLayout", "carve"]

_ALIGN = 64  # bytes; every array starts on a cache line


def _aligned(offset: int) -> int:
    return -(-offset // _ALIGN) * _ALIGN


def buffer_size(specs: list[tuple[str, tuple[int, ...], np.dtype]]) -> int:
    """Bytes needed by :func:`carve` for ``specs`` (``(name, shape, dtype)`` triples)."""
    size = 0
    for _, shape, dtype in specs:
        size = _aligned(size) + int(np.prod(shape, dtype=np.int64)) * np.dtype(dtype).itemsize
    return max(size, 1)


def carve(buffer: Any, specs: list[tuple[str, tuple[int, ...], np.dtype]]) -> dict[str, np.ndarray]:
    """NumPy views, one per ``(name, shape, dtype)`` in ``specs``, laid out one after another in ``buffer``.

    Both processes call it with the same ``specs`` on the same shared buffer and get the same layout.
    """
    raw = memoryview(buffer).cast("B")
    if raw.nbytes < buffer_size(specs):
        raise ValueError(f"buffer of {raw.nbytes} bytes is smaller than the layout ({buffer_size(specs)})")
    views, offset = {}, 0
    for name, shape, dtype in specs:
        dtype = np.dtype(dtype)
        offset = _aligned(offset)
        count = int(np.prod(shape, dtype=np.int64))
        views[name] = np.frombuffer(raw, dtype=dtype, count=count, offset=offset).reshape(shape)
        offset += count * dtype.itemsize
    return views


class InfoLayout:
    """Where each entry of an env's info dict goes, for ``num_envs`` envs, learned from a template info.

    Gymnasium's rule (``VectorEnv._add_info``) decides the batch type of each key from its value: a Python
    ``bool``/``int``/``float`` or a NumPy number becomes a ``(num_envs,)`` array of that type, an
    ``ndarray`` a ``(num_envs, *shape)`` array of its dtype; both are *slots* here, rows of shared arrays.
    Anything else (``None``, a string, a NumPy bool scalar) becomes an object array: those values are
    *objects* here, sent pickled beside the slots (a few bytes for this env's ``failure``). An info
    *fits* the layout if it has the template's keys in the same order and, key by key, values of the same
    type (and shape and dtype for arrays); one that does not (another key set, a nested dict) is sent
    whole and merged with Gymnasium's rule, so every info arrives intact.
    """

    def __init__(self, template: dict[str, Any], num_envs: int) -> None:
        self.num_envs = int(num_envs)
        self.keys = tuple(template)
        self.slots: list[tuple[str, type, tuple[int, ...] | None, np.dtype]] = []
        self.objects: list[str] = []
        self.nested = False
        for key, value in template.items():
            kind = type(value)
            if kind in (int, float, bool) or issubclass(kind, np.number):
                self.slots.append((key, kind, None, np.dtype(kind)))
            elif kind is np.ndarray:
                self.slots.append((key, kind, value.shape, value.dtype))
            else:
                self.nested |= isinstance(value, dict)
                self.objects.append(key)
        self._object_set = frozenset(self.objects)
        self._slot_kinds = {key: kind for key, kind, _, _ in self.slots}
        self._true = np.ones(self.num_envs, dtype=np.bool_)
        self._plan: tuple[dict[str, np.ndarray], list[tuple[str, str, np.ndarray | None, int]]] | None = None

    def specs(self) -> list[tuple[str, tuple[int, ...], np.dtype]]:
        """The ``(name, shape, dtype)`` of every slot's batch array, for :func:`carve`."""
        return [(key, (self.num_envs, *(shape or ())), dtype) for key, _, shape, dtype in self.slots]

    def fits(self, info: dict[str, Any]) -> bool:
        """Whether ``info`` can go through the slots (see the class docstring)."""
        if self.nested or tuple(info) != self.keys:
            return False
        for key, kind, shape, dtype in self.slots:
            value = info[key]
            if type(value) is not kind:
                return False
            if shape is not None and (value.shape != shape or value.dtype != dtype):
                return False
        return not any(isinstance(info[key], dict) for key in self.objects)

    def write(self, views: dict[str, np.ndarray], index: int, info: dict[str, Any]) -> tuple[Any, ...]:
        """Write a fitting ``info`` into row ``index`` of the slot arrays; return its object values."""
        for key, _, _, _ in self.slots:
            views[key][index] = info[key]
        return tuple(info[key] for key in self.objects)

    def read(self, views: dict[str, np.ndarray], index: int, objects: tuple[Any, ...]) -> dict[str, Any]:
        """The info of env ``index`` as it was written (values of the template's types, fresh arrays)."""
        values = dict(zip(self.objects, objects, strict=True))
        out = {}
        for key in self.keys:
            if key in self._object_set:
                out[key] = values[key]
                continue
            kind = self._slot_kinds[key]
            row = views[key][index]
            out[key] = row.copy() if kind is np.ndarray else kind(row)
        return out

    def batch(self, views: dict[str, np.ndarray], objects: list[tuple[Any, ...]]) -> dict[str, Any]:
        """The vector info of all envs, every one of which fitted: ``{key: batch, "_key": mask, ...}``."""
        if self._plan is None or self._plan[0] is not views:
            plan = []
            for key in self.keys:
                j = self.objects.index(key) if key in self._object_set else -1
                plan.append((key, f"_{key}", None if j >= 0 else views[key], j))
            self._plan = (views, plan)
        out: dict[str, Any] = {}
        true, n = self._true, self.num_envs
        for key, mask_key, view, j in self._plan[1]:
            if view is None:
                array = np.empty(n, dtype=object)
                for i in range(n):
                    array[i] = objects[i][j]
            else:
                array = view.copy()
            out[key] = array
            out[mask_key] = true.copy()
        return out
