"""The Jacobian diagnoses of ``shapeservo tune``: the controllers' laws on the oracle Jacobian."""

import gymnasium as gym
import numpy as np
import pytest

from baselines.cli import main
from baselines.cli.tune import _job
from baselines.controllers import CONTROLLERS
from baselines.controllers.oracles import ORACLES, law_on_oracle_jacobian
from baselines.evaluation import EVAL_ENV_KWARGS, run_episode


@pytest.mark.parametrize("name", ["RLS", "FTSMC"])
def test_law_on_oracle_jacobian_runs_the_law_on_the_simulators_jacobian(name):
    env = gym.make("ShapeServo/RigidBox-v1", **EVAL_ENV_KWARGS)
    obs, _ = env.reset(seed=2000)
    J0 = env.unwrapped.deformation_jacobian(method="quasi_static")
    cls = law_on_oracle_jacobian(CONTROLLERS[name])
    assert cls.oracle and issubclass(cls, CONTROLLERS[name]) and cls.__name__ == f"Oracle{name}"
    policy = cls.from_env(env, refresh=4)
    assert policy.is_exploring  # until the first step: no exploration schedule, J(0) comes from the oracle
    for k in range(9):
        action, _ = policy.predict(obs)
        if k == 0:
            np.testing.assert_array_equal(policy.jacobian, J0)
        if k in (4, 8):  # just refreshed (the first control step loads J(0) and does not update)
            np.testing.assert_array_equal(policy.jacobian, env.unwrapped.deformation_jacobian(method="quasi_static"))
        obs, *_ = env.step(action)
    assert not np.array_equal(policy.jacobian, J0)  # the object moved: the refreshed J is another one
    env.close()


def test_oracle_ftsmc_is_the_tune_diagnosis_of_ftsmc():
    """Oracle-FTSMC is, episode for episode, ``shapeservo tune --controllers FTSMC --oracle-refresh 30``."""
    job = ("ShapeServo/NHBeam-v1", ("FTSMC",), 2003, {}, {"goal_difficulty": "default"}, False, 30, False)
    (diagnosis,) = _job(job)
    env = gym.make("ShapeServo/NHBeam-v1", **EVAL_ENV_KWARGS, goal_difficulty="default")
    oracle = run_episode(env, ORACLES["Oracle-FTSMC"].from_env(env), 2003, policy_name="FTSMC").summary()
    env.close()
    assert oracle["oracle"] and diagnosis["oracle"]
    for key, value in diagnosis.items():
        assert value == oracle[key] or (value != value and oracle[key] != oracle[key]), key  # NaN: both


def test_tune_job_with_oracle_refresh_is_a_full_episode():
    (row,) = _job(("ShapeServo/RigidBox-v1", ("LSMC",), 2000, {}, {"goal_difficulty": "default"}, False, 150, False))
    assert (row["env_id"], row["policy"], row["seed"]) == ("ShapeServo/RigidBox-v1", "LSMC", 2000)
    assert row["steps"] == 450 and isinstance(row["held"], bool) and np.isfinite(row["final_contour_distance"])


def test_a_tune_task_runs_each_policy_as_on_its_own_env():
    """One job per task: the second policy's episode is the one it gets alone (the task restored by the cache)."""
    job = ("ShapeServo/RigidBox-v1", ("RLS", "FTSMC"), 2001, {}, {"goal_difficulty": "default"}, True, 0, False)
    rows = _job(job)
    (alone,) = _job((job[0], ("FTSMC",), *job[2:]))
    assert [r["policy"] for r in rows] == ["RLS", "FTSMC"]
    assert rows[1].keys() == alone.keys()
    for key, value in rows[1].items():
        assert value == alone[key] or (value != value and alone[key] != alone[key]), key  # NaN: both


def test_tune_writes_the_episodes_as_a_csv_that_held_changes_reads(tmp_path, capsys):
    from baselines.held_changes import _read, held_changes

    path = tmp_path / "tune.csv"
    main(["tune", "--controllers", "RLS", "--objects", "RigidBox", "--seeds", "2", "--workers", "1",
          "--csv", str(path)])  # fmt: skip
    assert f"wrote {path}" in capsys.readouterr().out
    rows = _read(path)
    assert [(r["policy"], r["seed"], r["condition"]) for r in rows] == [("RLS", "2000", "default/moments"),
                                                                        ("RLS", "2001", "default/moments")]
    (same,) = held_changes(rows, rows)
    assert (same["n"], same["fixed"], same["broken"]) == (2, 0, 0)


def test_tune_rejects_the_oracle_diagnoses_for_oracles(capsys):
    with pytest.raises(SystemExit):
        main(["tune", "--controllers", "Oracle-J", "--oracle-refresh", "30", "--seeds", "1"])
    assert "oracle" in capsys.readouterr().err.lower()


def test_tune_contour_source_geometric_runs_the_same_task_on_the_exact_outline(monkeypatch, capsys):
    """``--contour-source geometric`` reaches the env (the same start and goal poses); the default adds no option."""
    import baselines.cli.tune as tune

    seen = []
    monkeypatch.setattr(tune, "map_jobs", lambda fn, jobs, **kw: [seen.append(j[4]) or fn(j) for j in jobs])
    for source in ("image", "geometric"):
        main(["tune", "--controllers", "RLS", "--objects", "RigidBox", "--seeds", "1", "--workers", "1",
              "--contour-source", source])  # fmt: skip
    assert seen == [{"goal_difficulty": "default", "features": "moments"},
                    {"goal_difficulty": "default", "features": "moments", "contour_source": "geometric"}]
    envs = [gym.make("ShapeServo/RigidBox-v1", **EVAL_ENV_KWARGS, **kw) for kw in seen]
    poses = []
    for env in envs:
        env.reset(seed=2000)
        poses.append((env.unwrapped.scene.gripper_poses(), env.unwrapped.goal.gripper_poses))
        env.close()
    np.testing.assert_array_equal(poses[0][0], poses[1][0])
    np.testing.assert_array_equal(poses[0][1], poses[1][1])
    assert envs[1].unwrapped.contour_source == "geometric"
    capsys.readouterr()
