"""One job runner for the project's studies: map a function over jobs, locally or on Ray, with a progress bar.

:func:`map_jobs` calls ``fn(job)`` for every job and returns the results in job order, whatever the order in which
they finished. Two backends run the same function on the same jobs, so they return the same results:

- ``"local"`` (the default): a :class:`~concurrent.futures.ProcessPoolExecutor` of ``workers`` processes on this
  machine (each job runs on a pickled copy of its arguments, as on Ray).
- ``"ray"``: one Ray task per job, one CPU each. ``address=None`` starts a local Ray on this machine with
  ``workers`` CPUs (``ray.init(num_cpus=workers)``) and stops it at the end; an address (``"auto"``,
  ``"host:6379"`` or ``"ray://host:10001"``) connects to a running cluster, whose nodes must have the project
  installed (``pip install "shapeservo-gym[ray]"``). A Ray session already started by the caller is used as it is
  and left running. Needs the ``ray`` extra; Ray is imported only when this backend is asked for.

``fn`` must be picklable (a module-level function) and so must the jobs and the results; a job that raises makes
:func:`map_jobs` raise the same exception type.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any, TypeVar

from shapeservo_gym.validation import check_bool, check_choice, check_int

#: The backends of :func:`map_jobs` (and of the ``--backend`` option).
BACKENDS: tuple[str, ...] = ("local", "ray")

#: The pip extra that installs Ray (``ray[tune]``).
RAY_EXTRA = "ray"

J = TypeVar("J")
R = TypeVar("R")


def import_ray() -> Any:
    """``import ray``, or a SystemExit that names the extra to install.

    Raises:
        SystemExit: Ray is not installed.
    """
    try:
        import ray
    except ModuleNotFoundError as exc:
        if (exc.name or "").partition(".")[0] != "ray":
            raise
        raise SystemExit(
            f"the Ray backend needs Ray; install the {RAY_EXTRA!r} extra: pip install -e \".[{RAY_EXTRA}]\" "
            f"(from a checkout) or pip install \"shapeservo-gym[{RAY_EXTRA}]\""
        ) from None
    return ray


def check_backend(backend: str, address: str | None) -> None:
    """``backend`` is one of :data:`BACKENDS`; ``address`` is None or a non-empty str, and only with ``"ray"``.

    Raises:
        TypeError: ``backend`` or ``address`` is not a str (``address``: nor None).
        ValueError: ``backend`` is unknown, ``address`` is empty, or an address is given to the local backend.
    """
    check_choice(backend, "backend", BACKENDS)
    if address is None:
        return
    if not isinstance(address, str):
        raise TypeError(f"address must be a str or None, got {type(address).__name__} {address!r}")
    if not address:
        raise ValueError("address must be a Ray address (auto, host:6379 or ray://host:10001), got ''")
    if backend != "ray":
        raise ValueError(f"address is for the Ray backend only (backend='ray'), got backend={backend!r}")


def ray_session(workers: int | None, address: str | None) -> tuple[Any, bool]:
    """Ray, initialised: ``(ray, started)``; ``started`` is False when the caller had already started a session.

    ``address=None``: a local Ray with ``workers`` CPUs (None: all cores); else the cluster at ``address``.
    """
    ray = import_ray()
    if ray.is_initialized():
        return ray, False
    if address is None:
        ray.init(num_cpus=workers or os.cpu_count() or 1, include_dashboard=False, logging_level="warning")
    else:
        ray.init(address=address, logging_level="warning")
    return ray, True


def _progress(total: int, desc: str, progress: bool) -> Any:
    if not progress:
        return None
    from tqdm import tqdm  # the `eval` extra; a run without a bar (datasets, tune) does not need it

    return tqdm(total=total, desc=desc)


def _run_local(fn: Callable[[J], R], jobs: Sequence[J], workers: int, bar: Any) -> list[R]:
    with ProcessPoolExecutor(max_workers=workers) as pool:
        results = []
        for result in pool.map(fn, jobs, chunksize=1):
            results.append(result)
            if bar is not None:
                bar.update(1)
        return results


def _run_ray(fn: Callable[[J], R], jobs: Sequence[J], workers: int, address: str | None, bar: Any) -> list[R]:
    ray, started = ray_session(workers, address)
    try:
        task = ray.remote(num_cpus=1, max_retries=0)(fn)
        refs = [task.remote(job) for job in jobs]
        index = {ref: i for i, ref in enumerate(refs)}
        results: list[Any] = [None] * len(refs)
        pending = list(refs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                try:
                    results[index[ref]] = ray.get(ref)
                except ray.exceptions.RayTaskError as exc:
                    for other in pending:
                        ray.cancel(other)
                    raise exc.as_instanceof_cause() from None
                if bar is not None:
                    bar.update(1)
        return results
    finally:
        if started:
            ray.shutdown()


def map_jobs(
    fn: Callable[[J], R],
    jobs: Sequence[J],
    *,
    workers: int | None = None,
    backend: str = "local",
    address: str | None = None,
    progress: bool = True,
    desc: str = "jobs",
) -> list[R]:
    """``[fn(job) for job in jobs]``, run by ``backend`` with a progress bar; the results in job order.

    Args:
        fn: a picklable function of one job.
        jobs: the jobs (picklable).
        workers: processes of the local backend, CPUs of a local Ray (None or 0: one per core); ignored when
            ``address`` names a cluster (it has its own CPUs).
        backend: ``"local"`` or ``"ray"`` (:data:`BACKENDS`).
        address: the Ray cluster to connect to (None: start a local Ray); Ray backend only.
        progress: show a tqdm progress bar (needs the ``eval`` extra).
        desc: the bar's label.

    Raises:
        TypeError, ValueError: an argument is invalid (checked before any job runs).
        SystemExit: ``backend="ray"`` and Ray is not installed (the message names the ``ray`` extra).
    """
    check_backend(backend, address)
    if workers is not None:
        workers = check_int(workers, "workers", low=0)
    progress = check_bool(progress, "progress")
    jobs = list(jobs)
    workers = workers or os.cpu_count() or 1
    if backend == "ray":
        import_ray()  # a missing extra is reported before a bar is drawn
    bar = _progress(len(jobs), desc, progress)
    try:
        if backend == "local":
            return _run_local(fn, jobs, workers, bar)
        return _run_ray(fn, jobs, workers, address, bar)
    finally:
        if bar is not None:
            bar.close()


__all__ = ["BACKENDS", "RAY_EXTRA", "check_backend", "import_ray", "map_jobs", "ray_session"]
