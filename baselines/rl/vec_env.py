"""An SB3 ``VecEnv`` face for the ids' own fast vector env, :class:`~shapeservo_gym.vector.ShapeServoVectorEnv`.

:func:`baselines.rl.envs.make_vec_env` builds :class:`ShapeServoSB3VecEnv` whenever ``n_envs > 1`` (or on
``vec_env="shapeservo"``): the shared-memory vector env with env 0 in the calling process, behind the API
stable-baselines3 expects of a ``DummyVecEnv`` or ``SubprocVecEnv`` of Monitor-wrapped envs.
:func:`ppo_rollout_rate` measures what it buys in PPO's rollout collection.

The vector env autoresets at the *next* step (Gymnasium's ``NEXT_STEP`` mode, its only one) and has no
public way to reset or address a single env, so this module reaches into it through a private subclass,
:class:`_HookedVectorEnv`, which keeps every use of its internals in one place (a change there breaks the
tests of this module, ``tests/rl/test_vec_env.py``, at once).
"""

from __future__ import annotations

import builtins
import contextlib
import pickle
import statistics
import time
import warnings
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvObs, VecEnvStepReturn

from shapeservo_gym import resolve_env_id
from shapeservo_gym.validation import check_bool, check_choice, check_int
from shapeservo_gym.vector import shape_servo_vector_env as _sve
from shapeservo_gym.vector.shape_servo_vector_env import ShapeServoVectorEnv
from shapeservo_gym.vector.workers import SPIN_S

__all__ = [
    "BENCH_KINDS",
    "ReplayVecEnv",
    "ShapeServoSB3VecEnv",
    "paired_ratio",
    "ppo_rollout_rate",
    "ppo_rollout_runs",
    "ppo_step_anatomy",
]

#: The ``vec_env`` kinds :func:`ppo_rollout_rate` compares; ``"replay"`` is :class:`ReplayVecEnv` (no env cost).
BENCH_KINDS = ("shapeservo", "subproc", "dummy", "replay")

# exceptions a worker reports by name that come back as themselves (AttributeError above all: SB3's
# VecEnv.__init__ and has_attr() rely on get_attr raising it); any other one comes back as a RuntimeError
_RERAISED = (AttributeError, TypeError, ValueError, KeyError, IndexError, NotImplementedError)


