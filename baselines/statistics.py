"""Paired comparisons of policies on the same tasks, and the paper's claims judged from them (SPEC section 10).

Every policy of an evaluation runs on the same tasks (object, goal difficulty, feature set, seed), so two
policies are compared **paired**: per task the difference ``d_i = x_a,i - x_b,i`` of a metric, then the mean
difference and its 95% confidence interval by the percentile bootstrap over tasks (``n_boot`` resamples of
the task indices with replacement, seeded, so the same data give the same interval). NumPy only.

Metrics with an undefined value on some tasks (``t_d`` or ``t_s`` of an episode that never decays or
settles: None or NaN in the rows) are paired over the tasks where **both** policies have a value; the
number of pairs is reported. A rate (``held``: 0 or 1 per task) is paired like any metric, and its mean
difference is the difference of the two rates.

:func:`claim_verdicts` turns the intervals into the words *supported*, *refuted* or *cannot separate* by
the rules in :data:`CLAIM_RULES`, for the paper's four claims (FTSMC fastest, LSMC second, RLS ~ LKF,
finite-time settling of FTSMC against LSMC).
"""

from __future__ import annotations

import math
import statistics as _stdlib_statistics
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from shapeservo_gym.validation import check_int, check_real, real_array

__all__ = [
    "CLAIM_RULES",
    "COMPARED_METRICS",
    "DEFAULT_N_BOOT",
    "EQUIVALENCE_MARGIN",
    "TASK_KEYS",
    "ClaimVerdict",
    "PairedDifference",
    "bootstrap_mean_ci",
    "claim_verdicts",
    "compare_policies",
    "paired_difference",
    "paired_values",
    "wilson_interval",
]

DEFAULT_N_BOOT = 10_000
#: What identifies a task in the rows of an evaluation (one row per task and policy).
TASK_KEYS = ("difficulty", "features", "env_id", "seed")
#: The metrics compared between policies; lower is better for all but ``held`` (a rate).
COMPARED_METRICS = ("held", "IAE", "t_d", "t_s")
#: "RLS ~ LKF": a resolved difference smaller than this share of the two policies' mean is "small".
EQUIVALENCE_MARGIN = 0.10

SUPPORTED, REFUTED, CANNOT_SEPARATE = "supported", "refuted", "cannot separate"

#: The rules of :func:`claim_verdicts`, quoted in the report. "A < B" means: the 95% CI of the paired
#: difference A - B lies below 0 (A lower, i.e. faster); "A > B": above 0.
CLAIM_RULES = {
    "FTSMC fastest": (
        "supported if FTSMC < X on both IAE and t_d for every other controller X; refuted if FTSMC > X on IAE "
        "or t_d for some X; otherwise cannot separate."
    ),
    "LSMC second": (
        "supported if LSMC < RLS and LSMC < LKF on both IAE and t_d and LSMC is not < FTSMC on both; refuted if "
        "LSMC > RLS or LSMC > LKF on IAE or t_d, or LSMC < FTSMC on both (LSMC first); otherwise cannot separate."
    ),
    "RLS ~ LKF": (
        "per metric (IAE, t_d): cannot separate if the CI of RLS - LKF contains 0; supported if it excludes 0 "
        f"but the mean difference is under {EQUIVALENCE_MARGIN:.0%} of the two policies' mean (a resolved, small "
        "difference); refuted otherwise. The claim takes the worse of the two metrics' words "
        "(refuted > cannot separate > supported)."
    ),
    "finite-time settling": (
        "FTSMC's t_s against LSMC's, paired over the tasks where both settle: supported if FTSMC < LSMC, refuted "
        "if FTSMC > LSMC, otherwise cannot separate."
    ),
}


@dataclass(frozen=True)
class PairedDifference:
    """Mean of the paired differences ``a - b`` and its bootstrap CI (NaN when no pair exists)."""

    mean: float
    low: float
    high: float
    n: int  #: pairs used (tasks where both values are defined)
    n_total: int  #: tasks paired before dropping the undefined ones
    confidence: float = 0.95

    @property
    def below(self) -> bool:
        """The whole CI is below 0 (``a`` lower than ``b``)."""
        return self.n > 0 and self.high < 0.0

    @property
    def above(self) -> bool:
        """The whole CI is above 0 (``a`` higher than ``b``)."""
        return self.n > 0 and self.low > 0.0

    @property
    def contains_zero(self) -> bool:
        """Neither :attr:`below` nor :attr:`above` (also true without pairs)."""
        return not (self.below or self.above)

    def text(self, fmt: str = "{:+.3g}") -> str:
        """``"+0.12 [+0.05, +0.20] (n=28)"``."""
        if self.n == 0:
            return f"— (n=0/{self.n_total})"
        n = f"n={self.n}" if self.n == self.n_total else f"n={self.n}/{self.n_total}"
        return f"{fmt.format(self.mean)} [{fmt.format(self.low)}, {fmt.format(self.high)}] ({n})"


