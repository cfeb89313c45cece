"""The descent study (baselines/descent_study.py): the descent cosine in closed form, the sample pairing, the
k-NN map, the summary, one real episode and the command line's checks."""

from __future__ import annotations

import numpy as np
import pytest

from baselines import descent_study as ds

LIMITS = np.array([0.06, 0.06, 0.2, 0.06, 0.06, 0.2])


def _rng_matrix(n: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).normal(size=(n, 6))


def test_the_true_jacobian_points_straight_at_the_goal_and_its_negative_straight_away():
    J = _rng_matrix(6)  # square, invertible: the law's step reaches -e1 exactly without damping
    e1 = np.random.default_rng(1).normal(size=6)
    assert ds.descent_cosine(J, J, e1, LIMITS, damping=0.0) == pytest.approx(1.0, abs=1e-9)
    assert ds.descent_cosine(-J, J, e1, LIMITS, damping=0.0) == pytest.approx(-1.0, abs=1e-9)
    # a positive scale of J_hat changes the step's length, not its direction (the damping is relative)
    for damping in (0.0, ds.DAMPING):
        assert ds.descent_cosine(3.0 * J, J, e1, LIMITS, damping) == pytest.approx(
            ds.descent_cosine(J, J, e1, LIMITS, damping), rel=1e-6)


def test_with_more_features_than_inputs_the_true_step_is_the_projection_of_the_error():
    J = _rng_matrix(10, seed=2)
    e1 = np.random.default_rng(3).normal(size=10)
    Q, _ = np.linalg.qr(J)  # the law reaches -P e1, P the projection onto the range of J: cos = ||P e1|| / ||e1||
    expected = np.linalg.norm(Q @ (Q.T @ e1)) / np.linalg.norm(e1)
    assert ds.descent_cosine(J, J, e1, LIMITS, damping=0.0) == pytest.approx(expected, rel=1e-9)
    assert 0.0 < expected < 1.0


def test_a_jacobian_that_moves_nothing_scores_zero_and_bad_input_raises():
    J, e1 = _rng_matrix(10), np.ones(10)
    assert ds.descent_cosine(J, np.zeros((10, 6)), e1, LIMITS) == 0.0
    for args, match in (
        ((J, J, np.zeros(10), LIMITS), "e1 is zero"),
        ((J, J[:, :5], e1, LIMITS), "J"),
        ((J, J, e1, -LIMITS), "limits must be > 0"),
        ((J, J, np.full(10, np.nan), LIMITS), "e1"),
        ((J[0], J, e1, LIMITS), "matrix"),
    ):
        with pytest.raises(ValueError, match=match):
            ds.descent_cosine(*args)
    with pytest.raises(ValueError, match="damping"):
        ds.descent_cosine(J, J, e1, LIMITS, damping=-1.0)


def _record(J: np.ndarray, J_hat: np.ndarray, acting: list[bool], obs: np.ndarray | None = None, seed: int = 0):
    m = len(acting)
    n = J.shape[-2]
    return {
        "obs": np.arange(m, dtype=np.float64)[:, None] * np.ones(n + 6) if obs is None else obs,
        "e1": np.tile(np.linspace(1.0, 2.0, n), (m, 1)),
        "J": J if J.ndim == 3 else np.repeat(J[None], m, axis=0),
        "J_hat": J_hat if J_hat.ndim == 3 else np.repeat(J_hat[None], m, axis=0),
        "acting": np.array(acting),
        "step": 15 * np.arange(m),
        "limits": LIMITS, "tolerance": 0.03, "env_id": "test", "seed": seed,
    }  # fmt: skip


def test_lagged_pairs_take_the_oracle_that_many_samples_earlier():
    rec = _record(_rng_matrix(6), _rng_matrix(6), [False, True, True, False, True])
    assert ds.lagged_pairs([rec], 0) == [(0, 1, 1), (0, 2, 2), (0, 4, 4)]
    assert ds.lagged_pairs([rec, rec], 2) == [(0, 2, 0), (0, 4, 2), (1, 2, 0), (1, 4, 2)]


def test_the_knn_map_averages_the_nearest_training_jacobians_and_skips_failed_probes():
    Js = np.arange(10, dtype=np.float64)[:, None, None] * np.ones((10, 6, 6))
    Js[5] = np.nan  # a probe that left the view
    rec = _record(Js, Js, [True] * 10)  # obs: sample i at i * ones
    got = ds.knn_jacobians([rec], np.array([3.2, 5.1])[:, None] * np.ones(12), k=2)
    np.testing.assert_allclose(got[0], 3.5)  # 3.2: nearest 3 and 4
    np.testing.assert_allclose(got[1], 5.0)  # 5.1: 5 is skipped, nearest 4 and 6
    with pytest.raises(ValueError, match="exceeds the 9 training samples"):
        ds.knn_jacobians([rec], np.zeros((1, 12)), k=10)


