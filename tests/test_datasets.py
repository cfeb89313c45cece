"""Minari demonstration datasets (baselines/datasets.py, ``shapeservo datasets``): written in a tmp root only."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

minari = pytest.importorskip("minari")
pytest.importorskip("h5py")

from baselines import datasets as ds  # noqa: E402
from baselines.controllers import CONTROLLERS  # noqa: E402
from baselines.evaluation import EVAL_ENV_KWARGS, task_seeds, tuning_seeds  # noqa: E402

ENV = "ShapeServo/RigidBox-v1"


class PushOut:
    """Both grippers pushed along +x until the object leaves the view (RigidBox: after 97 steps)."""

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.array([1, 0, 0, 1, 0, 0], dtype=np.float32), state


@pytest.fixture
def root(tmp_path, monkeypatch):
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "minari"))
    return tmp_path / "minari"


def test_two_episodes_with_a_failure_load_and_replay(root):
    env = gym.make(ENV, **EVAL_ENV_KWARGS)
    episodes = [
        ds.record_episode(env, CONTROLLERS["FTSMC"].from_env(env), 3000, max_steps=30),
        ds.record_episode(env, PushOut(), 3001),
    ]
    env.close()
    did = ds.dataset_id(ENV, "test")
    assert did == "shapeservo/rigidbox/test-v6"
    ds.write_dataset(did, episodes, ENV, algorithm_name="test", ref_min_score=-30.0, ref_max_score=-10.0,
                    description="two episodes")
    assert (root / "shapeservo" / "rigidbox" / "test-v6" / "data" / "main_data.hdf5").exists()

    data = minari.load_dataset(did)
    assert data.total_episodes == 2 and data.total_steps == 30 + 97
    meta = list(data.storage.get_episode_metadata([0, 1]))
    assert [m["seed"] for m in meta] == [3000, 3001]
    assert [bool(m["failed"]) for m in meta] == [False, True] and int(meta[1]["failure"]) == 1
    ok, failed = data[0], data[1]
    assert ok.truncations[-1] and not ok.terminations[-1]  # cut by max_steps: truncated, as Minari's rule
    assert failed.terminations[-1] and not failed.terminations[:-1].any()  # ended by the failure only
    assert failed.infos["failure"][-1] == ds.FAILURE_CODES["out_of_view"] and failed.infos["failure"][0] == 0
    for ep in (ok, failed):  # every key at every step (reset included), fixed shapes and dtypes
        n = len(ep) + 1
        assert set(ep.infos) == set(ds.INFO_KEYS)
        assert ep.infos["features"].shape == (n, 10) and ep.infos["gripper_poses"].shape == (n, 2, 3)
        assert ep.infos["failure"].dtype == np.int64 and ep.infos["grasp_slip"].dtype == bool
        assert ep.actions.dtype == np.float32 and ep.observations["observation"].shape == (n, 16)
        np.testing.assert_allclose(-ep.infos["shape_error"][1:], ep.rewards, rtol=1e-6)
    assert data.storage.metadata["ref_min_score"] == -30.0
    np.testing.assert_allclose(minari.get_normalized_score(data, np.array([-20.0])), [0.5])

    env = data.recover_environment(eval_env=True)
    assert env.spec.id == ENV and env.spec.kwargs["terminate_on_success"] is False
    assert data.recover_environment().spec.kwargs == env.spec.kwargs
    for ep, seed in ((ok, 3000), (failed, 3001)):
        obs, _ = env.reset(seed=seed)
        for key in obs:
            np.testing.assert_array_equal(obs[key], ep.observations[key][0])
        for k in range(min(len(ep), 25)):  # replay the first actions: the same observations, bit for bit
            obs, reward, terminated, _, _ = env.step(ep.actions[k])
            for key in obs:
                np.testing.assert_array_equal(obs[key], ep.observations[key][k + 1])
            assert reward == ep.rewards[k] and terminated == ep.terminations[k]
    env.close()


def test_make_datasets_writes_one_dataset_per_object_and_controller(tmp_path):
    root = tmp_path / "elsewhere"
    lines = []
    rows = ds.make_datasets(["RigidBox"], ["FTSMC", "RLS"], 2, root=root, contours=True, max_steps=10,
                           progress=lines.append, command="shapeservo datasets ...")
    assert [r["dataset_id"] for r in rows] == ["shapeservo/rigidbox/ftsmc-v6", "shapeservo/rigidbox/rls-v6"]
    assert len(lines) == 2 and "2 episodes" in lines[0]
    best = max(r["mean_return"] for r in rows)
    for row in rows:
        assert row["ref_max_score"] == best and row["ref_min_score"] == rows[0]["ref_min_score"]
        metadata = json.loads((root / row["dataset_id"] / "data" / "metadata.json").read_text())
        assert metadata["ref_max_score"] == best and metadata["eval_env_spec"]
        assert metadata["shapeservo"]["task_seeds"] == [3000, 3001]
        assert metadata["shapeservo"]["failure_codes"]["out_of_view"] == 1
        assert metadata["shapeservo"]["command"] == "shapeservo datasets ..."
        assert "Quick check" in metadata["description"] and metadata["requirements"][0].startswith("shapeservo-gym==")
    with ds.datasets_root(root):
        ep = minari.load_dataset(rows[0]["dataset_id"])[0]
    assert ep.infos["contour"].shape == (11, 300, 2) and ep.infos["contour"].dtype == np.float32
    with pytest.raises(ValueError, match="--overwrite"):
        ds.make_datasets(["RigidBox"], ["FTSMC"], 1, root=root, max_steps=2)
    ds.make_datasets(["RigidBox"], ["FTSMC"], 1, root=root, max_steps=2, overwrite=True)
    with ds.datasets_root(root):
        assert minari.load_dataset("shapeservo/rigidbox/ftsmc-v6").total_episodes == 1
    with pytest.raises(ValueError, match="controllers"):
        ds.make_datasets(["RigidBox"], ["PID"], 1, root=root)


def test_the_datasets_cli(tmp_path, capsys):
    from baselines.cli import main

    args = ["datasets", "--objects", "RigidBox", "--controllers", "LSMC", "--episodes", "1", "--max-steps", "3",
            "--root", str(tmp_path)]
    assert main(args) == 0
    assert "shapeservo/rigidbox/lsmc-v6: 1 episodes" in capsys.readouterr().out
    with pytest.raises(SystemExit, match="--overwrite"):
        main(args)


def test_seeds_codes_and_ids():
    seeds = ds.dataset_seeds(1000)
    assert seeds[0] == 3000 and not set(seeds) & (set(task_seeds(1000)) | set(tuning_seeds(1000)))
    with pytest.raises(ValueError):
        ds.dataset_seeds(1001)
    assert ds.failure_code(None) == 0 and ds.failure_code("physics") == 2 and ds.failure_code("new") == ds.OTHER_FAILURE
    assert ds.DATASET_VERSION == 6
    for name in CONTROLLERS:
        assert minari.dataset.minari_dataset.parse_dataset_id(ds.dataset_id("ElasticCable", name)) == (
            "shapeservo/elasticcable", name.lower(), ds.DATASET_VERSION,
        )


def test_the_step_data_callback_works_with_the_data_collector(tmp_path, monkeypatch):
    pytest.importorskip("jax")  # minari's DataCollector needs its `create` extra
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    env = minari.DataCollector(gym.make(ENV, **EVAL_ENV_KWARGS), step_data_callback=ds.StepData, record_infos=True)
    env.reset(seed=0)
    for _ in range(3):
        env.step(np.zeros(6, dtype=np.float32))
    data = env.create_dataset("shapeservo/rigidbox/collector-v0", eval_env=ENV, algorithm_name="zero",
                              author="t", author_email="t", code_permalink="t", description="t")
    assert set(data[0].infos) == set(ds.INFO_KEYS)
    env.close()