def wilson_interval(successes: int, trials: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a rate ``k / n`` (a held rate over ``n`` tasks).

    With ``p = k / n`` and ``z`` the standard normal quantile at ``(1 + confidence) / 2`` (1.96 at 95%)::

        centre = (p + z^2 / 2n) / (1 + z^2 / n)
        half   = z sqrt(p (1 - p) / n + z^2 / 4n^2) / (1 + z^2 / n)

    ``[centre - half, centre + half]``, which stays inside ``[0, 1]`` and, unlike ``p +- z sqrt(p(1-p)/n)``, does
    not shrink to zero width at ``k = 0`` or ``k = n`` (there the bounds are ``0`` and ``z^2 / (n + z^2)``, and
    ``n / (n + z^2)`` and ``1``).

    Raises:
        TypeError: if ``successes`` or ``trials`` is not an int, or ``confidence`` not a real number.
        ValueError: if ``trials < 1``, ``successes`` is not in ``[0, trials]`` or ``confidence`` not in (0, 1).
    """
    n = check_int(trials, "trials", low=1)
    k = check_int(successes, "successes", low=0, high=n)
    confidence = check_real(confidence, "confidence", low=0.0, high=1.0, low_open=True, high_open=True)
    z = _stdlib_statistics.NormalDist().inv_cdf(0.5 + confidence / 2.0)
    p, z2 = k / n, z * z
    denom = 1.0 + z2 / n
    centre = (p + z2 / (2 * n)) / denom
    half = z * math.sqrt(p * (1.0 - p) / n + z2 / (4 * n * n)) / denom
    low = 0.0 if k == 0 else max(0.0, centre - half)
    high = 1.0 if k == n else min(1.0, centre + half)
    return low, high


def _undefined_as_nan(values: Any) -> list[Any]:
    """The per-task values with None as NaN and a bool (a 0/1 rate such as ``held``) as 0.0 / 1.0.

    Everything else is left for :func:`~shapeservo_gym.validation.real_array` to check.
    """
    return [
        math.nan if v is None else float(v) if isinstance(v, (bool, np.bool_)) else v
        for v in np.ravel(np.asarray(values, dtype=object))
    ]


def bootstrap_mean_ci(
    d: Any, *, n_boot: int = DEFAULT_N_BOOT, confidence: float = 0.95, seed: int = 0
) -> tuple[float, float]:
    """Percentile bootstrap CI of the mean of ``d`` (finite values, at least one).

    ``n_boot`` resamples of ``len(d)`` indices drawn with replacement by ``np.random.default_rng(seed)``;
    the CI is the ``(1 - confidence) / 2`` and ``(1 + confidence) / 2`` quantiles of the resampled means.
    Constant ``d`` gives the degenerate interval at that constant; for a large sample it approaches
    ``mean +- z sd / sqrt(n)`` (z = 1.96 at 95%).

    Args:
        d: The values (real numbers, finite, at least one; flattened).
        n_boot: Resamples, an int >= 1.
        confidence: The interval's level, in (0, 1).
        seed: Seed of ``np.random.default_rng``.

    Returns:
        ``(low, high)``.

    Raises:
        TypeError: if ``d`` is not real numbers (bools included), ``n_boot`` not an int or ``confidence``
            not a real number.
        ValueError: if ``d`` is empty or not finite, or ``n_boot`` or ``confidence`` is out of range.
    """
    x = real_array(d, "d").reshape(-1)
    if x.size == 0:
        raise ValueError("d must be a non-empty array of finite values")
    n_boot = check_int(n_boot, "n_boot", low=1)
    confidence = check_real(confidence, "confidence", low=0.0, high=1.0, low_open=True, high_open=True)
    rng = np.random.default_rng(seed)
    means = np.empty(n_boot)
    chunk = max(1, 2_000_000 // x.size)  # bound the (chunk, n) index matrix to ~16 MB
    for start in range(0, n_boot, chunk):
        stop = min(n_boot, start + chunk)
        idx = rng.integers(0, x.size, size=(stop - start, x.size))
        means[start:stop] = x[idx].mean(axis=1)
    alpha = (1.0 - confidence) / 2.0
    low, high = np.quantile(means, [alpha, 1.0 - alpha])
    return float(low), float(high)


def paired_difference(
    a: Any, b: Any, *, n_boot: int = DEFAULT_N_BOOT, confidence: float = 0.95, seed: int = 0
) -> PairedDifference:
    """Paired difference ``a - b`` over the tasks where both are defined (not None, finite).

    ``a`` and ``b`` are aligned per task (same length). Booleans count as 0/1, so for ``held`` the mean
    difference is the difference of the rates. Without any pair the result is NaN with ``n = 0``.

    Args:
        a: Per-task values of the first policy: real numbers, bools (a rate) or None / NaN (undefined).
        b: Those of the second policy, aligned with ``a``.
        n_boot: Bootstrap resamples, an int >= 1.
        confidence: The interval's level, in (0, 1).
        seed: Seed of the bootstrap.

    Raises:
        TypeError: if a value of ``a`` or ``b`` is not a real number, a bool or None (a string, say),
            ``n_boot`` is not an int or ``confidence`` not a real number.
        ValueError: if ``a`` and ``b`` differ in length, or ``n_boot`` or ``confidence`` is out of range.
    """
    n_boot = check_int(n_boot, "n_boot", low=1)
    confidence = check_real(confidence, "confidence", low=0.0, high=1.0, low_open=True, high_open=True)
    xa = real_array(_undefined_as_nan(a), "a", finite=False)
    xb = real_array(_undefined_as_nan(b), "b", finite=False)
    if xa.shape != xb.shape:
        raise ValueError(f"a and b must be aligned per task, got lengths {xa.size} and {xb.size}")
    both = np.isfinite(xa) & np.isfinite(xb)
    d = xa[both] - xb[both]
    if d.size == 0:
        return PairedDifference(math.nan, math.nan, math.nan, 0, int(xa.size), float(confidence))
    low, high = bootstrap_mean_ci(d, n_boot=n_boot, confidence=confidence, seed=seed)
    return PairedDifference(float(d.mean()), low, high, int(d.size), int(xa.size), float(confidence))


def _task(row: dict[str, Any], keys: Sequence[str]) -> tuple:
    return tuple(row.get(k) for k in keys)


def paired_values(
    rows: Iterable[dict[str, Any]],
    policy_a: str,
    policy_b: str,
    metric: str,
    *,
    task_keys: Sequence[str] = TASK_KEYS,
    **where: Any,
) -> tuple[np.ndarray, np.ndarray]:
    """``metric`` of ``policy_a`` and ``policy_b`` aligned on the tasks both ran (sorted by task).

    ``where`` filters the rows on equal columns (``difficulty="hard"``, ``env_id=...``). Undefined values
    stay NaN (:func:`paired_difference` drops those pairs). A task given twice for a policy is an error.
    """
    values: dict[str, dict[tuple, float]] = {policy_a: {}, policy_b: {}}
    for row in rows:
        if row.get("policy") not in values or any(row.get(k) != v for k, v in where.items()):
            continue
        task = _task(row, task_keys)
        bucket = values[row["policy"]]
        if task in bucket:
            raise ValueError(f"task {task} appears twice for {row['policy']}")
        v = row.get(metric)
        bucket[task] = math.nan if v is None or v == "" else float(v)
    common = sorted(set(values[policy_a]) & set(values[policy_b]), key=repr)
    return (
        np.array([values[policy_a][t] for t in common], dtype=np.float64),
        np.array([values[policy_b][t] for t in common], dtype=np.float64),
    )


def compare_policies(
    rows: Iterable[dict[str, Any]],
    policy_a: str,
    policy_b: str,
    metric: str,
    *,
    n_boot: int = DEFAULT_N_BOOT,
    seed: int = 0,
    **where: Any,
) -> PairedDifference:
    """:func:`paired_difference` of ``metric`` between two policies on the tasks both ran (``where``)."""
    rows = list(rows)
    a, b = paired_values(rows, policy_a, policy_b, metric, **where)
    return paired_difference(a, b, n_boot=n_boot, seed=seed)


@dataclass(frozen=True)
class ClaimVerdict:
    """One claim, its verdict word and the intervals it was decided on."""

    claim: str
    verdict: str
    evidence: dict[str, PairedDifference]  #: "A - B: metric" -> interval
    rule: str


def _worst(words: Iterable[str]) -> str:
    order = {SUPPORTED: 0, CANNOT_SEPARATE: 1, REFUTED: 2}
    return max(words, key=order.__getitem__)


class _Differences:
    """Cached :func:`compare_policies` on one set of rows."""

    def __init__(self, rows: list[dict[str, Any]], n_boot: int, seed: int, where: dict[str, Any]) -> None:
        self.rows, self.n_boot, self.seed, self.where = rows, n_boot, seed, where
        self.present = {r.get("policy") for r in rows if all(r.get(k) == v for k, v in where.items())}
        self._cache: dict[tuple[str, str, str], PairedDifference] = {}

    def __call__(self, a: str, b: str, metric: str) -> PairedDifference:
        if (a, b, metric) not in self._cache:
            self._cache[(a, b, metric)] = compare_policies(
                self.rows, a, b, metric, n_boot=self.n_boot, seed=self.seed, **self.where
            )
        return self._cache[(a, b, metric)]

    def evidence(self, a: str, others: Iterable[str], metrics: Iterable[str]) -> dict[str, PairedDifference]:
        return {f"{a} - {b}: {m}": self(a, b, m) for b in others for m in metrics}


_SPEED = ("IAE", "t_d")


def _ftsmc_fastest(diff: _Differences) -> ClaimVerdict | None:
    others = [p for p in ("LSMC", "RLS", "LKF") if p in diff.present]
    if "FTSMC" not in diff.present or not others:
        return None
    ev = diff.evidence("FTSMC", others, _SPEED)
    if all(d.below for d in ev.values()):
        word = SUPPORTED
    elif any(d.above for d in ev.values()):
        word = REFUTED
    else:
        word = CANNOT_SEPARATE
    return ClaimVerdict("FTSMC fastest", word, ev, CLAIM_RULES["FTSMC fastest"])


def _lsmc_second(diff: _Differences) -> ClaimVerdict | None:
    below = [p for p in ("RLS", "LKF") if p in diff.present]
    if "LSMC" not in diff.present or not below:
        return None
    ev = diff.evidence("LSMC", below, _SPEED)
    behind = list(ev.values())
    first = False
    if "FTSMC" in diff.present:
        vs_ft = diff.evidence("LSMC", ["FTSMC"], _SPEED)
        first = all(d.below for d in vs_ft.values())
        ev.update(vs_ft)
    if any(d.above for d in behind) or first:
        word = REFUTED
    elif all(d.below for d in behind):
        word = SUPPORTED
    else:
        word = CANNOT_SEPARATE
    return ClaimVerdict("LSMC second", word, ev, CLAIM_RULES["LSMC second"])


def _rls_like_lkf(diff: _Differences) -> ClaimVerdict | None:
    if not {"RLS", "LKF"} <= diff.present:
        return None
    ev = diff.evidence("RLS", ["LKF"], _SPEED)
    words = []
    for m in _SPEED:
        d = diff("RLS", "LKF", m)
        if d.n == 0 or d.contains_zero:
            words.append(CANNOT_SEPARATE)
            continue
        a, b = paired_values(diff.rows, "RLS", "LKF", m, **diff.where)
        both = np.isfinite(a) & np.isfinite(b)
        scale = 0.5 * (abs(float(a[both].mean())) + abs(float(b[both].mean())))
        words.append(SUPPORTED if abs(d.mean) < EQUIVALENCE_MARGIN * scale else REFUTED)
    return ClaimVerdict("RLS ~ LKF", _worst(words), ev, CLAIM_RULES["RLS ~ LKF"])


def _finite_time_settling(diff: _Differences) -> ClaimVerdict | None:
    if not {"FTSMC", "LSMC"} <= diff.present:
        return None
    ev = diff.evidence("FTSMC", ["LSMC"], ("t_s",))
    d = next(iter(ev.values()))
    word = SUPPORTED if d.below else REFUTED if d.above else CANNOT_SEPARATE
    return ClaimVerdict("finite-time settling", word, ev, CLAIM_RULES["finite-time settling"])


def claim_verdicts(
    rows: Iterable[dict[str, Any]],
    *,
    n_boot: int = DEFAULT_N_BOOT,
    seed: int = 0,
    **where: Any,
) -> list[ClaimVerdict]:
    """The paper's four claims judged on ``rows`` (filtered by ``where``, pooled over the objects left).

    Claims whose controllers are missing from the rows are left out. Rules: :data:`CLAIM_RULES`.
    """
    diff = _Differences(list(rows), n_boot, seed, where)
    claims = (_ftsmc_fastest, _lsmc_second, _rls_like_lkf, _finite_time_settling)
    return [v for v in (claim(diff) for claim in claims) if v is not None]
