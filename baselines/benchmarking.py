"""Speed of the suite (SPEC section 11): env steps/s, reset cost, vector scaling, predict cost.

Every figure is the median over ``repeats`` timed runs after a warm-up, with the spread given as the
min-max range of the repeats. Actions come from a seeded generator; episodes that end are reset (the
reset time is then excluded from the step rate). Our envs are made with :data:`FRESH_DRAWS` wherever a
measurement resets to a seed it has used before: every reset there draws its task (no task cache), and
:func:`restored_reset_time` measures the cached reset apart.
"""

from __future__ import annotations

import math
import os
import statistics
import time
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

import shapeservo_gym
from baselines.markdown import machine_description, md_table  # machine_description: also imported from here

#: Env kwargs that turn the task cache off (:mod:`shapeservo_gym.envs.task_cache`): a reset then always draws.
FRESH_DRAWS: dict[str, Any] = {"task_cache": 0}


def _stats(values: list[float]) -> dict[str, Any]:
    values = [float(v) for v in values]
    return {
        "median": statistics.median(values),
        "min": min(values),
        "max": max(values),
        "n": len(values),
        "values": values,
    }


def benchmark_actions(steps: int, num_envs: int = 1) -> np.ndarray:
    """The benchmark's actions, ``(steps, num_envs, 6)`` float32: seeded uniform in ``[-0.5, 0.5]``.

    One definition for every rate, so the vector envs and :func:`serial_rate` step the same episodes.
    """
    rng = np.random.default_rng(0)
    return (rng.uniform(-1, 1, size=(steps, num_envs, 6)) * 0.5).astype(np.float32)


def step_rate(
    env_id: str, steps: int = 1000, repeats: int = 5, include_resets: bool = False, **env_kwargs: Any
) -> dict[str, float]:
    """Single-process env steps per second (resets excluded unless ``include_resets``)."""
    env = gym.make(env_id, **{**FRESH_DRAWS, **env_kwargs})
    env.reset(seed=0)
    actions = benchmark_actions(steps)[:, 0]
    rates = []
    for rep in range(repeats + 1):
        elapsed = 0.0
        for a in actions:
            t0 = time.perf_counter()
            _, _, terminated, truncated, _ = env.step(a)
            if terminated or truncated:
                if include_resets:
                    env.reset(seed=rep)
                    elapsed += time.perf_counter() - t0
                    continue
                elapsed += time.perf_counter() - t0
                env.reset(seed=rep)
                continue
            elapsed += time.perf_counter() - t0
        if rep:  # the first pass is the warm-up
            rates.append(steps / elapsed)
    env.close()
    return _stats(rates)


def reset_time(env_id: str, resets: int = 10, repeats: int = 5) -> dict[str, float]:
    """Mean time of ``reset(seed=...)`` (fresh scene + start + goal sampling; no task cache), in ms."""
    env = gym.make(env_id, **FRESH_DRAWS)
    env.reset(seed=0)
    times = []
    for rep in range(repeats):
        t0 = time.perf_counter()
        for k in range(resets):
            env.reset(seed=1000 * rep + k)
        times.append((time.perf_counter() - t0) / resets * 1e3)
    env.close()
    return _stats(times)


def restored_reset_time(env_id: str, resets: int = 10, repeats: int = 5) -> dict[str, float]:
    """Mean time of a *repeated* ``reset(seed=...)``, restored by the env's task cache, in ms.

    The seeds ``1000 .. 1000 + resets - 1`` are drawn once (untimed); each timed pass resets to them again, as
    an evaluation of several policies on the same seeds does (the main job: one draw per task).
    """
    env = gym.make(env_id)
    seeds = [1000 + k for k in range(resets)]
    for seed in seeds:
        env.reset(seed=seed)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for seed in seeds:
            env.reset(seed=seed)
        times.append((time.perf_counter() - t0) / resets * 1e3)
    if env.unwrapped.task_cache.hits != repeats * resets:
        raise RuntimeError("the task cache missed a repeated reset")
    env.close()
    return _stats(times)


def reset_anatomy(env_id: str, resets: int = 10) -> dict[str, float]:
    """What one reset is made of: control periods of physics (start drive, goal drives, settles) and their share.

    Counts every ``Scene.step`` during ``resets`` seeded resets (scene copies of the goal sampler included)
    and times them, so ``physics_ms / reset_ms`` is the part of a reset that is physics stepping; the rest
    is building scenes, copying them, observing candidates and their noise floors. ``physics_steps`` is
    the floor of a reset at this task distribution (starts and goals recorded at rest, SPEC section 7).
    Per reset, also: ``settle_steps`` (the periods of :func:`shapeservo_gym.tasks.settle`, at rest after a
    drive), ``candidates`` (drives, :func:`shapeservo_gym.tasks.drive_to`) and ``kept_steps``, the periods of
    the two candidates a reset keeps (the start and the goal, drive and settle): the physics a reset needs
    even when no candidate is rejected.
    """
    from shapeservo_gym import tasks as tasks_module
    from shapeservo_gym.envs import task as task_module
    from shapeservo_gym.sim import scene as scene_module

    env = gym.make(env_id, **FRESH_DRAWS)
    env.reset(seed=0)
    step, settle, drive, sample = (
        scene_module.Scene.step, tasks_module.settle, tasks_module.drive_to, task_module.sample_goal
    )  # fmt: skip
    count, spent, settled, drives, kept = [0], [0.0], [0], [0], [0]
    periods: dict[int, int] = {}  # id(candidate scene) -> its periods (drive and settle)

    def counted_step(self: Any, velocity: Any) -> None:
        t0 = time.perf_counter()
        step(self, velocity)
        spent[0] += time.perf_counter() - t0
        count[0] += 1

    def counted_settle(scene: Any, config: Any) -> int:
        k = settle(scene, config)
        settled[0] += k
        return k

    def counted_drive(scene: Any, *args: Any) -> bool:
        before = count[0]
        ok = drive(scene, *args)
        drives[0] += 1
        periods[id(scene)] = count[0] - before
        return ok

    def counted_sample(*args: Any, **kwargs: Any) -> Any:
        goal, candidate = sample(*args, **kwargs)
        kept[0] += periods.get(id(candidate), 0)
        return goal, candidate

    patches = [
        (scene_module.Scene, "step", counted_step), (tasks_module, "settle", counted_settle),
        (tasks_module, "drive_to", counted_drive), (task_module, "drive_to", counted_drive),
        (task_module, "sample_goal", counted_sample),
    ]  # fmt: skip
    originals = [(owner, name, getattr(owner, name)) for owner, name, _ in patches]
    for owner, name, fn in patches:
        setattr(owner, name, fn)
    try:
        t0 = time.perf_counter()
        for k in range(resets):
            env.reset(seed=7000 + k)
            periods.clear()
        total = time.perf_counter() - t0
    finally:
        for owner, name, fn in originals:
            setattr(owner, name, fn)
    env.close()
    return {
        "reset_ms": total / resets * 1e3,
        "physics_steps": count[0] / resets,
        "physics_ms": spent[0] / resets * 1e3,
        "physics_share": spent[0] / total,
        "settle_steps": settled[0] / resets,
        "candidates": drives[0] / resets,
        "kept_steps": kept[0] / resets,
        "control_dt": float(env.unwrapped.control_dt),
    }


