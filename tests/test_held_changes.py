"""The held-out comparison of two runs: task pairing, fixed / broken counts and the exact sign test."""

import math

import pytest

from baselines.held_changes import held_changes, markdown, sign_test_p


def _row(policy, seed, held, condition="default", difficulty="default"):
    return {"condition": condition, "policy": policy, "difficulty": difficulty, "features": "moments",
            "env_id": "ShapeServo/RigidBox-v1", "seed": str(seed), "held": str(held)}


def test_sign_test_closed_form():
    assert sign_test_p(12, 1) == pytest.approx(2 * (1 + 13) / 2**13)  # 0.0034
    assert sign_test_p(1, 12) == sign_test_p(12, 1)
    assert sign_test_p(0, 0) == 1.0 and sign_test_p(3, 3) == 1.0
    assert sign_test_p(5, 0) == pytest.approx(2 / 32)
    with pytest.raises(ValueError, match="counts"):
        sign_test_p(-1, 2)


def test_held_changes_pairs_tasks_and_counts_both_ways():
    before = [_row("FTSMC", 0, True), _row("FTSMC", 1, False), _row("FTSMC", 2, True), _row("FTSMC", 3, True),
              _row("RLS", 0, False), _row("FTSMC", 0, False, "hard", "hard")]
    after = [_row("FTSMC", 0, True), _row("FTSMC", 1, True), _row("FTSMC", 2, False),  # seed 3 missing: left out
             _row("RLS", 0, True), _row("FTSMC", 0, False, "hard", "hard"), _row("LKF", 0, True)]
    changes = held_changes(before, after)
    assert changes == [
        {"condition": "default", "policy": "FTSMC", "n": 3, "held_before": 2, "held_after": 2, "fixed": 1, "broken": 1},
        {"condition": "default", "policy": "RLS", "n": 1, "held_before": 0, "held_after": 1, "fixed": 1, "broken": 0},
        {"condition": "hard", "policy": "FTSMC", "n": 1, "held_before": 0, "held_after": 0, "fixed": 0, "broken": 0},
    ]
    text = markdown(changes)
    assert "| default | RLS | 1 | 0.0% | 100.0% | 1 | 0 |" in text
    pooled = f"2 fixed, 1 broken (3 of 5 paired tasks changed, 60.0%), two-sided sign test p = {sign_test_p(2, 1):.3g}"
    assert pooled in text
    assert markdown([]).endswith("Pooled: 0 fixed, 0 broken, two-sided sign test p = 1.")
    assert math.isclose(sign_test_p(2, 1), 1.0)


def test_held_changes_rejects_bad_rows():
    with pytest.raises(ValueError, match="held"):
        held_changes([_row("FTSMC", 0, "yes")], [_row("FTSMC", 0, True)])
    with pytest.raises(ValueError, match="twice"):
        held_changes([_row("FTSMC", 0, True)] * 2, [_row("FTSMC", 0, True)])
