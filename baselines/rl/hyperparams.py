"""Hyperparameters of the RL baselines, per algorithm and per environment id (rl-baselines3-zoo style).

Each algorithm has one ``default`` block and one block per object that overrides it (key by key; a
``policy_kwargs`` or ``env_kwargs`` override replaces that whole dictionary). All object blocks are empty
today: nothing has been tuned per object yet, and a value belongs here only once a run has shown it helps.
:func:`get_hyperparams` merges the two and applies command-line overrides on top.

Besides the constructor arguments of the stable-baselines3 class, a block may hold these keys, which
:mod:`baselines.rl.training` consumes itself:

``n_envs``
    parallel training envs (:class:`~baselines.rl.vec_env.ShapeServoSB3VecEnv` when > 1, else ``DummyVecEnv``;
    ``vec_env`` of :func:`~baselines.rl.envs.make_vec_env` picks another).
``normalize``
    ``False``, ``True`` or a dict of :class:`~stable_baselines3.common.vec_env.VecNormalize` keyword
    arguments. ``True`` normalises all three observation keys with running statistics and leaves the
    reward alone (``norm_reward=False``: the dense reward ``-||s - s_d||`` is already of order one, and
    HER's relabelled rewards must stay on the scale of ``compute_reward``). HER is safe with normalised goal
    keys because SB3's off-policy algorithms store the *original* observations in the replay buffer and
    normalise only when sampling, after ``compute_reward`` has been evaluated on the raw relabelled goals.
``env_kwargs``
    keyword arguments for ``gym.make`` (e.g. ``{"reward_type": "sparse"}``). Evaluation always scores the
    policy on the default env, so these change what the agent is trained on, never how it is scored.
    ``terminate_on_success`` is the one that decides whether an agent can learn to *hold* the target (see
    "Training to hold" below).
``noise_type``, ``noise_std``
    exploration noise of TD3: ``"normal"`` or ``"ornstein-uhlenbeck"`` with that standard deviation (in units
    of the normalised action, whose range is [-1, 1]).

The budgets are the project's: 200k environment steps per (algorithm, object, seed) run (:data:`BUDGET`);
450-step episodes (15 s at 30 Hz). Discount 0.98 gives an effective horizon of 50 steps, the order of one coarse
motion.

Training to hold
    The registered env ends an episode at the first success (``terminate_on_success=True``), so an agent
    trained on it never sees what comes after reaching the target, and the RL report (which scores *held*,
    like the controllers) found agents that reach it and drift off again. The goal-conditioned algorithms
    (:data:`HER_ALGOS`: ``sac_her``, ``tqc_her``) therefore train on episodes that go on after the first
    success, ``env_kwargs={"terminate_on_success": False}``: the dense reward ``-||s - s_d||`` then pays for
    staying at the goal for the rest of the 450 steps, the episodes are the evaluation protocol's
    (:data:`baselines.evaluation.EVAL_ENV_KWARGS`), and HER's relabelling stays exact: the stored
    ``terminated`` flags no longer depend on the goal (only a failure, which does not, ends an episode), so a
    transition relabelled with another goal never inherits a termination that belonged to the real one (the
    setting of Fetch and Panda, whose episodes never end on success). This is a choice of principle, not
    yet of a run: no 200k-step run has measured it (issue 15, item 4). ``ppo``, ``sac`` and ``td3`` keep
    the registered env, as in the study of docs/rl.md; ``--set env_kwargs='{"terminate_on_success": false}'``
    (or ``TrainConfig(env_kwargs=...)``) trains them to hold too, and ``{"terminate_on_success": true}`` gives
    the HER algorithms the old episodes back. A run's ``config.json`` records the env kwargs it trained on.
    The training-time evaluation runs the training env, so for these runs it plays full 450-step episodes
    (slower than episodes that stop at a success) and its ``held`` column means what it means in the report.

These blocks are also the rl-baselines3-zoo hyperparameter files of :mod:`baselines.rl.zoo` (generated from
here by ``shapeservo zoo-files``; ``baselines/rl/zoo/<algo>.yml`` in the repository).
"""

from __future__ import annotations

import copy
from typing import Any

from shapeservo_gym import OBJECT_NAMES
from shapeservo_gym.validation import check_choice

#: Keys of a block that are not constructor arguments of the SB3 class.
META_KEYS = ("n_envs", "normalize", "env_kwargs", "noise_type", "noise_std")

#: Env steps per (algorithm, object, seed) run: the project's training budget (``shapeservo train --steps``).
BUDGET = 200_000

#: The goal-conditioned algorithms: an off-policy learner with SB3's ``HerReplayBuffer``.
HER_ALGOS = ("sac_her", "tqc_her")

#: Env kwargs of the goal-conditioned algorithms: episodes go on after the first success ("Training to hold").
HOLD_ENV_KWARGS: dict[str, Any] = {"terminate_on_success": False}

