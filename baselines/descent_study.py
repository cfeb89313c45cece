"""Does a Jacobian point the law downhill? The descent study of the controllers' estimates (issue #11).

The evaluation scores an estimate ``J_hat`` by its relative error ``||J_hat - J||_F / ||J||_F`` against the
quasi-static oracle ``J`` (``env.unwrapped.deformation_jacobian(method="quasi_static")``). Every law ends in
``u = J_hat^+ b``, so what matters to it is whether that motion moves the features toward the goal. The *descent
cosine* of ``J_hat`` at the error ``e1 = s - s_d`` is the cosine between the feature motion the object really makes
under the law's step and the direction to the goal,

    u = -L (J_hat L)^+_damped e1,     ds = J u,     c = -e1 . ds / (||e1|| ||ds||)   (0 when ds = 0),

with ``L = diag(velocity limits)`` and the controllers' damped pseudo-inverse
(:func:`~baselines.controllers.base.damped_pinv_solve`, their default damping; the grasp-closure guard of the box
and the wallet is not modelled). ``c = 1`` when ``J_hat = J`` has full row rank and no damping; ``c > 0`` means the
step reduces ``||e1||`` to first order; ``c < 0`` drives the object away.

:func:`record_episode` runs a controller's episode on a tuning task (full horizon) and reads, every ``every`` steps,
the observation, ``e1``, the oracle's ``J`` and the controller's ``J_hat``. :func:`summarize` scores, on the
*acting* samples of the evaluation episodes (the law running, not exploring, with ``||e1||`` above the success
tolerance), these Jacobians by their descent cosine and relative error:

- ``oracle``: the oracle at the sample itself (the reference);
- ``oracle, N steps old``: the oracle ``N`` steps earlier in the same episode (what
  ``shapeservo tune --oracle-refresh`` gives a law between two refreshes);
- ``estimate``: the controller's own ``J_hat``;
- ``mean J(0)``: the mean oracle ``J`` at the start of the *training* episodes (the construction of
  :mod:`baselines.controllers.jacobian_priors`);
- ``k-NN map``: the mean oracle ``J`` of the ``k`` training samples nearest in the standardised observation
  (features and gripper poses): a state-dependent calibration learned on other tuning tasks.

Training and evaluation episodes run on disjoint tuning seeds; no reporting seed is used.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np

import shapeservo_gym
from baselines.controllers import CONTROLLERS
from baselines.controllers.base import damped_pinv_solve
from baselines.evaluation import EVAL_ENV_KWARGS
from baselines.jobs import map_jobs
from baselines.markdown import md_table
from shapeservo_gym import metrics
from shapeservo_gym.validation import check_choice, check_int, check_real, real_array

__all__ = [
    "DAMPING",
    "descent_cosine",
    "knn_jacobians",
    "lagged_pairs",
    "overview_table",
    "record_episode",
    "run_study",
    "summarize",
    "summary_table",
]

#: The controllers' default relative damping of the pseudo-inverse.
DAMPING = 0.05
#: Oracle ages scored, in samples of ``every`` steps.
LAGS = (1, 2, 4)


def descent_cosine(J_hat: Any, J: Any, e1: Any, limits: Any, damping: float = DAMPING) -> float:
    """``-e1 . J u / (||e1|| ||J u||)`` for the law's step ``u = -L (J_hat L)^+_damped e1`` (0 if ``J u = 0``).

    Args:
        J_hat: the Jacobian the law uses, (n, m).
        J: the true Jacobian, (n, m).
        e1: the feature error ``s - s_d``, (n,), not zero.
        limits: the velocity limits ``L``, (m,), > 0.
        damping: relative damping of the pseudo-inverse, >= 0.

    Raises:
        TypeError, ValueError: a non-finite or mis-shaped input, a zero ``e1``, a limit <= 0, a damping < 0.
    """
    J_hat = real_array(J_hat, "J_hat")
    if J_hat.ndim != 2:
        raise ValueError(f"J_hat must be a matrix, got shape {J_hat.shape}")
    n, m = J_hat.shape
    J = real_array(J, "J", shape=(n, m))
    e1 = real_array(e1, "e1", shape=(n,))
    limits = real_array(limits, "limits", shape=(m,))
    if (limits <= 0).any():
        raise ValueError(f"limits must be > 0, got {limits}")
    damping = check_real(damping, "damping", low=0.0)
    norm_e = float(np.linalg.norm(e1))
    if norm_e == 0.0:
        raise ValueError("e1 is zero: there is no direction to the goal")
    ds = J @ (-limits * damped_pinv_solve(J_hat * limits, e1, damping))
    norm_ds = float(np.linalg.norm(ds))
    return 0.0 if norm_ds == 0.0 else float(-(e1 @ ds) / (norm_e * norm_ds))


def record_episode(job: tuple) -> dict[str, Any]:
    """One controller episode on one task, sampled every ``every`` steps.

    ``job`` is ``(env_id, seed, controller, every)`` or ``(env_id, seed, controller, every, goal_difficulty)``
    (default ``"default"``). Returns the arrays ``obs`` (samples, n + 6), ``e1`` (samples,
    n), ``J`` (the oracle, samples x n x 6; NaN where a probe left the view), ``J_hat`` (the controller's estimate),
    ``acting`` (the law running, not exploring, bool), ``step``, and ``limits``, ``tolerance``, ``env_id``, ``seed``.
    """
    env_id, seed, controller, every, *rest = job
    every = check_int(every, "every", low=1)
    env = gym.make(env_id, **EVAL_ENV_KWARGS, goal_difficulty=rest[0] if rest else "default")
    try:
        obs, _ = env.reset(seed=seed)
        base = env.unwrapped
        policy = CONTROLLERS[controller].from_env(env)
        policy.reset()
        rows: dict[str, list] = {"obs": [], "e1": [], "J": [], "J_hat": [], "acting": [], "step": []}
        start, k, done = np.array([True]), 0, False
        while not done:
            if k % every == 0:
                try:
                    J = base.deformation_jacobian(method="quasi_static")
                except RuntimeError:  # a probe left the view
                    J = np.full((policy.n_features, 6), np.nan)
                e1 = np.asarray(obs["achieved_goal"], np.float64) - np.asarray(obs["desired_goal"], np.float64)
                rows["obs"].append(np.asarray(obs["observation"], np.float64))
                rows["e1"].append(e1)
                rows["J"].append(J)
                rows["J_hat"].append(policy.jacobian)
                rows["acting"].append(
                    bool(k > 0 and not policy.is_exploring and np.linalg.norm(e1) > base.success_tolerance)
                )
                rows["step"].append(k)
            action, _ = policy.predict(obs, episode_start=start, deterministic=True)
            start = np.array([False])
            obs, _, terminated, truncated, _ = env.step(action)
            k += 1
            done = terminated or truncated
        out: dict[str, Any] = {key: np.array(value) for key, value in rows.items()}
        out.update(
            limits=np.asarray(base.velocity_limits, np.float64),
            tolerance=float(base.success_tolerance),
            env_id=env_id,
            seed=seed,
        )
        return out
    finally:
        env.close()


def lagged_pairs(records: Sequence[dict[str, Any]], lag: int) -> list[tuple[int, int, int]]:
    """``(episode, i, i - lag)`` for every acting sample ``i`` with an oracle ``lag`` samples before it."""
    lag = check_int(lag, "lag", low=0)
    return [(r, i, i - lag) for r, rec in enumerate(records) for i in np.flatnonzero(rec["acting"]) if i >= lag]


def knn_jacobians(train: Sequence[dict[str, Any]], queries: np.ndarray, k: int) -> np.ndarray:
    """The mean oracle ``J`` of the ``k`` training samples nearest each query observation (standardised by the
    training samples' mean and standard deviation per component), (queries, n, 6).
    """
    k = check_int(k, "k", low=1)
    X = np.concatenate([rec["obs"] for rec in train])
    Js = np.concatenate([rec["J"] for rec in train])
    keep = np.isfinite(Js).all(axis=(1, 2))
    X, Js = X[keep], Js[keep]
    if len(X) < k:
        raise ValueError(f"k = {k} exceeds the {len(X)} training samples")
    mu, sd = X.mean(axis=0), X.std(axis=0)
    sd = np.where(sd > 0, sd, 1.0)
    Z, Q = (X - mu) / sd, (np.atleast_2d(queries) - mu) / sd
    d2 = ((Q[:, None, :] - Z[None, :, :]) ** 2).sum(axis=-1)
    nearest = np.argsort(d2, axis=1, kind="stable")[:, :k]
    return Js[nearest].mean(axis=1)


def summarize(
    train: Sequence[dict[str, Any]], evaluation: Sequence[dict[str, Any]], every: int, k: int = 5
) -> list[dict[str, Any]]:
    """Per Jacobian source (module doc): the acting samples scored, the median descent cosine, the share of samples
    with a positive one, and the median relative error ``||(J_hat - J) L||_F / ||J L||_F`` (limit-normalised).
    """
    every = check_int(every, "every", low=1)
    limits = evaluation[0]["limits"]
    mean_j0 = np.nanmean(np.stack([rec["J"][0] for rec in train]), axis=0)
    acting = lagged_pairs(evaluation, 0)
    knn = np.zeros((0, *mean_j0.shape))
    if acting:
        queries = np.array([evaluation[r]["obs"][i] for r, i, _ in acting])
        knn = knn_jacobians(train, queries, k)
    sources: list[tuple[str, list[tuple[np.ndarray, int, int]]]] = [
        ("oracle", [(evaluation[r]["J"][j], r, i) for r, i, j in acting]),
        *(
            (
                f"oracle, {lag * every} steps old",
                [(evaluation[r]["J"][j], r, i) for r, i, j in lagged_pairs(evaluation, lag)],
            )
            for lag in LAGS
        ),
        ("estimate", [(evaluation[r]["J_hat"][i], r, i) for r, i, _ in acting]),
        ("mean J(0)", [(mean_j0, r, i) for r, i, _ in acting]),
        (f"{k}-NN map", [(knn[q], r, i) for q, (r, i, _) in enumerate(acting)]),
    ]
    rows = []
    for name, items in sources:
        cos, err = [], []
        for J_hat, r, i in items:
            J, e1 = evaluation[r]["J"][i], evaluation[r]["e1"][i]
            if np.isfinite(J).all() and np.isfinite(J_hat).all():
                cos.append(descent_cosine(J_hat, J, e1, limits))
                err.append(float(metrics.relative_jacobian_error(J_hat * limits, J * limits)))
        rows.append(
            {
                "source": name,
                "samples": len(cos),
                "cosine": float(np.median(cos)) if cos else float("nan"),
                "descending": float(np.mean(np.array(cos) > 0)) if cos else float("nan"),
                "error": float(np.median(err)) if err else float("nan"),
            }
        )
    return rows


def _cell(value: float, fmt: str) -> str:
    return "—" if not np.isfinite(value) else format(value, fmt)


def summary_table(rows: Sequence[dict[str, Any]]) -> str:
    """The Markdown table of :func:`summarize`'s rows (a dash where no sample was scored)."""
    return md_table(
        ["Jacobian", "acting samples", "descent cosine (median)", "descending (cosine > 0)", "relative error (median)"],
        [
            [r["source"], str(r["samples"]), _cell(r["cosine"], "+.2f"), _cell(r["descending"], ".0%"),
             _cell(r["error"], ".2f")]
            for r in rows
        ],
    )  # fmt: skip


def run_study(
    objects: Sequence[str],
    controllers: Sequence[str] = ("FTSMC",),
    train_seeds: Sequence[int] = (),
    eval_seeds: Sequence[int] = (),
    every: int = 15,
    k: int = 5,
    workers: int | None = None,
    progress: bool = False,
    difficulty: str = "default",
) -> dict[tuple[str, str], list[dict[str, Any]]]:
    """Record the episodes (one job each) and :func:`summarize` them per (env id, controller): each controller's
    training episodes build the mean ``J(0)`` and the map scored on its own evaluation episodes; ``difficulty`` is the
    goal difficulty of every episode.

    Raises:
        ValueError: an unknown controller or object, no controller, no training or evaluation seeds, or a seed in
            both.
    """
    if not controllers:
        raise ValueError("the study needs at least one controller")
    for name in controllers:
        check_choice(name, "controller", tuple(CONTROLLERS))
    if not train_seeds or not eval_seeds:
        raise ValueError("the study needs training and evaluation seeds")
    shared = sorted(set(map(int, train_seeds)) & set(map(int, eval_seeds)))
    if shared:
        raise ValueError(f"training and evaluation seeds must be disjoint, both have {shared}")
    env_ids = [shapeservo_gym.resolve_env_id(o) for o in objects]
    check_choice(difficulty, "difficulty", ("default", "hard"))
    jobs = [
        (e, int(s), c, every, difficulty) for e in env_ids for c in controllers for s in (*train_seeds, *eval_seeds)
    ]
    records = map_jobs(record_episode, jobs, workers=workers, progress=progress, desc="descent study")
    out = {}
    train_set = set(int(s) for s in train_seeds)
    for env_id in env_ids:
        for name in controllers:
            mine = [rec for rec, job in zip(records, jobs) if job[0] == env_id and job[2] == name]
            out[env_id, name] = summarize(
                [r for r in mine if r["seed"] in train_set], [r for r in mine if r["seed"] not in train_set], every, k
            )
    return out


def overview_table(results: dict[tuple[str, str], list[dict[str, Any]]], env_id: str) -> str:
    """One row per controller of ``env_id``: its estimate's median cosine and share descending, and the share
    descending of the oldest oracle, the mean ``J(0)`` and the map on the same controller's samples.
    """
    mine = [(name, summary) for (env, name), summary in results.items() if env == env_id]
    rows, picked = [], []
    for name, summary in mine:
        by = {r["source"]: r for r in summary}
        others = [r for r in summary if r["source"] not in ("oracle", "estimate")]
        oldest = [r for r in others if r["source"].startswith("oracle, ")][-1]
        picked = [oldest, by["mean J(0)"], others[-1]]
        est = by["estimate"]
        rows.append([name, str(est["samples"]), _cell(est["cosine"], "+.2f"), _cell(est["descending"], ".0%"),
                     *(_cell(r["descending"], ".0%") for r in picked)])  # fmt: skip
    header = ["controller", "acting samples", "estimate: cosine (median)", "estimate: descending"]
    return md_table(header + [f"{r['source']}: descending" for r in picked], rows)
