"""The RLlib recipe (baselines/rl/rllib.py): the config's checks, and one PPO iteration on a local Ray (slow: run
with ``python -m pytest -p no:xdist -m slow tests/rl/test_rllib.py``; it needs the ``rllib`` extra).
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

import numpy as np
import pytest

from baselines.rl.rllib import ppo_config, rllib_env_id

DOC = Path(__file__).resolve().parents[2] / "docs" / "ray.md"


def doc_block(marker: str) -> str:
    """The Python block that follows ``<!-- marker -->`` in docs/ray.md."""
    found = re.search(rf"<!-- {marker} -->\n```python\n(.*?)```", DOC.read_text(), re.S)
    assert found, marker
    return found.group(1)


@pytest.fixture
def local_ray(tmp_path, monkeypatch):
    """A local Ray with 2 CPUs; the algorithm's logs go to ``tmp_path``, not ``~/ray_results``."""
    pytest.importorskip("ray.rllib.algorithms.ppo", reason="needs the rllib extra")
    import ray
    import ray.tune.trainable.trainable as trainable

    monkeypatch.setattr(trainable, "DEFAULT_STORAGE_PATH", str(tmp_path))
    ray.init(num_cpus=2, include_dashboard=False, logging_level="warning")
    yield ray
    ray.shutdown()


def test_the_rllib_id_imports_the_package_first():
    assert rllib_env_id("RigidBox") == "shapeservo_gym:ShapeServo/RigidBox-v1"
    assert rllib_env_id("ShapeServo/ElasticCable-v1") == "shapeservo_gym:ShapeServo/ElasticCable-v1"
    with pytest.raises(ValueError, match="unknown environment 'Rope'"):
        rllib_env_id("Rope")


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"num_env_runners": -1}, ValueError, "^num_env_runners"),
        ({"num_envs_per_env_runner": 0}, ValueError, "^num_envs_per_env_runner"),
        ({"vectorize_mode": "threads"}, ValueError, "^vectorize_mode must be one of"),
        ({"minibatch_size": 4096}, ValueError, "^minibatch_size"),
        ({"num_epochs": 1.0}, TypeError, "^num_epochs"),
        ({"seed": -1}, ValueError, "^seed"),
    ],
)
def test_ppo_config_checks_its_arguments_before_importing_ray(kwargs, error, match, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)
    with pytest.raises(error, match=match):
        ppo_config("RigidBox", **kwargs)
    with pytest.raises(SystemExit, match=r"'rllib' extra: pip install -e \"\.\[rllib\]\""):
        ppo_config("RigidBox")


def test_the_docs_rllib_config_is_the_builders():
    pytest.importorskip("ray.rllib.algorithms.ppo", reason="needs the rllib extra")
    scope: dict = {}
    exec(doc_block("rllib-config"), scope)
    ours = ppo_config("RigidBox", num_env_runners=1, num_envs_per_env_runner=2, env_kwargs={"max_episode_steps": 40},
                      train_batch_size=160, minibatch_size=80, num_epochs=1)
    keys = ("env", "env_config", "framework_str", "num_env_runners", "num_envs_per_env_runner",
            "gym_env_vectorize_mode", "train_batch_size_per_learner", "minibatch_size", "num_epochs", "seed")
    assert {k: getattr(scope["config"], k) for k in keys} == {k: getattr(ours, k) for k in keys}
    for config in (scope["config"], ours):
        assert type(config._env_to_module_connector(None, None, None)).__name__ == "FlattenObservations"


@pytest.mark.slow
def test_the_docs_rllib_recipe_trains_one_iteration(local_ray, capsys):
    scope: dict = {}
    exec(doc_block("rllib-recipe"), scope)
    assert scope["result"]["training_iteration"] == 1
    assert np.isfinite(float(capsys.readouterr().out.strip().splitlines()[-1]))


@pytest.mark.slow
def test_one_ppo_iteration_with_a_remote_env_runner_on_the_ids_vector_env(local_ray):
    config = ppo_config("RigidBox", num_env_runners=1, num_envs_per_env_runner=2,
                        env_kwargs={"max_episode_steps": 40}, train_batch_size=160, minibatch_size=80,
                        num_epochs=1)
    assert config.env == "shapeservo_gym:ShapeServo/RigidBox-v1"
    assert config.gym_env_vectorize_mode.value == "vector_entry_point" and config.env_config == {
        "max_episode_steps": 40, "pin": False}
    algo = config.build_algo()
    try:
        result = algo.train()
        spaces = algo.env_runner_group.foreach_env_runner(
            lambda runner: (type(runner.env.unwrapped).__name__, runner.env.single_observation_space,
                            runner.module.observation_space),
            local_env_runner=False,
        )
    finally:
        algo.stop()
    assert result["training_iteration"] == 1
    assert result["num_env_steps_sampled_lifetime"] >= 160
    assert np.isfinite(result["env_runners"]["episode_return_mean"])  # 40-step episodes ended on both envs
    (vector_env, dict_space, module_space), = spaces
    assert vector_env == "ShapeServoVectorEnv"  # the ids' own vector env, in the remote env runner
    flat = sum(int(np.prod(s.shape)) for s in dict_space.spaces.values())
    assert module_space.shape == (flat,)  # the policy sees the flattened Dict observation
