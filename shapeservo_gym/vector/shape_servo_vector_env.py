"""A parallel vector env for the ShapeServo ids: shared-memory results, one env in the calling process.

``gym.make_vec(env_id, num_envs)`` (no ``vectorization_mode``, or ``"vector_entry_point"``) builds it.
Its episodes are exactly those of Gymnasium's ``SyncVectorEnv`` / ``AsyncVectorEnv`` on the same seeds
(same sub-env wrappers, next-step autoreset); what differs is how a step's data moves:

* everything a step returns (observations, rewards, dones, and every info with the keys and shapes of a
  step info, learned from a probe env's first step) is written by the worker into shared arrays, so the pipe
  carries one byte each way (plus the pickled ``None``/string values such as ``info["failure"]``); a reset
  info, which also carries the episode's goal, is sent whole; Gymnasium's async env pickles and merges the
  whole info dict in the calling process on every step;
* env 0 steps in the calling process while the workers step the others, so ``num_envs`` envs need
  ``num_envs - 1`` worker processes and no core waits on a process that only forwards data
  (``main_process_env=False`` puts every env in a worker, like Gymnasium's async env);
* waiting spins for ``spin_s`` (yielding the core) before it blocks, and with ``pin=True`` the worker of
  env ``k`` runs on core ``k mod n_cores`` and the calling process, while it holds env 0, on core 0
  (its previous affinity comes back at :meth:`close`); see :mod:`shapeservo_gym.vector.workers` for
  why both matter on a small virtual machine.

``python scripts/benchmark.py`` measures it beside Gymnasium's sync and async envs (``docs/benchmarks.md``).
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import pickle
import sys
import traceback
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from shapeservo_gym import MAX_EPISODE_STEPS, resolve_env_id
from shapeservo_gym.actions import ACTION_DIM
from shapeservo_gym.validation import check_bool, check_choice, check_int, check_real, real_array
from shapeservo_gym.vector.shared_info import InfoLayout, buffer_size, carve
from shapeservo_gym.vector.workers import SPIN_S, PipeWaiter, pin_to_core

__all__ = ["ShapeServoVectorEnv"]

# one-byte messages of the step protocol; everything else is pickled after a one-byte tag
_STEP, _COMMAND = b"s", b"c"
_FITS, _WHOLE, _RESULT, _ERROR = b"k", b"w", b"r", b"e"


def _make_env(env_id: str, max_episode_steps: int, env_kwargs: dict[str, Any]) -> gym.Env:
    return gym.make(env_id, max_episode_steps=max_episode_steps, **env_kwargs)


def _obs_specs(space: spaces.Space, num_envs: int) -> list[tuple[str, tuple[int, ...], np.dtype]]:
    if isinstance(space, spaces.Box):
        return [("obs", (num_envs, *space.shape), space.dtype)]
    if isinstance(space, spaces.Dict) and all(isinstance(s, spaces.Box) for s in space.values()):
        return [(f"obs/{key}", (num_envs, *s.shape), s.dtype) for key, s in space.items()]
    raise TypeError(f"ShapeServoVectorEnv needs a Box or a Dict of Box observation space, got {space}")


class _Slots:
    """The shared arrays of one vector env: actions, observations, rewards, dones, info slots."""

    def __init__(self, buffer: Any, obs_space: spaces.Space, num_envs: int, layout: InfoLayout) -> None:
        views = carve(buffer, self.specs(obs_space, num_envs, layout))
        self.layout = layout
        self.actions, self.rewards = views["actions"], views["rewards"]
        self.terminations, self.truncations = views["terminations"], views["truncations"]
        self.obs = views["obs"] if "obs" in views else {k[4:]: v for k, v in views.items() if k.startswith("obs/")}
        self.info = {k[5:]: v for k, v in views.items() if k.startswith("info/")}

    @staticmethod
    def specs(
        obs_space: spaces.Space, num_envs: int, layout: InfoLayout
    ) -> list[tuple[str, tuple[int, ...], np.dtype]]:
        """The ``(name, shape, dtype)`` of every shared array, in buffer order (see :func:`carve`)."""
        return [
            ("actions", (num_envs, ACTION_DIM), np.float64),
            ("rewards", (num_envs,), np.float64),
            ("terminations", (num_envs,), np.bool_),
            ("truncations", (num_envs,), np.bool_),
            *_obs_specs(obs_space, num_envs),
            *((f"info/{key}", shape, dtype) for key, shape, dtype in layout.specs()),
        ]

    def write(self, index: int, obs: Any, info: dict[str, Any]) -> bytes:
        """Row ``index``: the observation and the info; returns the reply that carries the rest."""
        if isinstance(self.obs, dict):
            for key, view in self.obs.items():
                view[index] = obs[key]
        else:
            self.obs[index] = obs
        if self.layout.fits(info):
            return _FITS + pickle.dumps(self.layout.write(self.info, index, info), pickle.HIGHEST_PROTOCOL)
        return _WHOLE + pickle.dumps(info, pickle.HIGHEST_PROTOCOL)

    def observations(self) -> Any:
        """A fresh copy of the batch of observations."""
        if isinstance(self.obs, dict):
            return {key: view.copy() for key, view in self.obs.items()}
        return self.obs.copy()


class _EnvRunner:
    """One sub-env and its next-step autoreset flag; used in the workers and for env 0 in the caller."""

    def __init__(self, env: gym.Env, index: int, slots: _Slots) -> None:
        self.env, self.index, self.slots = env, index, slots
        self.autoreset = False

    def step(self) -> bytes:
        if self.autoreset:
            obs, info = self.env.reset()
            reward, terminated, truncated = 0.0, False, False
        else:
            obs, reward, terminated, truncated, info = self.env.step(self.slots.actions[self.index])
        self.autoreset = bool(terminated or truncated)
        i = self.index
        self.slots.rewards[i], self.slots.terminations[i], self.slots.truncations[i] = reward, terminated, truncated
        return self.slots.write(i, obs, info)

    def reset(self, seed: int | None, options: dict[str, Any] | None) -> bytes:
        obs, info = self.env.reset(seed=seed, options=options)
        self.autoreset = False
        return self.slots.write(self.index, obs, info)

    def command(self, name: str, args: tuple[Any, ...]) -> bytes:
        if name == "reset":
            return self.reset(*args)
        if name == "call":
            attr_name, call_args, call_kwargs = args
            attr = self.env.get_wrapper_attr(attr_name)
            result = attr(*call_args, **call_kwargs) if callable(attr) else attr
        elif name == "get_attr":
            result = self.env.get_wrapper_attr(args[0])
        elif name == "set_attr":
            result = self.env.set_wrapper_attr(*args)
        else:
            raise ValueError(f"unknown command {name!r}")
        return _RESULT + pickle.dumps(result, pickle.HIGHEST_PROTOCOL)


def _worker(
    index: int,
    make_args: tuple,
    conn: Any,
    parent_conn: Any,
    buffer: Any,
    template: dict,
    num_envs: int,
    core: int | None,
    spin_s: float,
) -> None:
    if parent_conn is not None:
        parent_conn.close()
    if core is not None:
        pin_to_core(core)
    runner = None
    try:
        env = _make_env(*make_args)
        runner = _EnvRunner(env, index, _Slots(buffer, env.observation_space, num_envs, InfoLayout(template, num_envs)))
        conn.send_bytes(_RESULT + pickle.dumps(None))
        waiter = PipeWaiter(conn, spin_s)
        while True:
            waiter.wait()
            message = conn.recv_bytes()
            try:
                if message == _STEP:
                    reply = runner.step()
                else:
                    name, args = pickle.loads(message[1:])
                    if name == "close":
                        break
                    reply = runner.command(name, args)
            except Exception as exc:  # reported to the caller, which raises it
                reply = _ERROR + pickle.dumps((type(exc).__name__, str(exc), traceback.format_exc()))
            conn.send_bytes(reply)
    except (EOFError, KeyboardInterrupt, BrokenPipeError):
        pass
    except Exception as exc:  # could not build the env: tell the caller, then exit
        conn.send_bytes(_ERROR + pickle.dumps((type(exc).__name__, str(exc), traceback.format_exc())))
    finally:
        if runner is not None:
            runner.env.close()
        conn.close()


class ShapeServoVectorEnv(VectorEnv):
    """``num_envs`` copies of a ShapeServo env stepped in parallel (module docstring: how and why).

    Args:
        num_envs: number of sub-envs (>= 1).
        object_name: the object (or a full id such as ``"ShapeServo/RigidBox-v1"``).
        max_episode_steps: ``TimeLimit`` of each sub-env (450, as registered).
        main_process_env: step env 0 in the calling process (default) or every env in a worker.
        pin: pin the workers, and the caller while it holds env 0, to cores (see the module docstring).
        spin_s: seconds a waiting side polls before it blocks (0 blocks at once).
        context: multiprocessing start method (``"fork"``, ``"spawn"``, ``"forkserver"``; None: the default).
        **env_kwargs: passed to every sub-env (``gym.make(env_id, **env_kwargs)``); unknown ones raise here.

    Raises:
        TypeError: an argument of the wrong type, or an unknown keyword argument (checked by a probe env
            before any process starts).
        ValueError: an argument with a bad value.

    Autoreset is Gymnasium's next-step mode (``metadata["autoreset_mode"]``): the step after an episode
    ends resets that env and returns its first observation with reward 0. Observations and infos are
    fresh arrays each call, batched as Gymnasium batches them.

    """

    def __init__(
        self,
        num_envs: int = 2,
        *,
        object_name: str = "ElasticCable",
        max_episode_steps: int = MAX_EPISODE_STEPS,
        main_process_env: bool = True,
        pin: bool = True,
        spin_s: float = SPIN_S,
        context: str | None = None,
        **env_kwargs: Any,
    ) -> None:
        num_envs = check_int(num_envs, "num_envs", low=1)
        max_episode_steps = check_int(max_episode_steps, "max_episode_steps", low=1)
        spin_s = check_real(spin_s, "spin_s", low=0.0, high=1.0)
        if context is not None:
            check_choice(context, "context", mp.get_all_start_methods())
        main_process_env = check_bool(main_process_env, "main_process_env")
        pin = check_bool(pin, "pin")
        mode = env_kwargs.pop("autoreset_mode", AutoresetMode.NEXT_STEP)
        if mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.NEXT_STEP.value):
            raise ValueError(
                f"ShapeServoVectorEnv autoresets at the next step only, got autoreset_mode={mode!r}; "
                "gym.make_vec(..., vectorization_mode='sync' or 'async', vector_kwargs={'autoreset_mode': ...}) "
                "gives Gymnasium's vector envs, which have the other modes"
            )
        self.num_envs = num_envs
        self.env_id = resolve_env_id(object_name)
        self.spin_s = spin_s
        self._make_args = (self.env_id, max_episode_steps, dict(env_kwargs))
        self._workers: list[Any] = []
        self._conns: list[Any] = []
        self._waiters: list[PipeWaiter] = []
        self._local: _EnvRunner | None = None
        self._affinity: set[int] | None = None
        self._pending: str | None = None
        self._reset_done = False
        self._broken: str | None = None

        # a probe env checks the kwargs here (unknown ones raise before any process starts) and gives the
        # spaces and the template info of the shared layout: a *step* info (reset with seed 0, one zero step;
        # then closed), since the reset info also carries the episode's goal and is sent whole
        probe = _make_env(*self._make_args)
        probe.reset(seed=0)
        self.single_observation_space = probe.observation_space
        self.single_action_space = probe.action_space
        if self.single_action_space.shape != (6,):
            raise TypeError(f"expected a (6,) action space, got {self.single_action_space}")
        template = probe.step(np.zeros(self.single_action_space.shape, self.single_action_space.dtype))[4]
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.metadata = {**probe.metadata, "autoreset_mode": AutoresetMode.NEXT_STEP}
        self.render_mode = probe.render_mode
        layout = InfoLayout(template, self.num_envs)
        probe.close()

        ctx = mp.get_context(context)
        specs = _Slots.specs(self.single_observation_space, self.num_envs, layout)
        self._buffer = ctx.RawArray("b", buffer_size(specs))
        self._slots = _Slots(self._buffer, self.single_observation_space, self.num_envs, layout)
        cores = sorted(os.sched_getaffinity(0)) if pin and hasattr(os, "sched_getaffinity") else None
        first_worker = 1 if main_process_env else 0
        try:
            for index in range(first_worker, self.num_envs):
                parent, child = ctx.Pipe()
                core = cores[index % len(cores)] if cores else None
                proc = ctx.Process(
                    target=_worker,
                    name=f"ShapeServoVectorEnv-worker-{index}",
                    args=(
                        index,
                        self._make_args,
                        child,
                        parent,
                        self._buffer,
                        template,
                        self.num_envs,
                        core,
                        self.spin_s,
                    ),
                    daemon=True,
                )
                proc.start()
                child.close()
                self._workers.append(proc)
                self._conns.append(parent)
                self._waiters.append(PipeWaiter(parent, self.spin_s))
            if main_process_env:
                self._local = _EnvRunner(_make_env(*self._make_args), 0, self._slots)
                if cores and self._workers:  # nothing to keep apart without workers
                    self._affinity = set(os.sched_getaffinity(0))
                    pin_to_core(0)
            for k, _ in enumerate(self._conns):
                self._receive(k, None)
        except BaseException:
            self.close_extras(terminate=True)
            raise

    # ------------------------------------------------------------------ Gymnasium VectorEnv API
    def reset(self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None):
        """Reset every env: ``seed`` None, an int (env ``i`` gets ``seed + i``) or one per env."""
        self._check_idle("reset")
        if seed is None:
            seeds: list[int | None] = [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"seed must be None, an int or a list of {self.num_envs} seeds, got {seed!r}")
        offset = 0 if self._local is None else 1
        for k in range(len(self._conns)):
            self._send(k, _COMMAND + pickle.dumps(("reset", (seeds[k + offset], options))))
        local = self._local
        replies = self._gather((lambda: local.reset(seeds[0], options)) if local is not None else None)
        self._reset_done = True
        return self._slots.observations(), self._infos(replies)

    def step(self, actions: Any):
        """Step every env with its row of ``actions`` (``(num_envs, 6)``); next-step autoreset."""
        self.step_async(actions)
        return self.step_wait()

    def step_async(self, actions: Any) -> None:
        """Check ``actions`` and start the workers' steps (env 0 steps in :meth:`step_wait`)."""
        self._check_idle("step")
        if not self._reset_done:
            raise RuntimeError("call reset() before step()")
        arr = real_array(actions, "actions", shape=(self.num_envs, ACTION_DIM), finite=False)
        if not np.isfinite(arr).all():
            bad = np.flatnonzero(~np.isfinite(arr).all(axis=1)).tolist()
            raise ValueError(f"actions must be finite; non-finite rows (envs): {bad}")
        self._slots.actions[:] = arr
        for k in range(len(self._conns)):
            self._send(k, _STEP)
        self._pending = "step"

    def step_wait(self, timeout: float | None = None):
        """Step env 0 here, wait for the workers (``timeout`` s, None: forever) and return the batch."""
        if self._pending != "step":
            raise RuntimeError("step_wait() without a pending step_async()")
        self._pending = None
        replies = self._gather(self._local.step if self._local is not None else None, timeout)
        s = self._slots
        return s.observations(), s.rewards.copy(), s.terminations.copy(), s.truncations.copy(), self._infos(replies)

    def call(self, name: str, *args: Any, **kwargs: Any) -> tuple[Any, ...]:
        """``getattr(env, name)(*args, **kwargs)`` in every env (the value itself if not callable)."""
        if name in ("reset", "step", "close"):
            raise ValueError(f"call {name}() on the vector env, not through call()")
        return self._command_all("call", [(name, args, kwargs)] * self.num_envs)

    def get_attr(self, name: str) -> tuple[Any, ...]:
        """The attribute ``name`` of every env (through its wrappers)."""
        return self._command_all("get_attr", [(name,)] * self.num_envs)

    def set_attr(self, name: str, values: Any) -> None:
        """Set ``name`` in every env: one value for all, or a list/tuple of one per env."""
        if not isinstance(values, (list, tuple)):
            values = [values] * self.num_envs
        if len(values) != self.num_envs:
            raise ValueError(f"set_attr needs one value or {self.num_envs} values, got {len(values)}")
        self._command_all("set_attr", [(name, v) for v in values])

    def render(self) -> tuple[Any, ...] | None:
        """The frames of all envs (``render_mode="rgb_array"``), as Gymnasium's vector envs return them."""
        return self.call("render")

    def close_extras(self, timeout: float | None = 5.0, terminate: bool = False) -> None:
        """Stop the workers (``terminate``: at once), close env 0 and restore the caller's CPU affinity."""
        for conn in self._conns:
            if not terminate:
                try:
                    if self._pending is not None and PipeWaiter(conn, 0.0).wait(timeout):
                        conn.recv_bytes()
                    conn.send_bytes(_COMMAND + pickle.dumps(("close", ())))
                except (OSError, EOFError):
                    pass
        for proc in self._workers:
            proc.join(None if terminate else timeout)
            if proc.is_alive():
                proc.terminate()
                proc.join()
        for conn in self._conns:
            conn.close()
        self._workers, self._conns, self._waiters = [], [], []
        if self._local is not None:
            self._local.env.close()
            self._local = None
        if self._affinity is not None:
            os.sched_setaffinity(0, self._affinity)
            self._affinity = None
        self._pending = None

    # ------------------------------------------------------------------ internals
    def _check_idle(self, what: str) -> None:
        if self.closed:
            raise RuntimeError(f"{what}() on a closed ShapeServoVectorEnv")
        if self._broken is not None:
            raise RuntimeError(f"{what}() on a ShapeServoVectorEnv that lost a worker ({self._broken}); close it")
        if self._pending is not None:
            raise RuntimeError(f"{what}() while a step is pending; call step_wait() first")

    def _send(self, k: int, message: bytes) -> None:
        try:
            self._conns[k].send_bytes(message)
        except OSError as exc:
            self._broken = f"worker {k} exited"
            raise RuntimeError(f"ShapeServoVectorEnv worker {k} exited unexpectedly ({exc!r})") from None

    def _receive(self, k: int, timeout: float | None) -> bytes:
        """The reply of worker ``k`` (raises if it timed out, died or reported an error)."""
        conn = self._conns[k]
        try:
            if not self._waiters[k].wait(timeout):
                self._broken = f"worker {k} timed out"
                raise TimeoutError(f"ShapeServoVectorEnv worker {k} did not reply within {timeout} s")
            reply = conn.recv_bytes()
        except (EOFError, OSError) as exc:
            self._broken = f"worker {k} exited"
            raise RuntimeError(f"ShapeServoVectorEnv worker {k} exited unexpectedly ({exc!r})") from None
        if reply[:1] == _ERROR:
            name, message, trace = pickle.loads(reply[1:])
            raise RuntimeError(f"ShapeServoVectorEnv worker {k} raised {name}: {message}\n{trace}")
        return reply

    def _gather(self, local: Any, timeout: float | None = None) -> list[bytes]:
        """Run env 0's part here (``local``), then every worker's reply; errors raise after all replied."""
        replies: list[bytes | None] = []
        errors: list[BaseException] = []
        if local is not None:
            try:
                replies.append(local())
            except Exception as exc:
                errors.append(exc)
                replies.append(None)
        for k in range(len(self._conns)):
            try:
                replies.append(self._receive(k, timeout))
            except TimeoutError:
                raise
            except Exception as exc:
                errors.append(exc)
                replies.append(None)
        if errors:
            raise errors[0]
        return replies  # type: ignore[return-value]

    def _infos(self, replies: list[bytes]) -> dict[str, Any]:
        """The vector info from the replies: straight from the slots when every info fitted the layout."""
        decoded = [(r[:1], pickle.loads(r[1:])) for r in replies]
        if all(tag == _FITS for tag, _ in decoded):
            return self._slots.layout.batch(self._slots.info, [objects for _, objects in decoded])
        infos: dict[str, Any] = {}
        for i, (tag, payload) in enumerate(decoded):
            info = payload if tag == _WHOLE else self._slots.layout.read(self._slots.info, i, payload)
            infos = self._add_info(infos, info, i)
        return infos

    def _command_all(self, name: str, args: list[tuple[Any, ...]]) -> tuple[Any, ...]:
        self._check_idle(name)
        offset = 0 if self._local is None else 1
        for k in range(len(self._conns)):
            self._send(k, _COMMAND + pickle.dumps((name, args[k + offset])))
        local = self._local
        run_local = (lambda: local.command(name, args[0])) if local is not None else None
        return tuple(pickle.loads(r[1:]) for r in self._gather(run_local))

    def __del__(self) -> None:
        if not getattr(self, "closed", True) and sys is not None:
            with contextlib.suppress(Exception):
                self.close(terminate=True)
