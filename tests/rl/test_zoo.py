"""rl-baselines3-zoo files (baselines/rl/zoo.py): generated from hyperparams.py, committed, read and trained."""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

import shapeservo_gym
from baselines.rl.hyperparams import ALGO_NAMES, BUDGET, get_hyperparams, is_her
from baselines.rl.zoo import ZOO_ALGOS, ZOO_DIR, stale_zoo_files, write_zoo_files, zoo_block, zoo_yaml

REPO = Path(__file__).resolve().parents[2]
ENV = "ShapeServo/RigidBox-v1"


def test_the_committed_zoo_files_are_what_the_generator_writes():
    assert ZOO_DIR == REPO / "baselines" / "rl" / "zoo"
    stale = stale_zoo_files()
    assert not stale, "stale zoo files, run `shapeservo zoo-files`:\n" + "\n".join(stale.values())
    assert sorted(p.name for p in ZOO_DIR.glob("*.yml")) == sorted(f"{a}.yml" for a in ALGO_NAMES)


def test_zoo_files_cli_writes_and_checks(tmp_path, capsys):
    from baselines.cli import main

    run = ["zoo-files", "--out", str(tmp_path)]
    assert main([*run, "--check"]) == 1 and "stale file(s)" in capsys.readouterr().out
    assert main(run) == 0 and "--algo tqc" in capsys.readouterr().out
    assert (tmp_path / "tqc_her.yml").read_text() == zoo_yaml("tqc_her")
    assert main([*run, "--check"]) == 0 and "up to date" in capsys.readouterr().out


@pytest.mark.parametrize("algo", ALGO_NAMES)
def test_a_zoo_block_is_the_hyperparameter_block(algo, tmp_path):
    write_zoo_files(tmp_path, [algo])
    blocks = yaml.safe_load((tmp_path / f"{algo}.yml").read_text())
    assert list(blocks) == list(shapeservo_gym.ENV_IDS)
    for env_id, block in blocks.items():
        hp = get_hyperparams(algo, env_id)
        assert block == zoo_block(algo, env_id)
        assert block["n_timesteps"] == BUDGET and block["policy"] == "MultiInputPolicy"
        assert block["normalize"] == {
            "norm_obs": True, "norm_reward": False, "norm_obs_keys": ["observation", "achieved_goal", "desired_goal"]
        }
        assert (block.get("replay_buffer_class") == "HerReplayBuffer") == is_her(algo)
        assert block.get("env_kwargs", {}) == hp.get("env_kwargs", {})
        for key, value in hp.items():
            if key not in ("normalize", "env_kwargs"):
                assert block[key] == value, (algo, env_id, key)


def _manager(algo: str, tmp_path: Path, **kwargs):
    exp_manager = pytest.importorskip("rl_zoo3.exp_manager")
    return exp_manager.ExperimentManager(
        argparse.Namespace(), ZOO_ALGOS[algo], ENV, str(tmp_path), config=str(ZOO_DIR / f"{algo}.yml"),
        verbose=0, eval_freq=-1, **kwargs,
    )


@pytest.mark.parametrize("algo", ALGO_NAMES)
def test_the_zoo_reads_every_file(algo, tmp_path):
    manager = _manager(algo, tmp_path)
    hyperparams, saved = manager.read_hyperparameters()
    processed, *_ = manager._preprocess_hyperparams(hyperparams)
    assert manager.n_timesteps == BUDGET and manager.normalize is True
    assert manager.normalize_kwargs["norm_reward"] is False and manager.normalize_kwargs["gamma"] == 0.98
    assert manager.monitor_kwargs == {"info_keywords": ("is_success",)}
    assert manager.env_kwargs == get_hyperparams(algo, ENV).get("env_kwargs", {})
    if is_her(algo):
        from stable_baselines3 import HerReplayBuffer

        assert processed["replay_buffer_class"] is HerReplayBuffer


def test_the_zoo_builds_tqc_her_with_her_and_the_observation_statistics(tmp_path):
    from sb3_contrib import TQC
    from stable_baselines3 import HerReplayBuffer
    from stable_baselines3.common.vec_env import VecNormalize

    manager = _manager("tqc_her", tmp_path, hyperparams={"buffer_size": 1_000})
    model, _ = manager.setup_experiment()
    try:
        assert isinstance(model, TQC) and isinstance(model.replay_buffer, HerReplayBuffer)
        assert isinstance(model.get_env(), VecNormalize) and not model.get_env().norm_reward
        assert model.get_env().get_attr("terminate_on_success") == [False]
        assert model.policy_kwargs["n_quantiles"] == 25
    finally:
        model.get_env().close()


def test_the_zoo_trains_tqc_her_a_few_hundred_steps(tmp_path):
    pytest.importorskip("rl_zoo3")
    cmd = [
        sys.executable, "-m", "rl_zoo3.train", "--algo", "tqc", "--env", ENV, "--gym-packages", "shapeservo_gym",
        "--conf-file", str(ZOO_DIR / "tqc_her.yml"), "-n", "300", "-f", str(tmp_path), "--eval-freq", "-1",
        "--num-threads", "1", "--seed", "0",
        "--hyperparams", "learning_starts:100", "buffer_size:1000", "batch_size:32", "train_freq:4", "gradient_steps:1",
        "policy_kwargs:dict(net_arch=[16,16],n_critics=2,n_quantiles=5)",
        "--env-kwargs", "max_episode_steps:50", "terminate_on_success:False",
    ]
    done = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    run = tmp_path / "tqc" / "ShapeServo-RigidBox-v1_1"
    assert (run / "ShapeServo-RigidBox-v1.zip").exists()
    assert (run / "ShapeServo-RigidBox-v1" / "vecnormalize.pkl").exists()
    assert "is_success" in (run / "0.monitor.csv").read_text().splitlines()[1]