#: Worker variants of the async vector env: Gymnasium's, pinned, pinned and spin-waiting.
WORKERS = ("default", "pinned", "pinned+spin")


def async_worker(variant: str) -> Callable[..., None] | None:
    """The ``AsyncVectorEnv`` worker of a :data:`WORKERS` variant (None: Gymnasium's own)."""
    from shapeservo_gym.vector import SPIN_S, make_worker

    if variant not in WORKERS:
        raise ValueError(f"unknown worker variant {variant!r}; known: {', '.join(WORKERS)}")
    return None if variant == "default" else make_worker(SPIN_S if variant == "pinned+spin" else 0.0)


#: Rows of the vector table: (name, vectorization mode, async worker variant, vector env kwargs).
VECTOR_ROWS: tuple[tuple[str, str, str, dict[str, Any]], ...] = (
    ("sync", "sync", "default", {}),
    ("async", "async", "default", {}),
    ("async, pinned", "async", "pinned", {}),
    ("async, pinned+spin", "async", "pinned+spin", {}),
    ("ShapeServoVectorEnv", "vector_entry_point", "default", {}),
    ("ShapeServoVectorEnv, every env in a worker", "vector_entry_point", "default", {"main_process_env": False}),
)


def vector_rate(
    env_id: str,
    mode: str,
    num_envs: int = 2,
    steps: int = 500,
    repeats: int = 3,
    worker: str = "default",
    **vector_env_kwargs: Any,
) -> dict[str, float]:
    """Total env steps per second of ``gym.make_vec`` with autoreset, resets included.

    ``mode``: ``"sync"``, ``"async"`` (Gymnasium's) or ``"vector_entry_point"`` (the ids' own
    :class:`shapeservo_gym.vector.ShapeServoVectorEnv`, given ``vector_env_kwargs``). ``worker`` (async
    only) is one of :data:`WORKERS` (see :mod:`shapeservo_gym.vector.workers`).
    """
    kwargs: dict[str, Any] = {}
    fn = async_worker(worker)
    if fn is not None:
        if mode != "async":
            raise ValueError("a worker variant needs mode='async'")
        kwargs["vector_kwargs"] = {"worker": fn}
    if vector_env_kwargs:
        if mode != "vector_entry_point":
            raise ValueError("vector env kwargs need mode='vector_entry_point'")
        kwargs.update(vector_env_kwargs)
    vec = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode=mode, **kwargs)
    vec.reset(seed=0)
    actions = benchmark_actions(steps, num_envs)
    rates = []
    for rep in range(repeats + 1):
        t0 = time.perf_counter()
        for a in actions:
            vec.step(a)
        if rep:
            rates.append(steps * num_envs / (time.perf_counter() - t0))
    vec.close()
    return _stats(rates)


def serial_rate(env_id: str, num_envs: int = 2, steps: int = 500, repeats: int = 3) -> dict[str, float]:
    """The work of :func:`vector_rate` done in one process: total env steps per second.

    The same ``num_envs`` envs (seeds ``0 .. num_envs - 1``), the same actions, stepped one after the
    other with next-step autoreset: exactly the episodes a vector env runs in :func:`vector_rate`, so the
    ratio of the two is the vector env's speed-up on identical work. Also returns ``lockstep_bound``
    (median over the repeats): ``sum of all env-step times / sum over vector steps of the slowest env's
    step``, the speed-up of a vector env that steps the envs at once with no overhead and no core slower
    than this one, but waits for the slowest env at every step (as every Gymnasium vector env does).
    """
    envs = [gym.make(env_id) for _ in range(num_envs)]
    for i, env in enumerate(envs):
        env.reset(seed=i)
    actions = benchmark_actions(steps, num_envs)
    done = [False] * num_envs
    rates, bounds = [], []
    clock = time.perf_counter
    for rep in range(repeats + 1):
        times = np.empty((steps, num_envs))
        t0 = clock()
        for k, a in enumerate(actions):
            for i, env in enumerate(envs):
                s0 = clock()
                if done[i]:
                    env.reset()
                    done[i] = False
                else:
                    _, _, terminated, truncated, _ = env.step(a[i])
                    done[i] = terminated or truncated
                times[k, i] = clock() - s0
        if rep:
            rates.append(steps * num_envs / (clock() - t0))
            bounds.append(float(times.sum() / times.max(axis=1).sum()))
    for env in envs:
        env.close()
    return {**_stats(rates), "lockstep_bound": statistics.median(bounds)}


def predict_time(
    factory: Callable[[gym.Env], Any],
    env_id: str = "ShapeServo/ElasticCable-v1",
    steps: int = 300,
    repeats: int = 5,
) -> dict[str, float]:
    """Median ``predict`` time (ms) of a policy on recorded observations of a real episode."""
    env = gym.make(env_id)
    policy = factory(env)
    obs, _ = env.reset(seed=0)
    observations = []
    rng = np.random.default_rng(0)
    for _ in range(steps):
        observations.append(obs)
        obs, *_ = env.step((rng.uniform(-1, 1, 6) * 0.3).astype(np.float32))
    env.close()
    per_call = []
    for rep in range(repeats + 1):
        if hasattr(policy, "reset"):
            policy.reset()
        t0 = time.perf_counter()
        for o in observations:
            policy.predict(o, deterministic=True)
        if rep:
            per_call.append((time.perf_counter() - t0) / steps * 1e3)
    return _stats(per_call)


def _single_rate_job(args: tuple[str, int, int]) -> float:
    env_id, steps, core = args
    from shapeservo_gym.vector import pin_to_core

    pin_to_core(core)
    return step_rate(env_id, steps, repeats=3, include_resets=True)["median"]


def concurrent_rate(env_id: str, steps: int = 1000, processes: int = 2) -> dict[str, float]:
    """Total steps/s of ``processes`` independent single-env processes running at once (one per core).

    No communication at all: the most any vector env with that many workers could reach on this machine.
    Returns the total and each process's rate.
    """
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(max_workers=processes) as pool:
        rates = list(pool.map(_single_rate_job, [(env_id, steps, k) for k in range(processes)]))
    return {"total": float(sum(rates)), "per_process": [float(r) for r in rates]}


# ---------------------------------------------------------------------------------------------- vector timeline
_EVENTS: list[tuple[str, float]] = []


