"""Train RLlib's PPO on the ShapeServo ids: a tested recipe (docs/ray.md, "RLlib").

:func:`ppo_config` builds a :class:`ray.rllib.algorithms.ppo.PPOConfig` for one object that works on RLlib's new
API stack, local or with remote env runners::

    from baselines.rl.rllib import ppo_config

    algo = ppo_config("ElasticCable", num_env_runners=2).build_algo()
    result = algo.train()                                  # one iteration
    print(result["env_runners"]["episode_return_mean"])
    algo.stop()

Three things the plain id does not give RLlib, and what the config does about them:

- **The id workers can import.** ``"ShapeServo/ElasticCable-v1"`` is registered when ``shapeservo_gym`` is
  imported, which a remote env runner never does (``NamespaceNotFound: ShapeServo``). The config names the env
  ``"shapeservo_gym:ShapeServo/ElasticCable-v1"`` (:func:`rllib_env_id`): Gymnasium imports the module before it
  looks the id up, in every process.
- **The Dict observation.** RLlib has no default encoder for a ``Dict`` observation space; the env-to-module
  connector :func:`flatten_observations` (RLlib's ``FlattenObservations``) concatenates its keys
  (``achieved_goal``, ``desired_goal``, ``observation``) into one vector before the policy network.
- **The ids' own vector env.** ``vectorize_mode="vector_entry_point"`` (the default) makes each env runner build
  :class:`~shapeservo_gym.vector.ShapeServoVectorEnv` (the ids' ``vector_entry_point``: ``num_envs_per_env_runner``
  envs, ``num_envs - 1`` worker processes) instead of RLlib's synchronous vector env; ``"sync"`` and ``"async"``
  give Gymnasium's. Its worker pinning is off here (``pin=False``): several env runners share a node's cores.

Needs the ``rllib`` extra (RLlib's dependencies; see pyproject.toml for why it is not ``ray[rllib]``).
"""

from __future__ import annotations

from typing import Any

import shapeservo_gym
from shapeservo_gym.validation import check_choice, check_int

#: RLlib's vectorisation modes (``gymnasium.VectorizeMode`` values) that :func:`ppo_config` accepts.
VECTORIZE_MODES = ("vector_entry_point", "sync", "async")


def rllib_env_id(env: str) -> str:
    """``"ElasticCable"`` or ``"ShapeServo/ElasticCable-v1"`` -> ``"shapeservo_gym:ShapeServo/ElasticCable-v1"``.

    The ``module:id`` form makes Gymnasium import ``shapeservo_gym`` (which registers the ids) before it looks the
    id up, so RLlib's remote env runners find it.

    Raises:
        TypeError, ValueError: ``env`` is not an object name or id (:func:`shapeservo_gym.resolve_env_id`).
    """
    return f"shapeservo_gym:{shapeservo_gym.resolve_env_id(env)}"


def flatten_observations(env: Any = None, spaces: Any = None, device: Any = None) -> Any:
    """The env-to-module connector of the ids: RLlib's ``FlattenObservations`` (the Dict observation -> a vector).

    A module-level function (RLlib calls it as ``(env, spaces, device)`` in each env runner), so that the config
    pickles without a lambda.
    """
    from ray.rllib.connectors.env_to_module import FlattenObservations

    return FlattenObservations()


def ppo_config(
    object_name: str,
    *,
    num_env_runners: int = 0,
    num_envs_per_env_runner: int = 2,
    vectorize_mode: str = "vector_entry_point",
    env_kwargs: dict[str, Any] | None = None,
    train_batch_size: int = 2048,
    minibatch_size: int = 256,
    num_epochs: int = 10,
    seed: int | None = 0,
) -> Any:
    """A PPO config (RLlib's new API stack, torch) for the object ``object_name``.

    Args:
        object_name: an object name or env id (``"ElasticCable"``, ``"ShapeServo/ElasticCable-v1"``).
        num_env_runners: remote env runners, one CPU each (0: sample in the driver's env runner).
        num_envs_per_env_runner: envs per env runner (the vector env's ``num_envs``).
        vectorize_mode: ``"vector_entry_point"`` (the ids' :class:`~shapeservo_gym.vector.ShapeServoVectorEnv`),
            ``"sync"`` or ``"async"`` (Gymnasium's).
        env_kwargs: keyword arguments of the env (``gym.make``), e.g. ``{"max_episode_steps": 150}``.
        train_batch_size: env steps per training iteration (per learner).
        minibatch_size: SGD minibatch size.
        num_epochs: passes over each batch.
        seed: RLlib's seed (``debugging(seed=...)``); None: unseeded.

    Returns:
        A ``PPOConfig``; ``.build_algo()`` makes the algorithm (Ray is started if it is not running).

    Raises:
        TypeError, ValueError: an argument is invalid (an unknown object or mode, a count out of range).
        SystemExit: Ray or RLlib's dependencies are not installed (the message names the ``rllib`` extra).
    """
    env = rllib_env_id(object_name)
    num_env_runners = check_int(num_env_runners, "num_env_runners", low=0)
    num_envs_per_env_runner = check_int(num_envs_per_env_runner, "num_envs_per_env_runner", low=1)
    check_choice(vectorize_mode, "vectorize_mode", VECTORIZE_MODES)
    train_batch_size = check_int(train_batch_size, "train_batch_size", low=1)
    minibatch_size = check_int(minibatch_size, "minibatch_size", low=1, high=train_batch_size)
    num_epochs = check_int(num_epochs, "num_epochs", low=1)
    if seed is not None:
        seed = check_int(seed, "seed", low=0)
    env_config = dict(env_kwargs or {})
    if vectorize_mode == "vector_entry_point":
        env_config.setdefault("pin", False)
    import gymnasium as gym

    try:
        from ray.rllib.algorithms.ppo import PPOConfig
    except ModuleNotFoundError as exc:
        raise SystemExit(
            f"the RLlib recipe needs Ray's RLlib and its dependencies (missing: {exc.name!r}); install the 'rllib' "
            "extra: pip install -e \".[rllib]\" (from a checkout) or pip install \"shapeservo-gym[rllib]\""
        ) from None
    config = (
        PPOConfig()
        .environment(env, env_config=env_config)
        .framework("torch")
        .env_runners(
            num_env_runners=num_env_runners,
            num_envs_per_env_runner=num_envs_per_env_runner,
            gym_env_vectorize_mode=gym.VectorizeMode(vectorize_mode),  # the enum: ray 2.50 refuses the lower-case str
            env_to_module_connector=flatten_observations,
        )
        .training(train_batch_size_per_learner=train_batch_size, minibatch_size=minibatch_size, num_epochs=num_epochs)
    )
    if seed is not None:
        config = config.debugging(seed=seed)
    return config


__all__ = ["VECTORIZE_MODES", "flatten_observations", "ppo_config", "rllib_env_id"]
