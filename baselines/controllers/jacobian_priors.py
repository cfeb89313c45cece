"""Prior Jacobians ``J(0)`` per object and feature set, measured offline on the tuning tasks.

Algorithm 1 line 2 of the paper measures ``J(0)`` online with exploratory strokes of the grippers (what
:class:`~baselines.controllers.base.ShapeServoController` does by default). A *prior* is the alternative a lab
would call a calibration: measured once, before any task it is used on, from the simulator's quasi-static
Jacobian at the start of the object's tuning tasks,

    J_prior = (1 / N) sum_i J_qs(x0_i),   i over the tasks PRIOR_SEEDS (2000-2047),

with ``J_qs = env.unwrapped.deformation_jacobian(method="quasi_static")`` (features per SI unit of gripper
displacement, (n, 6)) right after ``env.reset(seed=i)``. Beside it the table keeps how far a task's own Jacobian
lies from that mean, the *block covariance* (6, 6)

    C_prior = (1 / n) sum_f cov_i(J_qs(x0_i)[f, :]),   cov_i with 1 / (N - 1),

the covariance over the tasks of one feature row, averaged over the n rows: the prior's ``P(0)`` for a Kalman
filter whose state covariance is ``I_n kron P`` (:class:`~baselines.controllers.estimators.KalmanEstimator`, so
:class:`~baselines.controllers.LKF` starts from it, ``LKF.initial_covariance``).

The table is data: ``python scripts/make_jacobian_priors.py`` writes it to ``jacobian_priors.json`` beside this
module, with the seeds it was measured on; nothing in it comes
from a reporting task (seeds 1000+). At run time a policy built with
``from_env(env, jacobian_prior=True)`` starts from the entry of its env's object and feature set and skips the
exploration; it reads only observations afterwards, like every controller. It is not an oracle: the oracles read
the simulator during the episode, the prior never does.

Why (``docs/design_notes.md``, "A prior Jacobian for J(0)"): on the cable the exploration's ``J(0)`` is as far from
the quasi-static Jacobian as that Jacobian's own size, for every stroke pattern tried, while the mean of the
quasi-static Jacobian over other tasks of the same object is much nearer to each task's own.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "PRIOR_FEATURE_SETS",
    "PRIOR_SEEDS",
    "PRIORS_FILE",
    "has_prior",
    "measure_prior",
    "measure_prior_stats",
    "prior_covariance",
    "prior_jacobian",
    "read_priors",
    "write_priors",
]

#: The tuning tasks a prior is the mean over (``range(2000, 2048)``): the first half of the tuning tasks 2000-2095,
#: so that the second half and every later tuning task check it on tasks it has not seen.
PRIOR_SEEDS = range(2000, 2048)
#: The feature sets of the committed table: those the priors were chosen and checked on (the paper's moments and the
#: reflection-aware variant of the evaluation). With another set an object's ``jacobian_prior`` entry explores.
PRIOR_FEATURE_SETS = ("moments", "moments_reflection")
#: The committed table (``scripts/make_jacobian_priors.py``).
PRIORS_FILE = Path(__file__).with_name("jacobian_priors.json")


def _start_jacobians(
    env_id: str, seeds: Iterable[int], features: str, env_kwargs: Mapping | None
) -> tuple[np.ndarray, np.ndarray]:
    """``(sum of J_qs, stacked J_qs (N, n, 6))`` at the start of the tasks ``seeds`` (tuning tasks only).

    The sum is accumulated in seed order, so the mean is the committed table's bit for bit (``stack.sum(0)`` sums
    pairwise and rounds differently).
    """
    import gymnasium as gym

    from baselines.evaluation import TUNING_SEED_BASE

    seeds = [int(s) for s in seeds]
    if not seeds:
        raise ValueError("seeds must name at least one tuning task")
    if min(seeds) < TUNING_SEED_BASE:
        raise ValueError(f"a prior is measured on tuning tasks only (seeds >= {TUNING_SEED_BASE}), got {min(seeds)}")
    env = gym.make(env_id, features=features, **dict(env_kwargs or {}))
    try:
        total, stack = None, []
        for seed in seeds:
            env.reset(seed=seed)
            J = np.asarray(env.unwrapped.deformation_jacobian(method="quasi_static"), dtype=np.float64)
            if not np.isfinite(J).all():
                raise ValueError(f"the quasi-static Jacobian of {env_id} at seed {seed} is not finite")
            total = J.copy() if total is None else total + J
            stack.append(J)
    finally:
        env.close()
    return total, np.asarray(stack)


def measure_prior(
    env_id: str, seeds: Iterable[int] = PRIOR_SEEDS, *, features: str = "moments", env_kwargs: Mapping | None = None
) -> np.ndarray:
    """The mean quasi-static Jacobian (n, 6) at the start of the tasks ``seeds`` of ``env_id`` (module docstring).

    Raises:
        ValueError: ``seeds`` is empty or holds a reporting seed (below 2000), or a Jacobian is not finite.
    """
    total, stack = _start_jacobians(env_id, seeds, features, env_kwargs)
    return total / len(stack)


def measure_prior_stats(
    env_id: str, seeds: Iterable[int] = PRIOR_SEEDS, *, features: str = "moments", env_kwargs: Mapping | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """``(J_prior (n, 6), C_prior (6, 6))``: :func:`measure_prior` and the block covariance (module docstring).

    Raises:
        ValueError: as :func:`measure_prior`, and for fewer than two seeds (no spread to measure).
    """
    total, stack = _start_jacobians(env_id, seeds, features, env_kwargs)
    if len(stack) < 2:
        raise ValueError(f"a prior covariance needs at least two tuning tasks, got {len(stack)}")
    mean = total / len(stack)
    dev = stack - mean  # (N, n, 6)
    block = np.einsum("tfa,tfb->ab", dev, dev) / ((len(stack) - 1) * stack.shape[1])
    return mean, 0.5 * (block + block.T)


def write_priors(
    table: Mapping[str, Mapping[str, Any]], seeds: Iterable[int], path: Path = PRIORS_FILE
) -> None:
    """Write ``{object: {feature set: J or (J, C)}}`` with the ``seeds`` it was measured on as JSON (exact floats).

    ``J`` (n, 6) is the prior, ``C`` (6, 6) its block covariance (:func:`measure_prior_stats`); an entry given as
    ``J`` alone has no covariance (:func:`prior_covariance` then raises). Each entry keeps the feature set's
    parameters (its defaults, :func:`~shapeservo_gym.feature_sets.make_feature_set`): a prior holds for the set as
    measured, not for the same set with other parameters.
    """
    from shapeservo_gym.feature_sets import make_feature_set

    def entry(fs: str, value: Any) -> dict[str, Any]:
        J, C = value if isinstance(value, tuple) else (value, None)
        out: dict[str, Any] = {"params": make_feature_set(fs).params, "jacobian": np.asarray(J, np.float64).tolist()}
        if C is not None:
            out["block_covariance"] = np.asarray(C, dtype=np.float64).tolist()
        return out

    seeds = [int(s) for s in seeds]
    doc: dict[str, Any] = {
        "seeds": seeds,
        "method": "mean of deformation_jacobian(method='quasi_static') after reset(seed), SI units; "
        "block_covariance: the covariance over the seeds of a feature row, averaged over the rows",
        "priors": {obj: {fs: entry(fs, value) for fs, value in sets.items()} for obj, sets in table.items()},
    }
    Path(path).write_text(json.dumps(doc, indent=1) + "\n")


def read_priors(path: Path = PRIORS_FILE) -> dict[str, Any]:
    """The table as written by :func:`write_priors` (``{"seeds", "method", "priors"}``)."""
    return json.loads(Path(path).read_text())


def _entry(object_name: str | None, features: str, params: Mapping | None, path: Path) -> dict | None:
    entry = read_priors(path)["priors"].get(object_name, {}).get(features)
    if entry is None or (params is not None and json.loads(json.dumps(dict(params))) != entry["params"]):
        return None
    return entry


def has_prior(object_name: str | None, features: str, params: Mapping | None = None, path: Path = PRIORS_FILE) -> bool:
    """Whether the table has a prior for ``object_name`` with the feature set ``features`` (and ``params``)."""
    return _entry(object_name, features, params, path) is not None


def _entry_or_raise(object_name: str | None, features: str, params: Mapping | None, path: Path) -> dict:
    entry = _entry(object_name, features, params, path)
    if entry is None:
        priors = read_priors(path)["priors"]
        have = sorted(f"{o}/{f} {e['params']}" for o, sets in priors.items() for f, e in sets.items())
        raise ValueError(
            f"no prior Jacobian for object {object_name!r} with features {features!r}"
            + ("" if params is None else f" and feature parameters {dict(params)}")
            + f" in {Path(path).name} (it has {', '.join(have)}); run scripts/make_jacobian_priors.py"
        )
    return entry


def prior_jacobian(
    object_name: str | None, features: str, params: Mapping | None = None, path: Path = PRIORS_FILE
) -> np.ndarray:
    """The prior ``J(0)`` (n, 6) of ``object_name`` with the feature set ``features``.

    ``params`` (None: any): the feature set's parameters, which must equal those the prior was measured with.

    Raises:
        ValueError: the table has no entry for that object, feature set and parameters (the message lists
            what it has).
    """
    return np.asarray(_entry_or_raise(object_name, features, params, path)["jacobian"], dtype=np.float64)


def prior_covariance(
    object_name: str | None, features: str, params: Mapping | None = None, path: Path = PRIORS_FILE
) -> np.ndarray:
    """The prior's block covariance ``C_prior`` (6, 6) (module docstring), as :func:`prior_jacobian` finds it.

    Raises:
        ValueError: no entry (as :func:`prior_jacobian`), or an entry written without a covariance.
    """
    entry = _entry_or_raise(object_name, features, params, path)
    if "block_covariance" not in entry:
        raise ValueError(
            f"the prior of {object_name!r} with features {features!r} in {Path(path).name} has no block covariance; "
            "run scripts/make_jacobian_priors.py"
        )
    return np.asarray(entry["block_covariance"], dtype=np.float64)