#: HER's relabelling: the "future" strategy with 4 relabelled goals per real one (Andrychowicz et al. 2017).
_HER_BUFFER: dict[str, Any] = {"n_sampled_goal": 4, "goal_selection_strategy": "future"}

_OFF_POLICY_COMMON: dict[str, Any] = {
    "policy": "MultiInputPolicy",
    "n_envs": 1,
    "normalize": True,
    "buffer_size": 200_000,
    "batch_size": 256,
    "learning_starts": 2_000,
    "gamma": 0.98,
    "tau": 0.01,
    # Two gradient steps every 16 env steps (update-to-data ratio 1/8), not SAC's usual 1/1: on this
    # project's 2-core CPU, SAC at 1/1 with 256x256 networks trained at about 50 env steps/s
    # (scripts/train.py), i.e. about 70 minutes per 200k-step run; at 1/8 with 128x128 networks the runs of
    # docs/rl.md took about 10 minutes (their train.json). A choice of the benchmark, stated in docs/rl.md;
    # raise it with --set train_freq=1 gradient_steps=1.
    "train_freq": 16,
    "gradient_steps": 2,
}

HYPERPARAMS: dict[str, dict[str, dict[str, Any]]] = {
    "ppo": {
        "default": {
            "policy": "MultiInputPolicy",
            "n_envs": 4,
            "normalize": True,
            "n_steps": 512,  # per env: rollouts of 2048 transitions with 4 envs
            "batch_size": 128,
            "n_epochs": 10,
            "learning_rate": 3e-4,
            "gamma": 0.98,
            "gae_lambda": 0.95,
            "clip_range": 0.2,
            "ent_coef": 0.0,
            "policy_kwargs": {"net_arch": {"pi": [128, 128], "vf": [128, 128]}, "log_std_init": -0.5},
        },
    },
    "sac": {
        "default": {
            **_OFF_POLICY_COMMON,
            "learning_rate": 3e-4,
            "ent_coef": "auto",
            "policy_kwargs": {"net_arch": [128, 128]},
        },
    },
    "td3": {
        "default": {
            **_OFF_POLICY_COMMON,
            "learning_rate": 1e-3,
            "noise_type": "normal",
            "noise_std": 0.1,
            "policy_kwargs": {"net_arch": [128, 128]},
        },
    },
    "sac_her": {
        "default": {
            **_OFF_POLICY_COMMON,
            "env_kwargs": dict(HOLD_ENV_KWARGS),
            "learning_rate": 3e-4,
            "ent_coef": "auto",
            "replay_buffer_kwargs": dict(_HER_BUFFER),
            "policy_kwargs": {"net_arch": [128, 128]},
        },
    },
    # TQC (sb3-contrib; Kuznetsov et al. 2020): SAC's actor with distributional critics, 2 critics x 25
    # quantiles, the top 2 quantiles per critic dropped from the target (the paper's and sb3-contrib's
    # defaults), with HER; the rest as SAC+HER, so that the two differ by the critic only.
    "tqc_her": {
        "default": {
            **_OFF_POLICY_COMMON,
            "env_kwargs": dict(HOLD_ENV_KWARGS),
            "learning_rate": 3e-4,
            "ent_coef": "auto",
            "top_quantiles_to_drop_per_net": 2,
            "replay_buffer_kwargs": dict(_HER_BUFFER),
            "policy_kwargs": {"net_arch": [128, 128], "n_critics": 2, "n_quantiles": 25},
        },
    },
}

# One block per object and algorithm; empty until a run shows that an object needs something else.
for _algo in HYPERPARAMS:
    for _name in OBJECT_NAMES:
        HYPERPARAMS[_algo].setdefault(_name, {})

#: The algorithms ``scripts/train.py`` can train.
ALGO_NAMES: tuple[str, ...] = tuple(HYPERPARAMS)


def is_her(algo: str) -> bool:
    """Whether ``algo`` learns with SB3's ``HerReplayBuffer`` (one of :data:`HER_ALGOS`)."""
    return check_algo(algo) in HER_ALGOS


def check_algo(algo: str) -> str:
    """Return ``algo`` if it is one of :data:`ALGO_NAMES`.

    Raises:
        TypeError: if ``algo`` is not a str.
        ValueError: if it is not one of :data:`ALGO_NAMES`.
    """
    return check_choice(algo, "algo", ALGO_NAMES)


def get_hyperparams(algo: str, env_id: str, overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    """The merged block for ``algo`` on ``env_id`` (full id or object name), ``overrides`` applied last.

    Returns a fresh deep copy, so callers may change it freely.
    """
    from baselines.rl.envs import object_name

    blocks = HYPERPARAMS[check_algo(algo)]
    merged = copy.deepcopy(blocks["default"])
    merged.update(copy.deepcopy(blocks[object_name(env_id)]))
    merged.update(copy.deepcopy(overrides or {}))
    return merged