def test_summarize_scores_each_source_on_the_acting_samples():
    J = _rng_matrix(6, seed=4)
    train = [_record(2.0 * J, J, [False, True, True])]  # the mean J(0) is 2 J: the same direction as J
    evaluation = [_record(J, -J, [False, True, True, True, True, True])]
    rows = {r["source"]: r for r in ds.summarize(train, evaluation, every=15, k=1)}
    assert list(rows) == ["oracle", "oracle, 15 steps old", "oracle, 30 steps old", "oracle, 60 steps old",
                          "estimate", "mean J(0)", "1-NN map"]  # fmt: skip
    assert rows["oracle"]["samples"] == 5 and rows["oracle, 60 steps old"]["samples"] == 2
    assert rows["oracle"]["cosine"] > 0.99 and rows["oracle"]["error"] == 0.0
    assert rows["estimate"]["cosine"] < -0.99 and rows["estimate"]["descending"] == 0.0
    assert rows["estimate"]["error"] == pytest.approx(2.0)
    assert rows["mean J(0)"]["cosine"] > 0.99 and rows["mean J(0)"]["error"] == pytest.approx(1.0)
    assert rows["1-NN map"]["error"] == pytest.approx(1.0)
    table = ds.summary_table(rows.values())
    assert "| estimate | 5 | -1.00 | 0% | 2.00 |" in table


def test_the_overview_has_one_row_per_controller_of_the_object():
    J = _rng_matrix(6, seed=4)
    train = [_record(2.0 * J, J, [False, True, True])]
    good = ds.summarize(train, [_record(J, J, [False, True, True, True, True, True])], every=15, k=1)
    bad = ds.summarize(train, [_record(J, -J, [False, True, True])], every=15, k=1)
    results = {("A", "RLS"): good, ("A", "FTSMC"): bad, ("B", "RLS"): good}
    table = ds.overview_table(results, "A")
    assert "| controller | acting samples | estimate: cosine (median) | estimate: descending | oracle, 60 steps old: " \
           "descending | mean J(0): descending | 1-NN map: descending |" in table
    assert "| RLS | 5 | +1.00 | 100% | 100% | 100% | 100% |" in table
    assert "| FTSMC | 2 | -1.00 | 0% | — | 100% | 100% |" in table  # no sample is 60 steps old
    assert table.count("| RLS |") == 1


def test_a_source_with_no_sample_reads_as_a_dash():
    J = _rng_matrix(6)
    rows = ds.summarize([_record(J, J, [False])], [_record(J, J, [False, False])], every=15)
    assert all(r["samples"] == 0 for r in rows)
    assert "| oracle | 0 | — | — | — |" in ds.summary_table(rows)


def test_one_recorded_episode_is_deterministic_and_reads_the_oracle_every_n_steps():
    job = ("ShapeServo/RigidBox-v1", 2000, "FTSMC", 150)
    a, b = ds.record_episode(job), ds.record_episode(job)
    np.testing.assert_array_equal(a["step"], [0, 150, 300])
    assert a["obs"].shape == (3, 16) and a["e1"].shape == (3, 10) and a["J"].shape == a["J_hat"].shape == (3, 10, 6)
    assert np.isfinite(a["J"]).all() and not a["acting"][0]
    for key in ("obs", "e1", "J", "J_hat", "acting"):
        np.testing.assert_array_equal(a[key], b[key])


def test_an_episode_on_hard_goals_is_another_task():
    default = ds.record_episode(("ShapeServo/RigidBox-v1", 2000, "FTSMC", 150))
    hard = ds.record_episode(("ShapeServo/RigidBox-v1", 2000, "FTSMC", 150, "hard"))
    again = ds.record_episode(("ShapeServo/RigidBox-v1", 2000, "FTSMC", 150, "default"))
    np.testing.assert_array_equal(default["e1"], again["e1"])
    assert not np.array_equal(default["e1"][0], hard["e1"][0])  # another task


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"train_seeds": [2000, 2001], "eval_seeds": [2001]}, r"disjoint, both have \[2001\]"),
        ({"train_seeds": [], "eval_seeds": [2001]}, "training and evaluation seeds"),
        ({"controllers": ["FTSMC", "PID"], "train_seeds": [2000], "eval_seeds": [2001]}, "controller"),
        ({"controllers": [], "train_seeds": [2000], "eval_seeds": [2001]}, "at least one controller"),
        ({"train_seeds": [2000], "eval_seeds": [2001], "difficulty": "easy"}, "difficulty"),
    ],
)
def test_run_study_checks_its_arguments_before_running(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ds.run_study(["RigidBox"], **kwargs)


def test_the_command_refuses_overlapping_seed_ranges():
    from baselines.cli import script_main

    with pytest.raises(SystemExit) as exc:
        script_main("descent", ["--train-first", "0", "--train-seeds", "10", "--eval-first", "5"])
    assert exc.value.code == 2