class _StepClock(gym.Wrapper):
    """Records when each ``step`` starts and ends (worker side of :func:`vector_timeline`)."""

    def step(self, action: Any) -> Any:
        _EVENTS.append(("step0", time.perf_counter()))
        out = self.env.step(action)
        _EVENTS.append(("step1", time.perf_counter()))
        return out

    def timeline_events(self) -> list[tuple[str, float]]:
        return list(_EVENTS)

    def clear_timeline(self) -> None:
        _EVENTS.clear()


def _timed_worker(index: int, env_fn: Callable, pipe: Any, *args: Any, variant: str = "default", **kwargs: Any) -> None:
    """The worker of ``variant`` with its pipe's ``recv``/``send`` timestamped."""
    from gymnasium.vector.async_vector_env import _async_worker

    recv, send = pipe.recv, pipe.send

    def timed_recv() -> Any:
        message = recv()
        _EVENTS.append(("recv1", time.perf_counter()))
        return message

    def timed_send(message: Any) -> None:
        _EVENTS.append(("send0", time.perf_counter()))  # before: the main process may read it first
        send(message)

    pipe.recv, pipe.send = timed_recv, timed_send
    (async_worker(variant) or _async_worker)(index, env_fn, pipe, *args, **kwargs)


def vector_timeline(env_id: str, steps: int = 600, worker: str = "default") -> dict[str, float]:
    """Where the time of one ``step`` of a 2-worker async vector env goes (median us per vector step).

    ``main_send``: ``step_async`` (pickle and write both actions); ``to_worker``: from its start until a
    worker has read its action; ``worker_step``: ``env.step`` inside the worker; ``worker_reply``: from the end
    of ``env.step`` until the worker starts its reply (autoreset bookkeeping, shared-memory observation);
    ``main_collect``: from the later reply's start until ``step_wait`` returns (pickle, pipe, unpickle,
    merge the infos, copy the observations); ``vector_step``: the whole vector step. ``single_step``:
    ``env.step`` of the same env alone in this process, for comparison.
    """
    import functools

    num_envs = 2
    async_worker(worker)  # check the name here, not in the workers
    vec = gym.vector.AsyncVectorEnv(
        [lambda: _StepClock(gym.make(env_id)) for _ in range(num_envs)],
        worker=functools.partial(_timed_worker, variant=worker),
    )
    vec.reset(seed=0)
    actions = benchmark_actions(steps + 50, num_envs)
    for a in actions[:50]:
        vec.step(a)
    vec.call("clear_timeline")
    marks = np.empty((steps, 3))
    for k, a in enumerate(actions[50:]):
        marks[k, 0] = time.perf_counter()
        vec.step_async(a)
        marks[k, 1] = time.perf_counter()
        vec.step_wait()
        marks[k, 2] = time.perf_counter()
    logs = vec.call("timeline_events")
    vec.close()

    wake, work, reply, last_reply = [], [], [], np.full(steps, -np.inf)
    for log in logs:
        ev: dict[str, list[float]] = {}
        for name, t in log:
            ev.setdefault(name, []).append(t)
        recv1, step0, step1, send0 = (np.array(ev.get(k, [])) for k in ("recv1", "step0", "step1", "send0"))
        # per vector step k: the first recv after step_async began (a worker may have its action before the
        # main process has finished writing the other one), and the first reply after that
        r = recv1[np.minimum(np.searchsorted(recv1, marks[:, 0]), len(recv1) - 1)]
        s1 = send0[np.minimum(np.searchsorted(send0, r), len(send0) - 1)]
        wake.append(r - marks[:, 0])
        st0 = step0[np.minimum(np.searchsorted(step0, r), len(step0) - 1)]
        st1 = step1[np.minimum(np.searchsorted(step1, st0), len(step1) - 1)]
        ok = (st0 < s1) & (st1 <= s1)  # a step (not an autoreset) between this recv and its reply
        work.append((st1 - st0)[ok])
        reply.append((s1 - st1)[ok])
        last_reply = np.maximum(last_reply, s1)
    single = step_rate(env_id, steps=steps, repeats=3)["median"]
    us = 1e6
    return {
        "main_send": float(np.median(marks[:, 1] - marks[:, 0]) * us),
        "to_worker": float(np.median(np.concatenate(wake)) * us),
        "worker_step": float(np.median(np.concatenate(work)) * us),
        "worker_reply": float(np.median(np.concatenate(reply)) * us),
        "main_collect": float(np.median(marks[:, 2] - last_reply) * us),
        "vector_step": float(np.median(marks[:, 2] - marks[:, 0]) * us),
        "single_step": us / single,
    }


def lockstep_profile(env_id: str, steps: int = 600) -> dict[str, float]:
    """Where the time of one step of a 2-env ``ShapeServoVectorEnv`` goes (median us per vector step).

    Env 0 steps in this process, env 1 in a worker (forked: its env runner is timestamped).
    ``before``: from ``step`` until env 0 starts (checking the actions, waking the worker); ``to_worker``:
    until the worker starts; ``env0_step`` / ``worker_step``: each env's step (``env.step``, or the
    autoreset, plus writing its results to shared memory); ``slower_step``: the longer of the two;
    ``after``: from the later one's end until ``step`` returns (the reply, the batch of infos and the
    copies); ``vector_step``: the whole step. ``single_step``: ``env.step`` alone in this process, with
    the same actions, right after: the step the two envs take in the vector env, had running both at once
    and in lockstep cost nothing.
    """
    import functools
    import multiprocessing

    from shapeservo_gym.vector import shape_servo_vector_env as sve

    stamps = np.frombuffer(multiprocessing.get_context("fork").RawArray("d", 4))
    untimed = sve._EnvRunner.step

    def timed(runner: Any) -> bytes:
        t0 = time.perf_counter()
        reply = untimed(runner)
        stamps[2 * runner.index : 2 * runner.index + 2] = (t0, time.perf_counter())
        return reply

    sve._EnvRunner.step = timed  # the forked worker keeps it
    try:
        vec = sve.ShapeServoVectorEnv(2, object_name=env_id, context="fork")
    finally:
        sve._EnvRunner.step = untimed
    vec._local.step = functools.partial(timed, vec._local)
    vec.reset(seed=0)
    actions = benchmark_actions(steps + 50, 2)
    rows = np.empty((steps, 6))
    for k, a in enumerate(actions):
        t0 = time.perf_counter()
        vec.step(a)
        if k >= 50:
            rows[k - 50] = (t0, time.perf_counter(), *stamps)
    vec.close()
    start, end, e0, e1, w0, w1 = rows.T
    single = step_rate(env_id, steps=steps, repeats=3)["median"]
    us, med = 1e6, np.median
    return {
        "before": float(med(e0 - start) * us),
        "to_worker": float(med(w0 - start) * us),
        "env0_step": float(med(e1 - e0) * us),
        "worker_step": float(med(w1 - w0) * us),
        "slower_step": float(med(np.maximum(e1 - e0, w1 - w0)) * us),
        "after": float(med(end - np.maximum(e1, w1)) * us),
        "vector_step": float(med(end - start) * us),
        "single_step": us / single,
    }


