"""Demonstration-seeded off-policy RL: an SB3 replay buffer pre-filled from the controllers' Minari datasets.

:func:`prefill_replay_buffer` adds every transition of the datasets, episode by episode and in order, through
the buffer's own ``add`` (as SB3's ``collect_rollouts`` does), so that a ``HerReplayBuffer`` records each
demonstration as a finished episode and relabels its goals like the agent's own episodes. What is stored:

- ``obs`` / ``next_obs``: the raw Dict observations ``o_t`` and ``o_{t+1}`` (SB3 stores raw observations and
  applies ``VecNormalize`` when sampling, so the demonstrations are normalised like the agent's transitions);
- ``action``: ``a_t`` rescaled to [-1, 1] from the action space's bounds (the identity for these envs);
- ``reward``: the dataset's ``r_t = -||s - s_d||`` (the dense reward of the env the data was recorded on);
- ``done``: ``terminated_t or truncated_t``, and ``TimeLimit.truncated`` in the info when only truncated, so
  the buffer's ``timeouts`` bootstrap a cut episode and not a failed one.

The datasets must have been recorded on the env the agent trains on (same observation and action spaces, the
same object): :func:`check_dataset` says which does not match. Failed episodes are kept by default (their
terminations are the failures the agent must learn to avoid).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.buffers import DictReplayBuffer

import shapeservo_gym
from baselines.rl.bc import episode_failed
from shapeservo_gym.validation import check_bool


def _load(datasets: Any) -> list[Any]:
    import minari

    items = [datasets] if isinstance(datasets, str) or not isinstance(datasets, Sequence) else list(datasets)
    if not items:
        raise ValueError("datasets must name at least one dataset")
    return [minari.load_dataset(d) if isinstance(d, str) else d for d in items]


def check_dataset(dataset: Any, buffer: DictReplayBuffer, env_id: str | None = None) -> None:
    """Raise ``ValueError`` unless ``dataset`` fits ``buffer`` (spaces) and, if given, ``env_id`` (object).

    Args:
        dataset: a loaded Minari dataset.
        buffer: the replay buffer to fill.
        env_id: the env the agent trains on (object name or id), or None: not checked.
    """
    did = dataset.spec.dataset_id
    if dataset.observation_space != buffer.observation_space:
        raise ValueError(f"datasets: {did} has observation space {dataset.observation_space}, the buffer "
                         f"{buffer.observation_space}")
    if dataset.action_space != buffer.action_space:
        raise ValueError(f"datasets: {did} has action space {dataset.action_space}, the buffer {buffer.action_space}")
    if env_id is not None:
        spec = dataset.spec.env_spec
        recorded = shapeservo_gym.object_name(spec.id) if spec is not None else None
        if recorded != shapeservo_gym.object_name(env_id):
            raise ValueError(f"datasets: {did} was recorded on {spec.id if spec else 'an unknown env'}, the agent "
                             f"trains on {shapeservo_gym.resolve_env_id(env_id)}")


def _scale(action: np.ndarray, space: spaces.Box) -> np.ndarray:
    low, high = space.low, space.high
    return (2.0 * (action - low) / (high - low) - 1.0).astype(np.float32)


def prefill_replay_buffer(
    buffer: DictReplayBuffer,
    datasets: Any,
    *,
    env_id: str | None = None,
    include_failed: bool = True,
) -> dict[str, Any]:
    """Add every transition of Minari ``datasets`` (ids or loaded datasets) to ``buffer``, episode by episode.

    Args:
        buffer: a ``DictReplayBuffer`` or ``HerReplayBuffer`` with one env (``n_envs == 1``), e.g.
            ``model.replay_buffer`` before ``learn``.
        datasets: dataset ids or loaded datasets.
        env_id: the env the agent trains on; each dataset must have been recorded on the same object.
        include_failed: also add the failed episodes.

    Returns:
        ``{"datasets": [...], "episodes": n, "transitions": N, "failed_episodes": k}`` (what was added).

    Raises:
        TypeError: ``buffer`` is not a ``DictReplayBuffer``.
        ValueError: ``buffer`` has ``n_envs != 1``, too little free room (``buffer_size``), a dataset that does
            not fit (:func:`check_dataset`).
    """
    if not isinstance(buffer, DictReplayBuffer):
        raise TypeError(f"buffer must be a DictReplayBuffer or HerReplayBuffer, got {type(buffer).__name__}")
    if buffer.n_envs != 1:
        raise ValueError(f"buffer must have n_envs == 1 to be pre-filled, got n_envs={buffer.n_envs}")
    include_failed = check_bool(include_failed, "include_failed")
    loaded = _load(datasets)
    for data in loaded:
        check_dataset(data, buffer, env_id)
    episodes = [ep for data in loaded for ep in data.iterate_episodes() if include_failed or not episode_failed(ep)]
    total = sum(len(ep.actions) for ep in episodes)
    if buffer.size() + total > buffer.buffer_size:
        raise ValueError(f"buffer_size {buffer.buffer_size} has room for {buffer.buffer_size - buffer.size()} more "
                         f"transitions, the datasets hold {total}")
    failed = 0
    for ep in episodes:
        failed += episode_failed(ep)
        obs = {k: np.asarray(v) for k, v in ep.observations.items()}
        actions = _scale(np.asarray(ep.actions, dtype=np.float32), buffer.action_space)
        terms, truncs = np.asarray(ep.terminations, bool), np.asarray(ep.truncations, bool)
        if not (terms[-1] or truncs[-1]):
            raise ValueError(f"datasets: episode {ep.id} ends neither terminated nor truncated")
        for t in range(len(actions)):
            done = bool(terms[t] or truncs[t])
            buffer.add(
                {k: v[t][None] for k, v in obs.items()},
                {k: v[t + 1][None] for k, v in obs.items()},
                actions[t][None],
                np.array([ep.rewards[t]], dtype=np.float32),
                np.array([done]),
                [{"TimeLimit.truncated": bool(truncs[t] and not terms[t])}],
            )
    return {"datasets": [d.spec.dataset_id for d in loaded], "episodes": len(episodes), "transitions": int(total),
            "failed_episodes": int(failed)}
