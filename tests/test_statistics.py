"""Paired bootstrap intervals and the claim verdicts, against cases with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from baselines.statistics import (
    CLAIM_RULES,
    bootstrap_mean_ci,
    claim_verdicts,
    compare_policies,
    paired_difference,
    paired_values,
    wilson_interval,
)


def test_constant_differences_give_a_degenerate_interval():
    a = np.linspace(1.0, 3.0, 30)
    d = paired_difference(a, a - 0.25, n_boot=500)
    assert d.mean == pytest.approx(0.25, abs=1e-12)
    assert d.low == pytest.approx(0.25, abs=1e-12) and d.high == pytest.approx(0.25, abs=1e-12)
    assert d.n == d.n_total == 30 and d.above and not d.below and not d.contains_zero


def test_large_normal_sample_matches_the_normal_interval():
    rng = np.random.default_rng(7)
    x = rng.normal(0.5, 2.0, size=4000)
    low, high = bootstrap_mean_ci(x, n_boot=4000, seed=1)
    half = 1.96 * x.std(ddof=1) / math.sqrt(x.size)
    assert (low + high) / 2 == pytest.approx(x.mean(), abs=0.1 * half)
    assert (high - low) / 2 == pytest.approx(half, rel=0.1)


def test_bootstrap_is_seeded():
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=25), rng.normal(size=25)
    assert paired_difference(a, b, seed=4) == paired_difference(a, b, seed=4)
    assert paired_difference(a, b, seed=4).low != paired_difference(a, b, seed=5).low


def test_pairs_only_where_both_are_defined():
    a = [1.0, None, 3.0, np.nan, 5.0]
    b = [0.5, 2.0, None, 1.0, 4.5]
    d = paired_difference(a, b, n_boot=200)
    assert d.n == 2 and d.n_total == 5 and d.mean == pytest.approx(0.5)
    empty = paired_difference([None, 1.0], [2.0, None])
    assert empty.n == 0 and math.isnan(empty.mean) and empty.contains_zero
    with pytest.raises(ValueError, match="aligned"):
        paired_difference([1.0], [1.0, 2.0])


def test_held_rate_difference_is_the_rate_difference():
    a = [True] * 8 + [False] * 2
    b = [True] * 5 + [False] * 5
    assert paired_difference(a, b, n_boot=200).mean == pytest.approx(0.8 - 0.5)


def rows_for(policies, n=30, seed=0, noise=0.01):
    """Rows of two objects x n seeds; per policy an IAE / t_d / t_s offset (lower = faster)."""
    rng = np.random.default_rng(seed)
    rows = []
    for env_id in ("ShapeServo/A-v1", "ShapeServo/B-v1"):
        for s in range(n):
            base = rng.uniform(0.5, 1.5)
            for name, offset in policies.items():
                rows.append(
                    {
                        "difficulty": "default",
                        "features": "moments",
                        "env_id": env_id,
                        "seed": 1000 + s,
                        "policy": name,
                        "held": True,
                        "IAE": base + offset + rng.normal(0, noise),
                        "t_d": 2 * base + offset + rng.normal(0, noise),
                        "t_s": None if s == 0 else base + offset + rng.normal(0, noise),
                    }
                )
    return rows


def test_paired_values_align_on_tasks_and_filter():
    rows = rows_for({"FTSMC": 0.0, "LSMC": 0.1}, n=3)
    rows.append({**rows[0], "difficulty": "hard"})  # another condition: filtered out
    a, b = paired_values(rows, "FTSMC", "LSMC", "IAE", difficulty="default")
    assert a.shape == b.shape == (6,)
    np.testing.assert_allclose(b - a, 0.1, atol=0.1)
    a, b = paired_values(rows, "FTSMC", "LSMC", "IAE")  # the hard copy is another task (no LSMC row)
    assert a.shape == (6,)
    with pytest.raises(ValueError, match="twice"):
        paired_values(rows, "FTSMC", "LSMC", "IAE", task_keys=("env_id", "seed"))  # then it repeats


def verdicts(rows):
    return {v.claim: v.verdict for v in claim_verdicts(rows, n_boot=1000)}


def test_claims_supported_when_the_paper_order_holds():
    rows = rows_for({"FTSMC": 0.0, "LSMC": 0.2, "RLS": 0.5, "LKF": 0.5})
    out = verdicts(rows)
    assert out["FTSMC fastest"] == "supported"
    assert out["LSMC second"] == "supported"
    assert out["RLS ~ LKF"] == "cannot separate"  # identical in distribution: the CI holds 0
    assert out["finite-time settling"] == "supported"
    assert set(out) == set(CLAIM_RULES)


def test_claims_refuted_when_the_order_is_reversed():
    rows = rows_for({"FTSMC": 0.5, "LSMC": 0.6, "RLS": 0.0, "LKF": 0.3})
    out = verdicts(rows)
    assert out["FTSMC fastest"] == "refuted"
    assert out["LSMC second"] == "refuted"
    assert out["RLS ~ LKF"] == "refuted"  # a resolved difference of ~30% of the mean
    assert out["finite-time settling"] == "supported"  # FTSMC still settles before LSMC


def test_rls_lkf_small_resolved_difference_is_supported():
    # a 2% difference, resolved by the low noise: alike within the 10% margin
    rows = rows_for({"RLS": 0.0, "LKF": 0.02}, noise=0.001)
    claim = next(v for v in claim_verdicts(rows, n_boot=1000) if v.claim == "RLS ~ LKF")
    assert claim.verdict == "supported"
    assert all(d.below for d in claim.evidence.values())


def test_claims_cannot_separate_on_noise():
    rows = rows_for({"FTSMC": 0.0, "LSMC": 0.0, "RLS": 0.0, "LKF": 0.0}, noise=0.2)
    out = verdicts(rows)
    assert out["FTSMC fastest"] == "cannot separate"
    assert out["finite-time settling"] == "cannot separate"
    d = compare_policies(rows, "FTSMC", "LSMC", "t_s", n_boot=500)
    assert d.n == 58 and d.n_total == 60  # t_s undefined on seed 1000 of both objects


@pytest.mark.parametrize(
    ("call", "error", "name"),
    [
        (lambda: bootstrap_mean_ci([True, False]), TypeError, "d"),
        (lambda: bootstrap_mean_ci(np.ones(3, complex)), TypeError, "d"),
        (lambda: bootstrap_mean_ci(["1.0", "2.0"]), TypeError, "d"),
        (lambda: bootstrap_mean_ci([1.0, np.nan]), ValueError, "d"),
        (lambda: bootstrap_mean_ci([]), ValueError, "d"),
        (lambda: bootstrap_mean_ci([1.0], n_boot=True), TypeError, "n_boot"),
        (lambda: bootstrap_mean_ci([1.0], n_boot=10.0), TypeError, "n_boot"),
        (lambda: bootstrap_mean_ci([1.0], n_boot=0), ValueError, "n_boot"),
        (lambda: bootstrap_mean_ci([1.0], confidence="0.95"), TypeError, "confidence"),
        (lambda: bootstrap_mean_ci([1.0], confidence=math.nan), ValueError, "confidence"),
        (lambda: bootstrap_mean_ci([1.0], confidence=1.0), ValueError, "confidence"),
        (lambda: paired_difference([1.0, "2.0"], [1.0, 2.0]), TypeError, "a"),
        (lambda: paired_difference([1.0, 2.0], [1.0, 2j]), TypeError, "b"),
        (lambda: paired_difference([None], [None], n_boot=-1), ValueError, "n_boot"),  # checked without pairs too
        (lambda: paired_difference([None], [None], confidence=0.0), ValueError, "confidence"),
        (lambda: wilson_interval(3.0, 10), TypeError, "successes"),
        (lambda: wilson_interval(True, 10), TypeError, "successes"),
        (lambda: wilson_interval(11, 10), ValueError, "successes"),
        (lambda: wilson_interval(-1, 10), ValueError, "successes"),
        (lambda: wilson_interval(0, 0), ValueError, "trials"),
        (lambda: wilson_interval(1, 10, confidence=1.5), ValueError, "confidence"),
    ],
)
def test_arguments_follow_the_rule(call, error, name):
    with pytest.raises(error, match=f"^{name} "):
        call()


def test_rates_count_as_zero_one_and_undefined_as_missing():
    held = np.array([True, False, True, True])
    d = paired_difference(held, [np.bool_(False), None, 1, 0.0], n_boot=100)
    assert (d.n, d.n_total) == (3, 4) and d.mean == pytest.approx(2 / 3)


def test_wilson_interval_closed_forms():
    z = 1.959963984540054  # the normal quantile at 0.975
    # k = 0 and k = n: the bounds z^2 / (n + z^2) and n / (n + z^2)
    assert wilson_interval(0, 10) == (0.0, pytest.approx(z * z / (10 + z * z)))
    assert wilson_interval(10, 10) == (pytest.approx(10 / (10 + z * z)), 1.0)
    # 22 of 30, by hand from the centre / half-width formula
    p, n = 22 / 30, 30
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    assert wilson_interval(22, 30) == (pytest.approx(centre - half), pytest.approx(centre + half))
    assert wilson_interval(22, 30) == (pytest.approx(0.5555, abs=1e-4), pytest.approx(0.8582, abs=1e-4))
    # symmetric under k -> n - k, narrower at a lower confidence, and always holds k / n
    lo, hi = wilson_interval(7, 30)
    assert (1 - hi, 1 - lo) == (pytest.approx(wilson_interval(23, 30)[0]), pytest.approx(wilson_interval(23, 30)[1]))
    lo90, hi90 = wilson_interval(7, 30, confidence=0.9)
    assert lo < lo90 < 7 / 30 < hi90 < hi


def test_wilson_interval_covers_the_true_rate_about_as_often_as_it_claims():
    rng = np.random.default_rng(0)
    for rate in (0.5, 0.85, 0.95):
        k = rng.binomial(30, rate, size=4000)
        covered = np.mean([lo <= rate <= hi for lo, hi in (wilson_interval(int(x), 30) for x in k)])
        assert 0.90 < covered < 0.99
