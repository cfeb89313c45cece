"""A faster worker for Gymnasium's ``AsyncVectorEnv`` on small machines: pinned to a core, spin-waiting.

(The ids' own :class:`shapeservo_gym.vector.ShapeServoVectorEnv`, which ``gym.make_vec(id, num_envs)``
builds, pins and spins the same way and also avoids Gymnasium's per-step pickling; this worker is for
code that wants Gymnasium's ``AsyncVectorEnv`` itself, e.g. with wrappers.)

Two things cost a 2-worker async env much of its speed on the project's 2-core VM (``python
scripts/benchmark.py``; the timeline in the vector section of ``docs/benchmarks.md`` has the figures):

* migration: the two workers and the main process share two cores, and a worker that moves loses its
  caches; pinning worker ``i`` to core ``i mod n_cores`` avoids it;
* sleeping: a worker blocked in ``recv`` while the main process merges the results lets its core go idle,
  and on a virtual machine the env step that follows an idle spell is slower than back-to-back steps
  (``worker_step`` against ``single_step`` in the timeline); a worker that polls its pipe for a short
  while, yielding the core (``os.sched_yield``) to any runnable process, keeps it warm.

Use it through Gymnasium's ``worker`` argument::

    import gymnasium as gym
    from shapeservo_gym.vector import pinned_async_worker

    envs = gym.make_vec("ShapeServo/ElasticCable-v1", num_envs=2, vectorization_mode="async",
                        vector_kwargs={"worker": pinned_async_worker})

``make_worker(spin_s=0.0)`` pins without spinning; ``make_worker(spin_s=...)`` sets the polling time.
The episodes are exactly those of Gymnasium's default worker: this one only sets the CPU affinity and
waits differently, then runs Gymnasium's own worker loop. A spinning worker keeps its core busy for up to
``spin_s`` after each reply, so keep ``spin_s`` small when the main process has heavy work of its own
between steps (it still gets the core: the spin yields), and prefer the default worker on a machine whose
cores are busy with other work: there the spinning costs more than it saves. Without ``os.sched_setaffinity`` (macOS,
Windows) the worker runs unpinned.
"""

from __future__ import annotations

import functools
import os
import select
import time
from collections.abc import Callable
from typing import Any

from gymnasium.vector.async_vector_env import _async_worker  # private: the minor version is pinned in pyproject

from shapeservo_gym.validation import check_real

#: The Gymnasium minor version whose private ``_async_worker`` (its signature and pipe protocol) this wraps.
GYMNASIUM_MINOR = "1.4"

__all__ = ["SPIN_S", "PipeWaiter", "make_worker", "pin_to_core", "pinned_async_worker"]

#: Default time (s) a worker polls its pipe before it blocks.
SPIN_S = 0.002


def pin_to_core(index: int) -> int | None:
    """Pin the calling process to core ``index mod (cores available to it)``; return that core (or None).

    The cores are those of the process's current affinity mask, so an outer restriction (``taskset``, a
    container's CPU set) is respected.
    """
    if not hasattr(os, "sched_setaffinity"):
        return None
    cores = sorted(os.sched_getaffinity(0))
    core = cores[index % len(cores)]
    os.sched_setaffinity(0, {core})
    return core


class PipeWaiter:
    """Waits for data on a ``multiprocessing`` connection: polls it for ``spin_s`` s (yielding), then blocks.

    The readiness check is one ``select.poll`` call on the connection's descriptor (``Connection.poll``
    builds a selector each time, ~3 us here); without ``select.poll`` (Windows) it falls back to
    ``Connection.poll``. A closed peer counts as readable, so the ``recv`` that follows raises ``EOFError``.
    """

    def __init__(self, conn: Any, spin_s: float = SPIN_S) -> None:
        self.conn, self.spin_s = conn, float(spin_s)
        self._poller = None
        if hasattr(select, "poll"):
            self._poller = select.poll()
            self._poller.register(conn.fileno(), select.POLLIN | select.POLLPRI)

    def ready(self, timeout_s: float | None = 0.0) -> bool:
        """Whether data is there, waiting up to ``timeout_s`` (None: forever) without spinning."""
        if self._poller is None:
            return bool(self.conn.poll(timeout_s))
        return bool(self._poller.poll(None if timeout_s is None else max(0.0, timeout_s) * 1e3))

    def wait(self, timeout: float | None = None) -> bool:
        """Wait for data: spin for ``spin_s``, then block; ``timeout`` (s, None: forever) bounds the whole wait."""
        ready, clock, yield_core = self.ready, time.perf_counter, _YIELD
        start = clock()
        deadline = start + (self.spin_s if timeout is None else min(self.spin_s, timeout))
        while True:
            if ready():
                return True
            if clock() >= deadline:
                break
            yield_core()
        return ready(None if timeout is None else timeout - (clock() - start))


_YIELD = getattr(os, "sched_yield", lambda: None)


def _spinning_recv(pipe: Any, spin_s: float) -> Any:
    recv, waiter = pipe.recv, PipeWaiter(pipe, spin_s)

    def spin_then_recv() -> Any:
        waiter.wait()
        return recv()

    return spin_then_recv


def pinned_async_worker(index: int, env_fn: Any, pipe: Any, *args: Any, spin_s: float = SPIN_S, **kwargs: Any) -> None:
    """An ``AsyncVectorEnv`` worker: pinned to core ``index mod n_cores``, polling the pipe for ``spin_s``.

    After each reply the worker polls its pipe for ``spin_s`` seconds (yielding the core) before it blocks;
    otherwise it is Gymnasium's worker loop unchanged.
    """
    pin_to_core(index)
    if spin_s > 0.0:
        pipe.recv = _spinning_recv(pipe, float(spin_s))
    _async_worker(index, env_fn, pipe, *args, **kwargs)


def make_worker(spin_s: float = SPIN_S) -> Callable[..., None]:
    """:func:`pinned_async_worker` with its polling time set (0: pin only); checked here, in the caller.

    Raises:
        TypeError: ``spin_s`` is not a real number.
        ValueError: ``spin_s`` is not a number of seconds in [0, 1].
    """
    return functools.partial(pinned_async_worker, spin_s=check_real(spin_s, "spin_s", low=0.0, high=1.0))
