"""The evaluation harness and the main job's output folder."""

import csv

import gymnasium as gym
import numpy as np
import pytest

from baselines.controllers import CONTROLLERS
from baselines.evaluation import EVAL_ENV_KWARGS, evaluate, run_episode, task_seeds
from baselines.suite import run_evaluation


class ZeroPolicy:
    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.zeros(6, dtype=np.float32), state


def test_task_seeds_are_fixed():
    assert task_seeds(3) == [1000, 1001, 1002]
    with pytest.raises(ValueError):
        task_seeds(0)


def test_run_episode_records_everything():
    env = gym.make("ShapeServo/ElasticCable-v0", **EVAL_ENV_KWARGS)
    rec = run_episode(env, ZeroPolicy(), seed=1000, max_steps=12, contour_every=5)
    assert rec.steps == 12
    assert rec.errors.shape == (13,) and rec.features.shape == (13, 10) and rec.velocities.shape == (12, 6)
    assert len(rec.contours) == 4  # k = 0, 5, 10 and the last
    np.testing.assert_allclose(rec.velocities, 0.0)
    assert not rec.success and rec.jacobians is None
    row = rec.summary()
    for key in ("T_max", "t_d", "t_s", "IAE", "success", "final_contour_distance", "seed", "policy"):
        assert key in row
    assert row["T_max"] == 13  # never converged: the episode length
    assert row["IAE"] == pytest.approx(rec.errors.sum() * rec.dt)
    env.close()


def test_controller_records_jacobian_and_oracle_error():
    env = gym.make("ShapeServo/RigidBox-v0", **EVAL_ENV_KWARGS)
    policy = CONTROLLERS["FTSMC"].from_env(env)
    rec = run_episode(env, policy, seed=1000, max_steps=60, oracle_every=30)
    assert rec.jacobians.shape == (60, 10, 6)
    assert set(rec.jacobian_error) == {30, 60}
    assert all(np.isfinite(v) for v in rec.jacobian_error.values())
    env.close()


def test_evaluate_same_tasks_for_every_policy():
    a = evaluate("ShapeServo/PlasticFolder-v0", ZeroPolicy(), seeds=[1000, 1001], max_steps=3)
    b = evaluate("ShapeServo/PlasticFolder-v0", ZeroPolicy(), seeds=[1000, 1001], max_steps=3)
    for ra, rb in zip(a, b):
        np.testing.assert_array_equal(ra.goal_features, rb.goal_features)
        np.testing.assert_array_equal(ra.errors, rb.errors)


def test_run_evaluation_writes_the_folder(tmp_path):
    out = tmp_path / "results"
    report = tmp_path / "results.md"
    result = run_evaluation(out, objects=["ShapeServo/RigidBox-v0"], controllers=["FTSMC", "RLS"], n_seeds=1,
                            workers=1, oracle_every=0, report=report, progress=False)
    assert len(result["rows"]) == 2
    for name in ("metrics.csv", "table_RigidBox.md", "errors_RigidBox.png", "contours_RigidBox.png",
                 "feature_profiles.png", "run.json"):
        assert (out / name).stat().st_size > 0, name
    with (out / "metrics.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert {r["policy"] for r in rows} == {"FTSMC", "RLS"}
    text = report.read_text()
    assert "## RigidBox" in text and "| FTSMC |" in text and "Ranking against the paper" in text
    with pytest.raises(ValueError, match="unknown controller"):
        run_evaluation(out, controllers=["PID"], progress=False)
