"""The pinned / spin-waiting AsyncVectorEnv worker of shapeservo_gym.vector.workers and the vector benchmark helpers."""

import multiprocessing
import os

import gymnasium as gym
import numpy as np
import pytest

from baselines.benchmarking import (
    WORKERS,
    async_worker,
    lockstep_profile,
    serial_rate,
    vector_rate,
    vector_timeline,
)
from shapeservo_gym.vector import SPIN_S, PipeWaiter, make_worker, pin_to_core, pinned_async_worker

ENV = "ShapeServo/ElasticCable-v1"


def rollout(worker, steps=40, max_episode_steps=None):
    """Observations, rewards, dones and one info key of a 2-env async rollout, with autoresets."""
    kwargs = {"vector_kwargs": {"worker": worker}} if worker is not None else {}
    if max_episode_steps:
        kwargs["max_episode_steps"] = max_episode_steps
    vec = gym.make_vec(ENV, num_envs=2, vectorization_mode="async", **kwargs)
    obs, info = vec.reset(seed=3)
    rng = np.random.default_rng(0)
    out = [obs["observation"].copy()]
    for _ in range(steps):
        obs, rew, term, trunc, info = vec.step(rng.uniform(-1, 1, size=(2, 6)).astype(np.float32))
        out += [obs["observation"].copy(), rew.copy(), term.copy(), trunc.copy(), info["shape_error"].copy()]
    vec.close()
    return out


@pytest.mark.parametrize("worker", [pinned_async_worker, make_worker(0.0)], ids=["pinned+spin", "pinned"])
def test_worker_gives_the_default_workers_episodes(worker):
    expected = rollout(None, max_episode_steps=15)  # 40 steps: two autoresets per env
    got = rollout(worker, max_episode_steps=15)
    assert len(got) == len(expected)
    for a, b in zip(expected, got, strict=True):
        np.testing.assert_array_equal(a, b)


def _affinity_after_pin(index, queue):
    queue.put((pin_to_core(index), sorted(os.sched_getaffinity(0))))


@pytest.mark.skipif(not hasattr(os, "sched_setaffinity"), reason="no CPU affinity on this platform")
def test_pin_to_core_pins_a_child_to_one_of_its_cores():
    cores = sorted(os.sched_getaffinity(0))
    ctx = multiprocessing.get_context("fork")
    queue = ctx.Queue()
    for index in (0, 1, len(cores) + 1):  # wraps around the available cores
        p = ctx.Process(target=_affinity_after_pin, args=(index, queue))
        p.start()
        core, affinity = queue.get(timeout=30)
        p.join()
        assert core == cores[index % len(cores)] and affinity == [core]
    assert sorted(os.sched_getaffinity(0)) == cores  # the parent is untouched


@pytest.mark.parametrize(
    ("bad", "error"),
    [
        (-0.1, ValueError),
        (2.0, ValueError),
        (float("nan"), ValueError),
        (float("inf"), ValueError),
        ("0.1", TypeError),
        (True, TypeError),
        (None, TypeError),
    ],
)
def test_make_worker_rejects_bad_spin_times(bad, error):
    with pytest.raises(error, match="^spin_s must"):
        make_worker(bad)
    assert 0.0 < SPIN_S <= 1.0
    assert make_worker(0).keywords["spin_s"] == 0.0 and make_worker(np.float32(0.5)).keywords["spin_s"] == 0.5


def test_benchmark_worker_variants_and_timeline():
    assert async_worker("default") is None
    assert all(callable(async_worker(w)) for w in WORKERS[1:])
    with pytest.raises(ValueError, match="unknown worker variant"):
        async_worker("pined")
    t = vector_timeline(ENV, steps=30, worker="pinned+spin")
    parts = ("main_send", "to_worker", "worker_step", "worker_reply", "main_collect")
    assert set(t) == {*parts, "vector_step", "single_step"}
    assert all(np.isfinite(v) and v > 0 for v in t.values())
    # the parts of a vector step happen one after another, so none can exceed the whole
    assert max(t[k] for k in parts) < t["vector_step"]


def test_benchmark_lockstep_profile_and_vector_rate_modes():
    t = lockstep_profile(ENV, steps=30)
    assert set(t) == {
        "before",
        "to_worker",
        "env0_step",
        "worker_step",
        "slower_step",
        "after",
        "vector_step",
        "single_step",
    }
    assert all(np.isfinite(v) and v > 0 for v in t.values())
    assert t["slower_step"] >= max(t["env0_step"], t["worker_step"]) - 1e-9
    assert t["before"] + t["after"] < t["vector_step"]
    rate = vector_rate(ENV, "vector_entry_point", steps=20, repeats=1, main_process_env=False)
    assert rate["median"] > 0 and rate["n"] == 1
    with pytest.raises(ValueError, match="vector_entry_point"):
        vector_rate(ENV, "async", steps=5, repeats=1, main_process_env=False)


def test_benchmark_serial_rate_runs_the_vector_envs_episodes():
    r = serial_rate(ENV, num_envs=2, steps=20, repeats=1)
    assert r["median"] > 0 and r["n"] == 1
    assert 1.0 <= r["lockstep_bound"] <= 2.0  # sum of both steps over the slower one


def test_pipe_waiter_sees_data_times_out_and_sees_a_closed_peer():
    ours, theirs = multiprocessing.Pipe()
    waiter = PipeWaiter(ours, spin_s=0.001)
    assert not waiter.ready() and not waiter.wait(timeout=0.01)  # nothing sent: the timeout ends the wait
    theirs.send_bytes(b"x")
    assert waiter.ready() and waiter.wait() and ours.recv_bytes() == b"x"
    assert not waiter.ready()
    theirs.close()
    assert waiter.wait(timeout=5.0)  # a closed peer is readable: the recv raises instead of hanging
    with pytest.raises(EOFError):
        ours.recv_bytes()


def test_private_gymnasium_api_is_the_pinned_one():
    """workers.py wraps Gymnasium's private _async_worker: fail loudly on another minor version or signature."""
    import inspect

    import gymnasium
    from gymnasium.vector.async_vector_env import _async_worker

    from shapeservo_gym.vector import workers

    assert gymnasium.__version__.startswith(workers.GYMNASIUM_MINOR + "."), (
        f"Gymnasium {gymnasium.__version__} is not the pinned {workers.GYMNASIUM_MINOR}.x that "
        "shapeservo_gym.vector.workers was written against: check _async_worker and update the pin"
    )
    params = list(inspect.signature(_async_worker).parameters)
    assert params == [
        "index",
        "env_fn",
        "pipe",
        "parent_pipe",
        "shared_memory",
        "error_queue",
        "autoreset_mode",
        "semaphore",
    ], params
