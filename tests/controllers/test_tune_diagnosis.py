"""The Jacobian diagnoses of ``shapeservo tune``: the controllers' laws on the oracle Jacobian."""

import gymnasium as gym
import numpy as np
import pytest

from baselines.cli import main
from baselines.cli.tune import _job, on_oracle_jacobian
from baselines.controllers import CONTROLLERS
from baselines.evaluation import EVAL_ENV_KWARGS


@pytest.mark.parametrize("name", ["RLS", "FTSMC"])
def test_on_oracle_jacobian_runs_the_law_on_the_simulators_jacobian(name):
    env = gym.make("ShapeServo/RigidBox-v1", **EVAL_ENV_KWARGS)
    obs, _ = env.reset(seed=2000)
    J0 = env.unwrapped.deformation_jacobian(method="quasi_static")
    policy = on_oracle_jacobian(CONTROLLERS[name].from_env(env, initial_jacobian=J0), env, refresh=4)
    for k in range(9):
        action, _ = policy.predict(obs)
        if k in (4, 8):  # just refreshed (the first control step loads J(0) and does not update)
            np.testing.assert_array_equal(policy.jacobian, env.unwrapped.deformation_jacobian(method="quasi_static"))
        obs, *_ = env.step(action)
    assert not np.array_equal(policy.jacobian, J0)  # the object moved: the refreshed J is another one
    env.close()


def test_tune_job_with_oracle_refresh_is_a_full_episode():
    row = _job(("ShapeServo/RigidBox-v1", "LSMC", 2000, {}, {"goal_difficulty": "default"}, False, 150))
    env_id, name, seed, reached, held, share, distance = row
    assert (env_id, name, seed) == ("ShapeServo/RigidBox-v1", "LSMC", 2000)
    assert isinstance(held, bool) and np.isfinite(distance)


def test_tune_rejects_the_oracle_diagnoses_for_oracles(capsys):
    with pytest.raises(SystemExit):
        main(["tune", "--controllers", "Oracle-J", "--oracle-refresh", "30", "--seeds", "1"])
    assert "oracle" in capsys.readouterr().err.lower()