class _HookedVectorEnv(ShapeServoVectorEnv):
    """:class:`ShapeServoVectorEnv` with the three hooks the SB3 face needs (its only use of private API).

    * ``reset()`` and ``step_wait()`` return the infos as a list of per-env dicts, exactly as each env
      returned them (the types of the values included), instead of Gymnasium's batch of arrays;
    * :meth:`reset_envs` resets some envs (same-step autoreset; it also cancels their pending next-step one);
    * :meth:`command_envs` runs a command (``get_attr``, ``set_attr``, ``call``) in some envs only, and a
      worker's ``AttributeError`` (etc.) comes back as itself.
    """

    def _infos(self, replies: list[bytes]) -> list[dict[str, Any]]:  # type: ignore[override]
        return [self._decode_info(i, reply) for i, reply in enumerate(replies)]

    def _decode_info(self, index: int, reply: bytes) -> dict[str, Any]:
        tag, payload = reply[:1], pickle.loads(reply[1:])
        if tag == _sve._WHOLE:
            return payload
        return self._slots.layout.read(self._slots.info, index, payload)

    def _run_envs(self, what: str, indices: list[int], messages: list[bytes], local: Any) -> dict[int, bytes]:
        """Send ``messages[j]`` to env ``indices[j]`` (env 0, if here: ``local(j)``); the replies by env.

        Every addressed env replies before the first error raises, so the pipes stay in step.
        """
        self._check_idle(what)
        offset = 0 if self._local is None else 1
        for index, message in zip(indices, messages):
            if index >= offset:
                self._send(index - offset, message)
        replies: dict[int, bytes] = {}
        errors: list[BaseException] = []
        for j, index in enumerate(indices):
            if index < offset:
                try:
                    replies[index] = local(j)
                except Exception as exc:
                    errors.append(exc)
        for index in indices:
            if index >= offset:
                try:
                    replies[index] = self._reply(index - offset)
                except Exception as exc:
                    errors.append(exc)
        if errors:
            raise errors[0]
        return replies

    def _reply(self, k: int) -> bytes:
        conn = self._conns[k]
        try:
            self._waiters[k].wait(None)
            reply = conn.recv_bytes()
        except (EOFError, OSError) as exc:
            self._broken = f"worker {k} exited"
            raise RuntimeError(f"ShapeServoVectorEnv worker {k} exited unexpectedly ({exc!r})") from None
        if reply[:1] == _sve._ERROR:
            name, message, trace = pickle.loads(reply[1:])
            kind = getattr(builtins, name, None)
            if isinstance(kind, type) and issubclass(kind, _RERAISED):
                raise kind(f"{message} (in the worker of env {k + (self._local is not None)})")
            raise RuntimeError(f"ShapeServoVectorEnv worker {k} raised {name}: {message}\n{trace}")
        return reply

    def reset_envs(
        self, indices: list[int], seeds: list[int | None], options: list[dict[str, Any] | None]
    ) -> list[dict[str, Any]]:
        """Reset envs ``indices`` (distinct) with their seeds and options; their reset infos, in that order.

        Their first observations are in ``self._slots.obs`` (rows ``indices``) until the next call.
        """
        messages = [
            _sve._COMMAND + pickle.dumps(("reset", (s, o)), pickle.HIGHEST_PROTOCOL) for s, o in zip(seeds, options)
        ]
        local = self._local
        replies = self._run_envs("reset", indices, messages, lambda j: local.reset(seeds[j], options[j]))
        if len(set(indices)) == self.num_envs:
            self._reset_done = True
        return [self._decode_info(i, replies[i]) for i in indices]

    def command_envs(self, indices: list[int], name: str, args: tuple[Any, ...]) -> list[Any]:
        """Command ``name`` (``"get_attr"``, ``"set_attr"`` or ``"call"``) with ``args`` in envs ``indices``."""
        unique = list(dict.fromkeys(indices))
        message = _sve._COMMAND + pickle.dumps((name, args), pickle.HIGHEST_PROTOCOL)
        local = self._local
        replies = self._run_envs(name, unique, [message] * len(unique), lambda j: local.command(name, args))
        results = {i: pickle.loads(reply[1:]) for i, reply in replies.items()}
        return [results[i] for i in indices]

    def observations(self) -> Any:
        """A copy of the shared observations (all rows)."""
        return self._slots.observations()

    def observation_row(self, index: int) -> Any:
        """A copy of env ``index``'s row of the shared observations."""
        obs = self._slots.obs
        return {key: view[index].copy() for key, view in obs.items()} if isinstance(obs, dict) else obs[index].copy()


class _Replay(gym.Env):
    """A stand-in env under each Monitor: it hands back the transition the vector env computed."""

    def __init__(self, observation_space: gym.Space, action_space: gym.Space, spec: Any) -> None:
        self.observation_space, self.action_space, self.spec = observation_space, action_space, spec
        self.transition: tuple[Any, ...] = ()

    def step(self, action: Any) -> tuple[Any, ...]:
        return self.transition

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict]:
        return None, {}


def _monitor_names() -> frozenset[str]:
    """Attributes of SB3's Monitor that a gym.Wrapper lacks (answered by the face's own Monitors)."""
    probe = Monitor(_Replay(gym.spaces.Discrete(1), gym.spaces.Discrete(1), None))
    names = {n for n in vars(probe) if not n.startswith("_") and n != "env"}
    names |= {n for n in dir(Monitor) if not n.startswith("_") and not hasattr(gym.Wrapper, n)}
    return frozenset(names)


def _check_name(value: Any, name: str) -> str:
    if not isinstance(value, str):
        raise TypeError(f"{name} must be a str, got {type(value).__name__} {value!r}")
    return value


def _obs_row(obs: VecEnvObs, index: int) -> Any:
    return {key: value[index].copy() for key, value in obs.items()} if isinstance(obs, dict) else obs[index].copy()