def _burn(n: int) -> float:
    """Pure-Python CPU work; returns its own wall time (s)."""
    t0 = time.perf_counter()
    acc = 0
    for i in range(n):
        acc += i * i
    return time.perf_counter() - t0


def parallel_efficiency(n: int = 3_000_000, repeats: int = 3) -> dict[str, float]:
    """How much faster two processes finish two equal CPU-bound jobs than one process finishes one twice.

    ``2 t_single / t_pair``: 2.0 on two free physical cores; what a 2-worker vector env can at best gain.
    """
    from concurrent.futures import ProcessPoolExecutor

    ratios = []
    with ProcessPoolExecutor(max_workers=2) as pool:
        list(pool.map(_burn, [n // 10] * 2))  # start the workers
        for _ in range(repeats):
            t_single = _burn(n)
            t0 = time.perf_counter()
            list(pool.map(_burn, [n, n]))
            ratios.append(2.0 * t_single / (time.perf_counter() - t0))
    return _stats(ratios)


def step_breakdown(env_id: str, calls: int = 500) -> dict[str, float]:
    """Median cost (us) of each stage of one env step, timed separately on a resting scene.

    ``physics`` (one control period), ``outline`` (exact polygon), ``contour`` (mask + findContours +
    resampling, or the geometric resampling), ``features``, ``contour_distance`` and ``step`` (the whole
    ``env.step`` through the registered wrappers). The difference between ``step`` and the sum of the
    stages is the bookkeeping (validation, observation and info assembly, wrappers).
    """
    from shapeservo_gym.features import contour_features
    from shapeservo_gym.metrics import contour_distance

    env = gym.make(env_id, max_episode_steps=10**9)
    env.reset(seed=0)
    unwrapped = env.unwrapped
    scene, observer = unwrapped.scene, unwrapped.observer
    outline = scene.outline()
    contour, _ = observer.observe(outline)
    goal = unwrapped.goal.contour
    zero6, action = np.zeros(6), np.zeros(6, dtype=np.float32)

    def _goal_copies() -> tuple[np.ndarray, np.ndarray]:
        return unwrapped.goal.contour.copy(), unwrapped.goal.features.copy()

    def timed(fn: Callable[[], Any]) -> float:
        fn()
        best = []
        for _ in range(3):
            t0 = time.perf_counter()
            for _ in range(calls):
                fn()
            best.append((time.perf_counter() - t0) / calls * 1e6)
        return statistics.median(best)

    out = {
        "physics": timed(lambda: scene.step(zero6)),
        "outline": timed(scene.outline),
        "contour+features": timed(lambda: observer.observe(outline)),
        "features": timed(lambda: contour_features(contour, image_size=observer.image_size)),
        "contour_distance": timed(lambda: contour_distance(contour, goal)),
        "step": timed(lambda: env.step(action)),
        # what a v0 step did on top (issue 12): an exact contour distance and the goal copied into every info
        "step, v0 info": timed(lambda: (env.step(action), contour_distance(unwrapped._contour, goal), _goal_copies())),
    }
    env.close()
    return out


def run_benchmarks(env_ids: list[str] | None = None, quick: bool = False, peer: str | None = None) -> dict[str, Any]:
    """All the suite's speed figures as a JSON-able dict; with ``peer``, first the comparison with it.

    ``peer`` is a key of :data:`baselines.peer.PEERS` (``"pusht"``): :func:`baselines.peer.peer_comparison`
    runs first, alternating the peer and every id, and its ratios lead the page.
    """
    from baselines.controllers import CONTROLLERS

    env_ids = env_ids or list(shapeservo_gym.ENV_IDS)
    steps, repeats = (300, 3) if quick else (1000, 5)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    out: dict[str, Any] = {"machine": machine_description(), "load_at_start": load, "envs": {}, "predict_ms": {}}
    # a check of the host: on a virtual machine other tenants can slow both cores without any load in here
    out["host_check"] = {"start": parallel_efficiency()["median"]}
    if peer is not None:
        from baselines.peer import peer_comparison

        out["peer"] = peer_comparison(env_ids, peer, rounds=1 if quick else 3, steps=300 if quick else 1000)
    # the host's speed drifts over minutes: the step rates are pooled from `rounds` rounds spread over the
    # run (every id in each round), so one slow spell does not decide an id's figure
    rounds = 1 if quick else 3
    pooled: dict[str, dict[str, list[float]]] = {e: {"image": [], "geometric": []} for e in env_ids}
    for _ in range(rounds):
        for env_id in env_ids:
            pooled[env_id]["image"] += step_rate(env_id, steps, repeats)["values"]
            pooled[env_id]["geometric"] += step_rate(env_id, steps, repeats, contour_source="geometric")["values"]
    for env_id in env_ids:
        out["envs"][env_id] = {
            "image_steps_per_s": _stats(pooled[env_id]["image"]),
            "geometric_steps_per_s": _stats(pooled[env_id]["geometric"]),
            "reset_ms": reset_time(env_id, resets=5 if quick else 10, repeats=repeats),
            "restored_reset_ms": restored_reset_time(env_id, resets=5 if quick else 10, repeats=repeats),
        }
    out["rounds"] = rounds
    vec_id = env_ids[0]
    # like the vector envs, include the resets at the end of the 450-step episodes
    single = step_rate(vec_id, steps, repeats, include_resets=True)["median"]
    vec: dict[str, Any] = {"env_id": vec_id, "single": single, "parallel_efficiency": parallel_efficiency()}
    vec["independent"] = concurrent_rate(vec_id, steps)
    vec["rates"], bounds = {}, []
    for name, mode, worker, kwargs in VECTOR_ROWS:
        # the machine's speed drifts by several per cent over minutes: each row has its own one-process
        # rate on the identical work, measured just before it, and its speed-up is against that one
        paired = serial_rate(vec_id, 2, steps // 2, repeats)
        rate = vector_rate(vec_id, mode, steps=steps // 2, repeats=repeats, worker=worker, **kwargs)
        vec["rates"][name] = {**rate, "serial": paired["median"], "speedup": rate["median"] / paired["median"]}
        bounds.append(paired["lockstep_bound"])
    vec["lockstep_bound"] = statistics.median(bounds)
    vec["timeline_us"] = {w: vector_timeline(vec_id, steps // 2, worker=w) for w in ("default", "pinned+spin")}
    vec["lockstep_us"] = lockstep_profile(vec_id, steps // 2)
    out["vector"] = vec
    try:  # the SB3 face of the vector env, if the `rl` extra is installed
        from baselines.rl.vec_env import ppo_rollout_runs, ppo_step_anatomy
    except ImportError:
        pass
    else:
        n_steps, reps = (128, 1) if quick else (512, repeats)
        runs = ppo_rollout_runs(vec_id, n_steps=n_steps, repeats=reps)
        medians = {kind: statistics.median(values) for kind, values in runs.items()}
        out["ppo_rollout"] = {"env_id": vec_id, "n_envs": 2, **medians, "runs": runs}
        out["ppo_rollout"]["anatomy"] = ppo_step_anatomy(vec_id, n_steps=n_steps, repeats=1 if quick else 3)
    for name, cls in CONTROLLERS.items():
        out["predict_ms"][name] = predict_time(cls.from_env, repeats=repeats)
    out["breakdown_us"] = {env_id: step_breakdown(env_id, calls=200 if quick else 500) for env_id in env_ids}
    out["reset_anatomy"] = {env_id: reset_anatomy(env_id, resets=3 if quick else 10) for env_id in env_ids}
    out["host_check"]["end"] = parallel_efficiency()["median"]
    return out


def _columns_table(label: str, columns: tuple[str, ...], rows: dict[str, dict[str, float]]) -> list[str]:
    """Markdown lines of a table: one row per ``rows`` key, one integer-rounded column per ``columns`` key."""
    table = md_table([label, *columns], [[name, *(f"{row[c]:.0f}" for c in columns)] for name, row in rows.items()])
    return table.split("\n")


def _spread(stats: dict[str, float], fmt: str) -> str:
    """``"median (min-max)"`` of :func:`_stats`, each formatted with ``fmt``."""
    return f"{fmt.format(stats['median'])} ({fmt.format(stats['min'])}-{fmt.format(stats['max'])})"


def ppo_face_ratio(ppo: dict[str, Any]) -> float:
    """The SB3 face against ``SubprocVecEnv`` in PPO's rollouts: the median of the repeats' paired ratios.

    :func:`baselines.rl.vec_env.ppo_rollout_runs` measures the two kinds one just after the other in every
    repeat, so the ratio repeat by repeat is free of the host's drift between repeats (the peer ratios are
    taken the same way). A saved run without the per-repeat ``runs`` gives the ratio of the medians.
    """
    runs = ppo.get("runs")
    if runs and "shapeservo" in runs and "subproc" in runs:
        from baselines.rl.vec_env import paired_ratio

        return paired_ratio(runs, "shapeservo", "subproc")
    return ppo["shapeservo"] / ppo["subproc"]


def _ppo_lines(results: dict[str, Any]) -> list[str]:
    """The PPO rollout table (empty without ``results['ppo_rollout']``)."""
    lines: list[str] = []
    if "ppo_rollout" not in results:
        return lines
    pr = results["ppo_rollout"]
    base = pr["subproc"]
    lines += [
        "",
        f"PPO rollout collection (`baselines.rl.vec_env.ppo_rollout_rate`: `collect_rollouts` only, no gradient "
        f"update), {pr['env_id']}, {pr['n_envs']} envs, env steps/s (median), and the ratio to SB3's "
        "`SubprocVecEnv`; `shapeservo` is `ShapeServoSB3VecEnv`, the SB3 face of `ShapeServoVectorEnv`"
        + (
            "; `replay` (`ReplayVecEnv`) replays recorded transitions and steps no env, so its rate is PPO's own "
            "work:"
            if "replay" in pr
            else ":"
        ),
        "",
        md_table(
            ["vec env", "steps/s", "vs SubprocVecEnv"],
            [[k, f"{pr[k]:.0f}", f"{pr[k] / base:.2f}x"]
             for k in ("shapeservo", "subproc", "dummy", "replay") if k in pr],  # fmt: skip
        ),
    ]
    runs = pr.get("runs", {})
    if "shapeservo" in runs and "subproc" in runs:
        ratios = ", ".join(f"{a / b:.2f}x" for a, b in zip(runs["shapeservo"], runs["subproc"]))
        lines += [
            "",
            f"Paired, repeat by repeat (`shapeservo` timed just before or after `subproc`): {ratios}; median "
            f"**{ppo_face_ratio(pr):.2f}x**, the figure of the targets table (the column above divides medians "
            "taken over repeats that the host's speed drifts between).",
        ]
    return lines


def _reset_lines(results: dict[str, Any]) -> list[str]:
    """The reset anatomy table (empty without ``results['reset_anatomy']``)."""
    if "reset_anatomy" not in results:
        return []
    split = all("kept_steps" in r for r in results["reset_anatomy"].values())  # older runs have only totals
    what = (
        ", how many of them settle to rest after a drive, the candidates drawn (drives), the periods of the two "
        "candidates kept (start and goal)"
        if split
        else ""
    )
    lines = [
        "",
        "What a reset is made of (`baselines.benchmarking.reset_anatomy`, 10 seeded resets): the control "
        "periods of physics it steps (start drive, goal-candidate drives and the settles to rest, scene "
        f"copies included){what}, the time of the physics, and that time in env steps (the `step` column of "
        "the profile above):",
        "",
    ]
    rows = []
    for env_id, r in results["reset_anatomy"].items():
        step_us = results.get("breakdown_us", {}).get(env_id, {}).get("step", float("nan"))
        parts = [f"{r['settle_steps']:.0f}", f"{r['candidates']:.1f}", f"{r['kept_steps']:.0f}"] if split else []
        rows.append([
            env_id, f"{r['reset_ms']:.1f}", f"{r['physics_steps']:.0f}", *parts, f"{r['physics_ms']:.1f}",
            f"{r['physics_share']:.0%}", f"{r['physics_ms'] * 1e3 / step_us:.0f}",
        ])  # fmt: skip
    header = ["env id", "reset (ms)", "physics periods",
              *(["of them settling", "candidates", "periods kept"] if split else []),
              "physics (ms)", "physics share", "physics, in env steps"]  # fmt: skip
    return lines + [md_table(header, rows)]


#: The speed targets of issue 13: (ratio to the peer, resets excluded) for the cable and for every other id,
#: (resets included) for the cable, one reset in cable steps, the 2-env vector env against one process, PPO's
#: rollout collection through the SB3 face against ``SubprocVecEnv``, and FTSMC's ``predict`` (ms).
SPEED_TARGETS = {
    "cable_excl": 1.5, "cable_incl": 1.2, "other_excl": 1.5, "reset_steps": 30.0,
    "vector": 1.7, "ppo": 1.5, "predict_ms": 0.2,
}  # fmt: skip
#: The id the step and reset targets name.
TARGET_ENV = "ShapeServo/ElasticCable-v1"
#: A vector step's slower env at this many times one step alone or more: stepping at once slowed it.
LOCKSTEP_SLOWDOWN = 1.15


def _met(ok: bool) -> str:
    return "yes" if ok else "**no**"


def _reset_bound(results: dict[str, Any], cable: dict | None, stages: dict | None) -> str:
    """*What bounds the reset*: its physics periods against what the target's steps pay for ('' if unmeasured)."""
    tg = SPEED_TARGETS
    anatomy = results.get("reset_anatomy", {}).get(TARGET_ENV)
    if cable is None or anatomy is None or stages is None:
        return ""
    per_period_ms = anatomy["physics_ms"] / anatomy["physics_steps"]
    allowed_ms = tg["reset_steps"] * stages["step"] / 1e3
    allowed_periods = allowed_ms / per_period_ms
    note = (
        f"*What bounds the reset.* A cable reset steps {anatomy['physics_steps']:.0f} control periods of "
        f"physics (the start drive, the goal candidates' drives, and settling each to rest: the task rule "
        f"that starts and goals are at rest), {per_period_ms * 1e3:.0f} us each: {anatomy['physics_ms']:.1f} "
        f"ms, {anatomy['physics_ms'] / allowed_ms:.1f}x the {allowed_ms:.1f} ms of {tg['reset_steps']:.0f} "
        f"steps, which would pay for {allowed_periods:.0f} of the {anatomy['physics_steps']:.0f} periods. "
    )
    if "kept_steps" in anatomy:
        kept = anatomy["kept_steps"]
        note += (
            f"{anatomy['settle_steps']:.0f} of them are settling to rest after a drive. Of the "
            f"{anatomy['candidates']:.1f} candidates drawn per reset, the two it keeps (the start and the "
            f"goal) take {kept:.0f} periods ({kept * anatomy['control_dt']:.1f} s of simulated time), "
            f"{kept / allowed_periods:.1f}x what {tg['reset_steps']:.0f} steps pay for: early rejection of the "
            "other candidates cannot bring a reset under the target. "
        )
    return note + (
        "A cheaper reset needs a different rest rule, hence a different task distribution and a new id version."
    )


def _ppo_bound(results: dict[str, Any]) -> str:
    """*What bounds the PPO rollouts*: the learner's own share per env step ('' without the replay kind)."""
    tg = SPEED_TARGETS
    ppo, vector = results.get("ppo_rollout"), results.get("vector", {})
    rates = vector.get("rates", {})
    if ppo is None or "replay" not in ppo or "ShapeServoVectorEnv" not in rates or "independent" not in vector:
        return ""
    learner_us = 1e6 / ppo["replay"]
    sub_us = 1e6 / ppo["subproc"]
    best_env_us = 1e6 / vector["independent"]["total"]
    ceiling = sub_us / (learner_us + best_env_us)
    face_env_us = 1e6 / ppo["shapeservo"] - learner_us
    return (
        f"*What bounds the PPO rollouts.* PPO's own work per env step (policy inference, `VecNormalize`, the "
        f"rollout buffer: the `replay` row, `ReplayVecEnv`, which steps no env) took {learner_us:.0f} us in this "
        f"run, and a step through `SubprocVecEnv` {sub_us:.0f} us in all. Even a vector env as fast as two "
        f"independent processes ({best_env_us:.0f} us per env step) would leave {learner_us + best_env_us:.0f} "
        f"us, a ceiling of {ceiling:.2f}x `SubprocVecEnv`"
        + (f", below the target of {tg['ppo']}x" if ceiling < tg["ppo"] else "")
        + f". Through the SB3 face the env part took {face_env_us:.0f} us per env step "
        f"(`ShapeServoVectorEnv` alone: {1e6 / rates['ShapeServoVectorEnv']['median']:.0f} us)."
        + _ppo_anatomy_text(ppo.get("anatomy"))
    )


def _ppo_anatomy_text(anatomy: dict[str, float] | None) -> str:
    """What :func:`baselines.rl.vec_env.ppo_step_anatomy` found ('' without it)."""
    if not anatomy:
        return ""
    ppo, loop = anatomy["env0_in_ppo_us"], anatomy["env0_in_loop_us"]
    change = ppo / loop - 1
    if change >= 0.1:
        verdict = "the learner's work in the same process slows the env step itself"
    elif change <= -0.1:
        verdict = "the env step was faster beside the learner's work than without it"
    else:
        verdict = "in this run the learner's work in the same process did not slow the env step itself (within 10%)"
    return (
        f" Where that goes (`ppo_step_anatomy`, PPO's own actions replayed): env 0, which steps in the calling "
        f"process, took {ppo:.0f} us per step beside PPO's work and {loop:.0f} us in a plain loop of the same "
        f"actions ({change:+.0%}): {verdict}; the face's whole step in that loop took "
        f"{anatomy['loop_us_per_env_step']:.0f} us per env step."
    )


def targets_lines(results: dict[str, Any]) -> list[str]:
    """The targets of issue 13 against this run, what bounds the step, the reset, PPO and the vector env, and
    every id's step against its budget (:func:`_step_budget_table`).

    Needs the peer comparison for the step and reset rows; a row whose measurement is absent is left out. The
    *bound* paragraph divides the step budget that 1.5x the peer allows (``1e6 / (1.5 * peer steps/s)`` us)
    among the measured stages of a cable step, and compares the physics of a reset (control periods x the
    physics per period, and the periods of the two kept candidates) with the 30 steps the target allows, sets
    the ``SubprocVecEnv`` step beside PPO's own work (``ReplayVecEnv``) plus two independent processes' step,
    and the vector env's speed-up beside that of two independent processes of the same run.
    """
    tg, rows, notes = SPEED_TARGETS, [], []
    ids = results.get("peer", {}).get("ids", {})
    cable = ids.get(TARGET_ENV)
    if cable is not None:
        rows.append([f"{TARGET_ENV}: >= {tg['cable_excl']}x the peer, resets excluded",
                     f"{cable['excl']['ratio']:.2f}x", _met(cable["excl"]["ratio"] >= tg["cable_excl"])])
        rows.append([f"{TARGET_ENV}: >= {tg['cable_incl']}x the peer, resets included",
                     f"{cable['incl']['ratio']:.2f}x", _met(cable["incl"]["ratio"] >= tg["cable_incl"])])
        others = {k: v["excl"]["ratio"] for k, v in ids.items() if k != TARGET_ENV}
        if others:
            worst = min(others, key=others.get)
            rows.append([f"every other id: >= {tg['other_excl']}x the peer, resets excluded",
                         f"worst {worst}: {others[worst]:.2f}x", _met(others[worst] >= tg["other_excl"])])
        rows.append([f"one reset <= {tg['reset_steps']:.0f} {TARGET_ENV} steps",
                     f"{cable['reset']['in_steps']:.0f} steps", _met(cable["reset"]["in_steps"] <= tg["reset_steps"])])
    vector = results.get("vector", {})
    rates = vector.get("rates", {})
    if "ShapeServoVectorEnv" in rates:
        speedup = rates["ShapeServoVectorEnv"]["speedup"]
        bound = vector.get("lockstep_bound")
        rows.append([f"2-env vector env >= {tg['vector']}x one process on the same work",
                     f"{speedup:.2f}x" + ("" if bound is None else f" (lockstep bound {bound:.2f}x)"),
                     _met(speedup >= tg["vector"])])
    ppo = results.get("ppo_rollout")
    if ppo is not None:
        ratio = ppo_face_ratio(ppo)
        paired = " (median of the paired repeats)" if "runs" in ppo else ""
        rows.append([f"PPO rollouts, 2 envs, SB3 face >= {tg['ppo']}x `SubprocVecEnv`", f"{ratio:.2f}x{paired}",
                     _met(ratio >= tg["ppo"])])
    if "FTSMC" in results.get("predict_ms", {}):
        ms = results["predict_ms"]["FTSMC"]["median"]
        rows.append([f"FTSMC `predict` < {tg['predict_ms']} ms", f"{ms:.3f} ms", _met(ms < tg["predict_ms"])])
    if not rows:
        return []
    lines = ["## Targets (issue #13)", "", "Measured in this run; the step and reset rows against the peer.", "",
             md_table(["target", "this run", "met"], rows)]  # fmt: skip
    stages = results.get("breakdown_us", {}).get(TARGET_ENV)
    if cable is not None and stages is not None:
        budget = 1e6 / (tg["cable_excl"] * cable["excl"]["peer"])
        physics, outline, contour = stages["physics"], stages["outline"], stages["contour+features"]
        fixed = physics + outline + contour
        room = budget - physics - outline
        notes.append(
            f"*What bounds the step.* {tg['cable_excl']}x the peer's {cable['excl']['peer']:.0f} steps/s leaves "
            f"{budget:.0f} us per cable step. The step profile below measures {physics:.0f} us of physics (the "
            f"ids' substeps and solver iterations; SPEC section 2's stability rule bounds the substep), "
            f"{outline:.0f} us for the outline and {contour:.0f} us for the default image pipeline (mask, "
            f"`findContours`, resampling, features): {fixed:.0f} us before any validation, obs or info, "
            f"{fixed / budget:.2f}x the budget. "
            + (
                f"Physics and outline alone take {(physics + outline) / budget:.0%} of it; the image pipeline "
                f"would have to run in {room:.0f} us, {contour / room:.1f}x faster than it does."
                if room > 0
                else "Physics and outline alone exceed it."
            )
        )
    reset_note = _reset_bound(results, cable, stages)
    if reset_note:
        notes.append(reset_note)
    ppo_note = _ppo_bound(results)
    if ppo_note:
        notes.append(ppo_note)
    if "ShapeServoVectorEnv" in rates and "independent" in vector and vector.get("single"):
        parallel = vector["independent"]["total"] / vector["single"]
        notes.append(
            f"*What bounds the vector env.* Two independent single-env processes, one per core, reached "
            f"{parallel:.2f}x one env alone in this run: what the host gave two copies of this work at once "
            f"(pure-Python jobs: {vector['parallel_efficiency']['median']:.2f}x). `ShapeServoVectorEnv` reached "
            f"{speedup:.2f}x, {speedup / parallel:.0%} of that"
            + (f", against the target of {tg['vector']}x." if parallel < tg["vector"] else ".")
            + _lockstep_note(vector, parallel)
        )
    for note in notes:
        lines += ["", note]
    return lines + _step_budget_table(results)


def _lockstep_note(vector: dict[str, Any], parallel: float) -> str:
    """The bound of a lockstep vector env on this host: the lockstep bound x the host's share per core.

    A vector env that waits at every step for the slower env (Gymnasium's semantics) cannot beat the
    lockstep bound of :func:`serial_rate` even with no overhead and both cores as fast as one alone; on a
    host that gives each of two processes only ``parallel / 2`` of a core, its bound is the product.
    """
    bound = vector.get("lockstep_bound")
    if bound is None:
        return ""
    host = math.floor(bound * parallel / 2 * 100) / 100  # rounded down: a bound just under the target says so
    tg = SPEED_TARGETS["vector"]
    text = (
        f" A vector env that steps both envs at once but waits for the slower one at every step (the lockstep "
        f"bound, {bound:.2f}x) on a host that gives each of two processes {parallel / 2:.0%} of a core would "
        f"reach about {bound:.2f} x {parallel / 2:.2f} = {host:.2f}x at most, even with no overhead of its own"
        + (f", below the target of {tg}x" if host < tg else "")
        + (" (this run measured more: the host's speed changed between these measurements)."
           if vector["rates"]["ShapeServoVectorEnv"]["speedup"] > host else ".")
    )
    step = vector.get("lockstep_us", {})
    if {"vector_step", "slower_step"} <= step.keys():
        text += (f" Its own overhead per vector step (the lockstep profile below): "
                 f"{step['vector_step'] - step['slower_step']:.0f} us of {step['vector_step']:.0f}.")
    if {"env0_step", "worker_step", "single_step"} <= step.keys() and step["single_step"] > 0:
        slowed = max(step["env0_step"], step["worker_step"]) / step["single_step"]
        text += (f" While the two envs stepped at once, env 0 (in the calling process) took {step['env0_step']:.0f} us "
                 f"and env 1 (in the worker) {step['worker_step']:.0f} us, against {step['single_step']:.0f} us for "
                 f"one step alone, so the slower of the two ran at {slowed:.2f}x the single step's time")
        text += (": on this host a step ran slower while the other env stepped at once, which the lockstep bound "
                 "(from steps taken one after the other) does not count." if slowed >= LOCKSTEP_SLOWDOWN else ".")
    return text


def _step_budget_table(results: dict[str, Any]) -> list[str]:
    """Per id: the step that 1.5x the peer allows against the measured stages of a step ([] if unmeasured)."""
    ids, profile = results.get("peer", {}).get("ids", {}), results.get("breakdown_us", {})
    rows, disagree = [], []
    for env_id, r in ids.items():
        st = profile.get(env_id)
        if st is None:
            continue
        budget = 1e6 / (SPEED_TARGETS["other_excl"] * r["excl"]["peer"])
        stages = st["physics"] + st["outline"] + st["contour+features"]
        rest = st["step"] - stages
        if st["step"] < budget and r["excl"]["ratio"] < SPEED_TARGETS["other_excl"]:
            disagree.append(env_id)
        rows.append([env_id, f"{budget:.0f}", f"{st['physics']:.0f}", f"{st['outline']:.0f}",
                     f"{st['contour+features']:.0f}", f"{stages / budget:.2f}x", f"{rest:.0f}",
                     f"{st['step'] / budget:.2f}x"])  # fmt: skip
    if not rows:
        return []
    return [
        "",
        f"Every id's step against the {SPEED_TARGETS['other_excl']}x budget "
        f"(`1e6 / ({SPEED_TARGETS['other_excl']} x peer steps/s)`, us) "
        "and the profile of this run (us): physics, outline and image pipeline are the *stages*; *the rest* is "
        "validation, obs, info and the wrappers. A stages/budget above 1 is out of reach without cheaper "
        "physics or a cheaper image pipeline. The profile times a resting scene under zero actions; the peer "
        "comparison drives it with random actions, so the two need not agree: a step/budget below 1 here can "
        "still miss the target there"
        + (f" ({', '.join(disagree)} in this run)" if disagree else "")
        + ":",
        "",
        md_table(["env id", "budget", "physics", "outline", "image pipeline", "stages / budget", "the rest",
                  "step / budget"], rows),  # fmt: skip
    ]


def markdown(results: dict[str, Any]) -> str:
    """The benchmark tables in Markdown."""
    lines = [
        f"Machine: {results['machine']}. Medians over repeated runs (range of the repeats in brackets)"
        + (
            f"; the step rates of the first table pool {results['rounds']} rounds of repeats spread over the run."
            if results.get("rounds", 1) > 1
            else "."
        )
        + (
            f" Load average (1 min) when the benchmark started: {results['load_at_start']:.2f}; anything else "
            "running on the machine lowers every figure."
            if results.get("load_at_start") is not None
            else ""
        ),
        "",
    ]
    targets = targets_lines(results)
    if targets:
        lines += [*targets, "", "## Measurements", ""]
    if "peer" in results:
        from baselines.peer import peer_markdown

        lines += [peer_markdown(results["peer"]), ""]
    if "host_check" in results:
        h = results["host_check"]
        lines += [
            f"Host check (`parallel_efficiency`: two equal pure-Python jobs in two processes against one after "
            f"the other; 2.00 when both cores are free): {h['start']:.2f} at the start, {h['end']:.2f} at the "
            "end; a value well below 2 means that other work on the host (other virtual machines) slowed the run.",
            "",
        ]
    restored = all("restored_reset_ms" in r for r in results["envs"].values())
    if restored:
        lines += [
            "*reset* draws a new task (seeded, no task cache); *repeated reset* resets to a seed drawn before, "
            "which the env's task cache restores bit for bit (`restored_reset_time`; what each policy after the "
            "first pays in the main job, which draws each task once). In steps: the reset over one step of the "
            "*steps/s, image pipeline* column.",
            "",
        ]
    lines.append(md_table(
        ["env id", "steps/s, image pipeline", "steps/s, geometric", "reset (ms)"]
        + (["repeated reset (ms)", "reset / repeated reset, in steps"] if restored else []),
        [
            [env_id, _spread(r["image_steps_per_s"], "{:.0f}"), _spread(r["geometric_steps_per_s"], "{:.0f}"),
             _spread(r["reset_ms"], "{:.1f}")]
            + ([_spread(r["restored_reset_ms"], "{:.1f}"),
                f"{r['reset_ms']['median'] * r['image_steps_per_s']['median'] / 1e3:.0f} / "
                f"{r['restored_reset_ms']['median'] * r['image_steps_per_s']['median'] / 1e3:.1f}"] if restored else [])
            for env_id, r in results["envs"].items()
        ],
    ))  # fmt: skip
    v = results["vector"]
    ind = v["independent"]
    lines += [
        "",
        f"Vector env, {v['env_id']}, 2 envs (total steps/s, resets included). Each row's speed-up is against the "
        "same work in one process, measured just before it: the same two envs, seeds and actions, stepped one "
        f"after the other (`serial_rate`). One env alone with resets: {v['single']:.0f} steps/s. Two independent "
        f"single-env processes at once, one per core, reach {ind['total']:.0f} in total "
        f"({ind['total'] / v['single']:.2f}x; pure-Python CPU jobs: {v['parallel_efficiency']['median']:.2f}x). "
        + (
            f"Lockstep bound: {v['lockstep_bound']:.2f}x, the speed-up of a vector env with no overhead and both "
            "cores as fast as one alone that, like every Gymnasium vector env, waits at each step for the slower "
            "env (from the per-step times of the serial runs). "
            if "lockstep_bound" in v
            else ""
        )
        + "`pinned` and `spin` are the worker options of `shapeservo_gym.vector.workers` for Gymnasium's async "
        "env; `ShapeServoVectorEnv` is the ids' own vector env (`gym.make_vec(id, num_envs)`), with env 0 in the "
        "calling process unless every env is in a worker.",
        "",
        md_table(
            ["mode", "steps/s", "one process, same work (just before)", "speed-up"],
            [
                [mode, _spread(r, "{:.0f}"), f"{r['serial']:.0f}", f"{r['speedup']:.2f}x"]
                for mode, r in v["rates"].items()
            ],
        ),
    ]
    parts = ("main_send", "to_worker", "worker_step", "worker_reply", "main_collect", "vector_step", "single_step")
    lines += [
        "",
        "Where one async vector step goes (us, median; `baselines.benchmarking.vector_timeline`): the main "
        "process sends both actions (`to_worker`: until a worker has read its own), the worker steps its env, "
        "writes the observation to shared memory (`worker_reply`) and sends the pickled info; `main_collect` "
        "runs from the later reply's start until both are read and merged; `single_step` is `env.step` alone:",
        "",
        *_columns_table("worker", parts, v["timeline_us"]),
    ]
    if "lockstep_us" in v:
        parts = (
            "before",
            "to_worker",
            "env0_step",
            "worker_step",
            "slower_step",
            "after",
            "vector_step",
            "single_step",
        )
        lines += [
            "",
            "Where one step of `ShapeServoVectorEnv` goes (us, median; `baselines.benchmarking.lockstep_profile`): "
            "env 0 steps in the calling process while env 1 steps in the worker; `before` and `after` are the "
            "caller's own work around the two steps (actions in, batch out), `slower_step` the longer of the two "
            "steps, and `single_step` is `env.step` alone in one process:",
            "",
            *_columns_table("vector env", parts, {"ShapeServoVectorEnv": v["lockstep_us"]}),
        ]
    lines += _ppo_lines(results)
    predict = [[name, _spread(p, "{:.3f}")] for name, p in results["predict_ms"].items()]
    lines += ["", md_table(["controller", "predict (ms)"], predict)]
    if "breakdown_us" in results:
        stages = ("physics", "outline", "contour+features", "features", "contour_distance", "step")
        if all("step, v0 info" in row for row in results["breakdown_us"].values()):
            stages += ("step, v0 info",)
        lines += [
            "",
            "Step profile, us per call (median); `contour+features` includes `features`; `contour_distance` is "
            "not part of a step (on demand, `env.contour_distance()`, since v1); `step` is the whole `env.step` "
            "through the registered wrappers, the rest of it is validation and assembling obs and info. "
            "`step, v0 info` is the step *before* the lean-step change (issue 12), measured in this run: "
            "`env.step` plus what a v0 step added to every info (the exact contour distance to the goal and "
            "copies of the goal contour and features):",
            "",
            *_columns_table("env id", stages, results["breakdown_us"]),
        ]
    lines += _reset_lines(results)
    if "evaluation_s" in results:
        e = results["evaluation_s"]
        lines += [
            "",
            f"Default evaluation (`python scripts/evaluate.py` with its defaults, all cores): "
            f"{e['median']:.0f} s (range {e['min']:.0f}-{e['max']:.0f}, n={e['n']}).",
        ]
    return "\n".join(lines)