class ShapeServoSB3VecEnv(VecEnv):
    """``n_envs`` Monitor-wrapped ShapeServo envs stepped by a :class:`ShapeServoVectorEnv`, as an SB3 ``VecEnv``.

    Args:
        env_id: an object name or id (``"ElasticCable"``, ``"ShapeServo/ElasticCable-v1"``).
        n_envs: number of envs (>= 1; one runs in the calling process, ``n_envs - 1`` in workers).
        env_kwargs: ``gym.make`` keyword arguments of every env, as for :func:`baselines.rl.envs.make_env`
            (``max_episode_steps`` included; default: the registered 450).
        monitor_dir: write SB3's ``monitor_dir/<rank>.monitor.csv`` per env (None: no files).
        append_monitor: append to those files (a resumed run) instead of overwriting them.
        info_keywords: step-info keys the Monitors copy into ``info["episode"]`` (``make_env``'s default).
        main_process_env, pin, spin_s, context: passed to :class:`ShapeServoVectorEnv` (its docstring).

    Raises:
        TypeError: an argument of the wrong type, or an unknown env keyword argument.
        ValueError: an argument with a bad value (an unknown env id, ``n_envs < 1``, ...).

    The contract is ``DummyVecEnv([make_env(env_id, rank, env_kwargs=...) for rank in range(n_envs)])``'s,
    transition for transition and bit for bit on the same seeds (``tests/rl/test_vec_env.py``):

    * ``reset()`` resets env ``i`` with ``seed(s)``'s ``s + i`` (then no seed) and :meth:`set_options`'s
      options, and returns the batch of first observations (a dict of ``(n_envs, ...)`` arrays per key);
      the reset infos are in ``reset_infos``;
    * ``step_wait()`` returns ``(obs, rewards, dones, infos)``: ``rewards`` float32 (as ``DummyVecEnv``;
      ``SubprocVecEnv`` gives float64), ``dones = terminated | truncated``, ``infos`` a list of the envs'
      own info dicts, plus ``"TimeLimit.truncated"`` (truncated and not terminated) and, where an episode
      ended, Monitor's ``"episode"`` (``r``, ``l``, ``t`` and the ``info_keywords``) and the final
      observation in ``"terminal_observation"``, while ``obs`` already holds the next episode's first one
      and ``reset_infos`` its reset info (same-step autoreset, without a seed);
    * ``get_attr``, ``set_attr``, ``env_method`` and ``env_is_wrapped`` reach the envs through their
      wrappers; ``render()`` tiles ``"rgb_array"`` frames; ``close()`` may be called again.

    How: the vector env steps the envs (env 0 here, the others in workers, results in shared memory);
    when an episode ends, this face at once resets that env (one more round trip to its worker, once
    per episode) so the step returns its first observation, as SB3 wants, and the vector env's own
    next-step autoreset never fires. SB3's ``Monitor`` cannot sit inside the vector env's
    sub-envs (it builds them itself, with no hook for wrappers), so each env's Monitor lives here, in
    the calling process: a real ``Monitor`` around a stand-in env that replays the transitions, so
    ``info["episode"]``, the CSV files and the Monitor's attributes (``get_attr("episode_returns")``,
    ``env_method("get_episode_rewards")``) are exactly those of a Monitor-wrapped env.

    Differences from ``DummyVecEnv`` / ``SubprocVecEnv``:

    * ``set_attr`` sets the attribute where the env's wrappers define it (Gymnasium's
      ``set_wrapper_attr``), so the env sees the new value; they ``setattr`` it on the outer Monitor,
      where the env never reads it;
    * ``env_method("reset" | "step" | "close")`` raises ``ValueError``: use the ``VecEnv``'s own methods;
    * non-finite actions raise ``ValueError``; ``reset()`` while a step is pending raises ``RuntimeError``;
    * ``"terminal_observation"`` has the observation space's key order (the env's own dict has another);
    * with ``pin=True`` (the default) the calling process runs on one core until :meth:`close`.
    """

    def __init__(
        self,
        env_id: str = "ElasticCable",
        n_envs: int = 2,
        *,
        env_kwargs: dict[str, Any] | None = None,
        monitor_dir: str | Path | None = None,
        append_monitor: bool = False,
        info_keywords: tuple[str, ...] = ("is_success",),
        main_process_env: bool = True,
        pin: bool = True,
        spin_s: float = SPIN_S,
        context: str | None = None,
    ) -> None:
        self.closed = True  # until the vector env exists: close() and __del__ have nothing to do
        env_id = resolve_env_id(env_id)
        n_envs = check_int(n_envs, "n_envs", low=1)
        if env_kwargs is not None and not isinstance(env_kwargs, dict):
            raise TypeError(f"env_kwargs must be a dict or None, got {type(env_kwargs).__name__} {env_kwargs!r}")
        if monitor_dir is not None and not isinstance(monitor_dir, (str, Path)):
            raise TypeError(f"monitor_dir must be a str, a Path or None, got {type(monitor_dir).__name__}")
        append_monitor = check_bool(append_monitor, "append_monitor")
        if not isinstance(info_keywords, tuple) or not all(isinstance(k, str) for k in info_keywords):
            raise TypeError(f"info_keywords must be a tuple of str, got {info_keywords!r}")
        kwargs = dict(env_kwargs or {})
        max_steps = kwargs.pop("max_episode_steps", None)
        if max_steps is None:
            max_steps = gym.spec(env_id).max_episode_steps
        max_steps = check_int(max_steps, "max_episode_steps", low=1)
        if "autoreset_mode" in kwargs:
            raise TypeError("env_kwargs has no autoreset_mode here: the face autoresets at the same step, as SB3 does")
        self.env_id = env_id
        self.env_kwargs = {**kwargs, "max_episode_steps": max_steps}
        self._venv = _HookedVectorEnv(
            n_envs,
            object_name=env_id,
            max_episode_steps=max_steps,
            main_process_env=main_process_env,
            pin=pin,
            spin_s=spin_s,
            context=context,
            **kwargs,
        )
        self.closed = False
        try:
            spec = gym.spec(env_id)
            if monitor_dir is not None:
                Path(monitor_dir).mkdir(parents=True, exist_ok=True)
            self._monitors = [
                Monitor(
                    _Replay(self._venv.single_observation_space, self._venv.single_action_space, spec),
                    filename=None if monitor_dir is None else str(Path(monitor_dir) / str(rank)),
                    info_keywords=info_keywords,
                    override_existing=not append_monitor,
                )
                for rank in range(n_envs)
            ]
            self._replays = [m.env for m in self._monitors]
            self._monitor_names = _monitor_names()
            self._wrapper_types: tuple[type, ...] | None = None
            super().__init__(n_envs, self._venv.single_observation_space, self._venv.single_action_space)
            self.metadata = {k: v for k, v in self._venv.metadata.items() if k != "autoreset_mode"}
        except BaseException:
            self.close()
            raise

    # ------------------------------------------------------------------ stepping
    def reset(self) -> VecEnvObs:
        """Reset every env with the pending seeds and options (then forgotten); the first observations."""
        seeds = list(self._seeds)
        options = [o if o else None for o in self._options]
        if all(o is None for o in options):
            obs, infos = self._venv.reset(seed=seeds, options=None)
        else:
            infos = self._venv.reset_envs(list(range(self.num_envs)), seeds, options)
            obs = self._venv.observations()
        for monitor in self._monitors:
            monitor.reset()
        self.reset_infos = list(infos)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        """Start a step with ``actions`` (``(n_envs, 6)``; env 0 steps in :meth:`step_wait`)."""
        self._venv.step_async(actions)

    def step_wait(self) -> VecEnvStepReturn:
        """Finish the step: ``(obs, rewards, dones, infos)``, ended episodes reset at once (class docstring)."""
        obs, rewards, terminated, truncated, infos = self._venv.step_wait()
        for i, info in enumerate(infos):
            term, trunc = bool(terminated[i]), bool(truncated[i])
            self._replays[i].transition = (None, float(rewards[i]), term, trunc, info)
            self._monitors[i].step(None)
            info["TimeLimit.truncated"] = trunc and not term
        dones = terminated | truncated
        ended = np.flatnonzero(dones).tolist()
        if ended:
            for i in ended:
                infos[i]["terminal_observation"] = _obs_row(obs, i)
            none = [None] * len(ended)
            reset_infos = self._venv.reset_envs(ended, none, none)
            for i, reset_info in zip(ended, reset_infos):
                first = self._venv.observation_row(i)
                if isinstance(obs, dict):
                    for key, value in first.items():
                        obs[key][i] = value
                else:
                    obs[i] = first
                self.reset_infos[i] = reset_info
                self._monitors[i].reset()
        return obs, rewards.astype(np.float32), dones, infos

    def close(self) -> None:
        """Stop the workers and close the Monitors' files; a second call does nothing."""
        if self.closed:
            return
        self.closed = True
        self._venv.close()
        for monitor in getattr(self, "_monitors", ()):
            monitor.close()

    # ------------------------------------------------------------------ the envs' attributes
    def _indices(self, indices: VecEnvIndices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        out = [indices] if isinstance(indices, (int, np.integer)) else list(indices)
        for i in out:
            check_int(i, "indices", low=0, high=self.num_envs - 1)
        return [int(i) for i in out]

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """The attribute ``attr_name`` of envs ``indices`` (through their wrappers; Monitor's own here)."""
        _check_name(attr_name, "attr_name")
        targets = self._indices(indices)
        if attr_name in self._monitor_names:
            return [getattr(self._monitors[i], attr_name) for i in targets]
        return self._venv.command_envs(targets, "get_attr", (attr_name,))

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set ``attr_name`` to ``value`` in envs ``indices``, where their wrappers define it (class docstring)."""
        _check_name(attr_name, "attr_name")
        targets = self._indices(indices)
        if attr_name in self._monitor_names:
            for i in targets:
                setattr(self._monitors[i], attr_name, value)
            return
        self._venv.command_envs(targets, "set_attr", (attr_name, value))

    def env_method(self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any):
        """``method_name(*method_args, **method_kwargs)`` in envs ``indices``; their results (a list)."""
        _check_name(method_name, "method_name")
        if method_name in ("reset", "step", "close"):
            raise ValueError(f"method_name {method_name!r}: call {method_name}() on the VecEnv, not through env_method")
        targets = self._indices(indices)
        if method_name in self._monitor_names:
            return [getattr(self._monitors[i], method_name)(*method_args, **method_kwargs) for i in targets]
        return self._venv.command_envs(targets, "call", (method_name, method_args, method_kwargs))

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        """Whether envs ``indices`` are wrapped in ``wrapper_class`` (their Monitor included)."""
        if not isinstance(wrapper_class, type):
            raise TypeError(f"wrapper_class must be a class, got {type(wrapper_class).__name__} {wrapper_class!r}")
        targets = self._indices(indices)
        wrapped = isinstance(self._monitors[0], wrapper_class)
        if not wrapped:
            if self._wrapper_types is None:  # every env is built alike: one probe tells all
                probe = gym.make(self.env_id, **self.env_kwargs)
                types, env = [], probe
                while isinstance(env, gym.Wrapper):
                    types.append(type(env))
                    env = env.env
                probe.close()
                self._wrapper_types = tuple(types)
            wrapped = any(issubclass(t, wrapper_class) for t in self._wrapper_types)
        return [wrapped] * len(targets)

    def get_images(self) -> Sequence[np.ndarray | None]:
        """Every env's ``render()`` frame (``render_mode="rgb_array"``; else a warning and ``None`` each)."""
        if self.render_mode != "rgb_array":
            warnings.warn(
                f"The render mode is {self.render_mode}, but this method assumes it is `rgb_array` to obtain images.",
                stacklevel=2,
            )
            return [None] * self.num_envs
        return self._venv.command_envs(list(range(self.num_envs)), "call", ("render", (), {}))

    def __del__(self) -> None:
        if not getattr(self, "closed", True):
            with contextlib.suppress(Exception):  # e.g. at interpreter shutdown
                self.close()


# ---------------------------------------------------------------------- benchmark
class ReplayVecEnv(VecEnv):
    """A ``VecEnv`` that costs nothing to step: it replays transitions recorded once from a real one.

    At construction it resets ``venv`` (seeded with ``seed``), steps it ``length`` times with seeded random
    actions (``action_space.sample()``), keeps the observations, rewards, dones and infos (terminal
    observations included) and closes it. ``reset()`` returns the recorded first observation and
    ``step_wait()`` the recorded transitions in order, again from the first after the last, whatever the
    actions. So a learner's rollout collection over it costs what the learner's own process spends per step
    (policy inference, ``VecNormalize``, the rollout buffer, callbacks): :func:`ppo_rollout_rate`'s
    ``"replay"`` kind, the share of a rollout that no vector env can remove. A benchmark tool, not an env.

    Raises:
        TypeError, ValueError: ``length`` or ``seed`` is not an int >= 1 (>= 0 for ``seed``).
    """

    def __init__(self, venv: VecEnv, length: int, seed: int = 0) -> None:
        length = check_int(length, "length", low=1)
        seed = check_int(seed, "seed", low=0)
        try:
            venv.seed(seed)
            venv.action_space.seed(seed)
            self._first = venv.reset()
            self._steps: list[VecEnvStepReturn] = []
            for _ in range(length):
                actions = np.stack([venv.action_space.sample() for _ in range(venv.num_envs)])
                self._steps.append(venv.step(actions))
        finally:
            venv.close()
        super().__init__(venv.num_envs, venv.observation_space, venv.action_space)
        self._next = 0

    def reset(self) -> VecEnvObs:
        """The recorded first observation; the replay starts over."""
        self._next = 0
        return self._first

    def step_async(self, actions: np.ndarray) -> None:
        """Ignore the actions (the transitions are recorded)."""

    def step_wait(self) -> VecEnvStepReturn:
        """The next recorded ``(obs, rewards, dones, infos)``, cycling."""
        step = self._steps[self._next]
        self._next = (self._next + 1) % len(self._steps)
        return step

    def close(self) -> None:
        """Nothing to close (the recorded env was closed after recording)."""

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """``render_mode`` is None; any other attribute raises ``AttributeError``."""
        if attr_name == "render_mode":  # asked by VecEnv.__init__: nothing renders
            return [None] * len(self._get_indices(indices))
        raise AttributeError(f"ReplayVecEnv keeps no env attributes ({attr_name!r})")

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Raise ``AttributeError``: there are no envs."""
        raise AttributeError(f"ReplayVecEnv keeps no env attributes ({attr_name!r})")

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any
    ) -> list[Any]:
        """Raise ``AttributeError``: there are no envs."""
        raise AttributeError(f"ReplayVecEnv has no envs to call ({method_name!r})")

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        """False for every env (none is wrapped: there are none)."""
        return [False] * len(self._get_indices(indices))


def _ppo_collector(venv: VecEnv, hp: dict[str, Any], n_envs: int, n_steps: int, seed: int) -> tuple[Any, Any]:
    """A PPO model with the hyperparameters ``hp`` on the seeded ``venv``, ready for ``collect_rollouts``.

    ``n_steps`` per env, one batch and one epoch; returns ``(model, callback)`` (training started, no update).
    """
    from stable_baselines3 import PPO

    from baselines.rl.hyperparams import META_KEYS

    kwargs = {k: v for k, v in hp.items() if k not in META_KEYS}
    kwargs.update(n_steps=n_steps, batch_size=n_envs * n_steps, n_epochs=1)
    venv.seed(seed)
    model = PPO(env=venv, seed=seed, device="cpu", **kwargs)
    _, callback = model._setup_learn(10 * n_envs * n_steps, None)
    callback.on_training_start(locals(), globals())
    return model, callback


def _rollout_rate(env_id: str, kind: str, n_envs: int, n_steps: int, seed: int, warmup_steps: int) -> float:
    """Env steps/s of one timed ``collect_rollouts`` of PPO (project hyperparameters) on a fresh ``kind`` env."""
    from baselines.rl.envs import make_vec_env, normalize_vec_env
    from baselines.rl.hyperparams import get_hyperparams

    hp = get_hyperparams("ppo", env_id)
    normalize, gamma = hp.get("normalize", False), hp.get("gamma", 0.99)
    if kind == "replay":  # the real envs' transitions, recorded before the clock starts
        real = make_vec_env(env_id, n_envs, env_kwargs=hp.get("env_kwargs"), vec_env="dummy")
        venv = ReplayVecEnv(real, warmup_steps + n_steps, seed)
        if normalize:
            venv = normalize_vec_env(venv, normalize, gamma)
    else:
        venv = make_vec_env(
            env_id, n_envs, env_kwargs=hp.get("env_kwargs"), vec_env=kind, normalize=normalize, gamma=gamma
        )
    try:
        model, callback = _ppo_collector(venv, hp, n_envs, n_steps, seed)
        if warmup_steps:
            model.collect_rollouts(model.env, callback, model.rollout_buffer, n_rollout_steps=warmup_steps)
        start = time.perf_counter()
        model.collect_rollouts(model.env, callback, model.rollout_buffer, n_rollout_steps=n_steps)
        elapsed = time.perf_counter() - start
    finally:
        venv.close()
    return n_envs * n_steps / elapsed


def ppo_rollout_runs(
    env_id: str = "ElasticCable",
    vec_env: str | Iterable[str] = BENCH_KINDS,
    n_envs: int = 2,
    n_steps: int = 512,
    repeats: int = 5,
    *,
    seed: int = 0,
    warmup_steps: int = 16,
    torch_threads: int | None = 1,
) -> dict[str, list[float]]:
    """Env steps per second of PPO's rollout collection, per ``vec_env`` kind: every repeat's, in order.

    Each measurement builds the envs with :func:`baselines.rl.envs.make_vec_env` (``VecNormalize`` as the
    hyperparameters say) and a PPO model with the project's hyperparameters (``n_steps`` per env), runs
    ``warmup_steps`` steps of ``collect_rollouts``, then times one ``collect_rollouts`` of ``n_steps`` steps
    per env (policy inference, env steps, the rollout buffer; no gradient update, no env construction),
    and closes the envs, so no kind's workers or CPU pinning outlive its own measurement. The kinds take
    turns, in reversed order every other repeat, so repeat ``r`` of two kinds adjacent in ``vec_env`` ran
    one just after the other: their ratio, repeat by repeat, does not see the host's speed drift between
    repeats. ``"replay"`` (:class:`ReplayVecEnv`) steps no env while timed: its rate is that of the learner's
    own work per step, the ceiling of every vector env.

    Args:
        env_id: an object name or id.
        vec_env: one kind or several, from :data:`BENCH_KINDS`.
        n_envs: parallel envs (>= 1).
        n_steps: timed steps per env (>= 1).
        repeats: measurements per kind (>= 1).
        seed: seed of the envs and the model.
        warmup_steps: untimed steps per env before each measurement (>= 0).
        torch_threads: ``torch.set_num_threads`` meanwhile (None: unchanged); 1 is training's default.

    Returns:
        ``{kind: [env steps per second of repeat 0, 1, ...]}`` (``n_envs`` steps per vector step).

    Raises:
        TypeError: an argument of the wrong type.
        ValueError: an argument with a bad value (an unknown kind, a count out of range).
    """
    import torch

    env_id = resolve_env_id(env_id)
    kinds = (vec_env,) if isinstance(vec_env, str) else tuple(vec_env)
    if not kinds:
        raise ValueError("vec_env must name at least one kind")
    for kind in kinds:
        check_choice(kind, "vec_env", BENCH_KINDS)
    n_envs = check_int(n_envs, "n_envs", low=1)
    n_steps = check_int(n_steps, "n_steps", low=1)
    repeats = check_int(repeats, "repeats", low=1)
    seed = check_int(seed, "seed", low=0)
    warmup_steps = check_int(warmup_steps, "warmup_steps", low=0)
    if torch_threads is not None:
        torch_threads = check_int(torch_threads, "torch_threads", low=1)
    threads = torch.get_num_threads()
    rates: dict[str, list[float]] = {kind: [] for kind in kinds}
    try:
        if torch_threads is not None:
            torch.set_num_threads(torch_threads)
        for r in range(repeats):
            for kind in kinds if r % 2 == 0 else kinds[::-1]:
                rates[kind].append(_rollout_rate(env_id, kind, n_envs, n_steps, seed, warmup_steps))
    finally:
        torch.set_num_threads(threads)
    return rates


def ppo_rollout_rate(
    env_id: str = "ElasticCable",
    vec_env: str | Iterable[str] = BENCH_KINDS,
    n_envs: int = 2,
    n_steps: int = 512,
    repeats: int = 5,
    *,
    seed: int = 0,
    warmup_steps: int = 16,
    torch_threads: int | None = 1,
) -> dict[str, float]:
    """:func:`ppo_rollout_runs`'s median per kind: ``{kind: median env steps per second}`` (same arguments)."""
    runs = ppo_rollout_runs(
        env_id, vec_env, n_envs, n_steps, repeats, seed=seed, warmup_steps=warmup_steps, torch_threads=torch_threads
    )
    return {kind: statistics.median(values) for kind, values in runs.items()}


def paired_ratio(runs: dict[str, list[float]], kind: str, reference: str) -> float:
    """The median over the repeats of ``runs[kind][r] / runs[reference][r]`` (:func:`ppo_rollout_runs`'s runs).

    Raises:
        KeyError: a kind that ``runs`` lacks.
        ValueError: the two kinds have different numbers of repeats, or none.
    """
    a, b = runs[kind], runs[reference]
    if len(a) != len(b) or not a:
        raise ValueError(
            f"{kind!r} and {reference!r} need the same number of repeats (>= 1), got {len(a)} and {len(b)}"
        )
    return statistics.median(x / y for x, y in zip(a, b))


def _timed_local_step(venv: ShapeServoSB3VecEnv) -> list[float]:
    """Time every step of env 0 (the one in this process) of ``venv``; the list the times go to (s)."""
    local = venv._venv._local
    if local is None:
        raise ValueError("the vector env has no env in this process")
    times: list[float] = []
    step = local.step

    def timed() -> bytes:
        t0 = time.perf_counter()
        reply = step()
        times.append(time.perf_counter() - t0)
        return reply

    local.step = timed
    return times


def _anatomy_once(env_id: str, n_steps: int, seed: int, warmup_steps: int) -> dict[str, float]:
    from baselines.rl.envs import make_vec_env
    from baselines.rl.hyperparams import get_hyperparams

    hp = get_hyperparams("ppo", env_id)
    venv = make_vec_env(env_id, 2, env_kwargs=hp.get("env_kwargs"), vec_env="shapeservo",
                        normalize=hp.get("normalize", False), gamma=hp.get("gamma", 0.99))
    face = venv.venv if hasattr(venv, "venv") else venv
    times, actions = _timed_local_step(face), []
    step_async = face.step_async

    def recorded(a: np.ndarray) -> None:
        actions.append(np.array(a))
        step_async(a)

    face.step_async = recorded
    try:
        model, callback = _ppo_collector(venv, hp, 2, n_steps, seed)
        model.collect_rollouts(model.env, callback, model.rollout_buffer, n_rollout_steps=warmup_steps)
        times.clear()
        actions.clear()
        model.collect_rollouts(model.env, callback, model.rollout_buffer, n_rollout_steps=n_steps)
        in_ppo = statistics.median(times)
    finally:
        venv.close()
    loop = ShapeServoSB3VecEnv(env_id, 2, env_kwargs=hp.get("env_kwargs"))
    try:
        loop_times = _timed_local_step(loop)
        loop.seed(seed)
        loop.reset()
        for a in actions[:warmup_steps]:
            loop.step(a)
        loop_times.clear()
        t0 = time.perf_counter()
        for a in actions:
            loop.step(a)
        loop_step = (time.perf_counter() - t0) / (2 * len(actions))
    finally:
        loop.close()
    return {"env0_in_ppo_us": 1e6 * in_ppo, "env0_in_loop_us": 1e6 * statistics.median(loop_times),
            "loop_us_per_env_step": 1e6 * loop_step}


def ppo_step_anatomy(
    env_id: str = "ElasticCable", n_steps: int = 512, repeats: int = 3, *, seed: int = 0, warmup_steps: int = 16
) -> dict[str, float]:
    """Where the SB3 face's env part of PPO's rollouts goes: env 0's own step beside PPO's work and without it.

    Each repeat times PPO's ``collect_rollouts`` (2 envs through :class:`ShapeServoSB3VecEnv`, the project's
    hyperparameters, ``n_steps`` per env after ``warmup_steps``) and records its actions, then replays those
    actions through a fresh face in a plain loop. Env 0 steps in the calling process in both, so its step
    time (``env0_in_ppo_us`` against ``env0_in_loop_us``, medians over the steps) tells how much the
    learner's work in the same process (inference, ``VecNormalize``, the rollout buffer) slows it;
    ``loop_us_per_env_step`` is the face's whole step in the loop, per env step. Medians over ``repeats``.
    """
    import torch

    env_id = resolve_env_id(env_id)
    n_steps = check_int(n_steps, "n_steps", low=1)
    repeats = check_int(repeats, "repeats", low=1)
    seed = check_int(seed, "seed", low=0)
    warmup_steps = check_int(warmup_steps, "warmup_steps", low=1)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        runs = [_anatomy_once(env_id, n_steps, seed, warmup_steps) for _ in range(repeats)]
    finally:
        torch.set_num_threads(threads)
    return {key: statistics.median(r[key] for r in runs) for key in runs[0]}
