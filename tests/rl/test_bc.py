"""Behaviour cloning (baselines/rl/bc.py), demo pre-filled replay buffers (baselines/rl/demos.py), ``shapeservo bc``.

Datasets are written under a tmp Minari root only; episodes are a few dozen steps.
"""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest
import torch

minari = pytest.importorskip("minari")
pytest.importorskip("h5py")

from stable_baselines3 import HerReplayBuffer  # noqa: E402
from stable_baselines3.common.buffers import DictReplayBuffer  # noqa: E402
from stable_baselines3.common.vec_env import DummyVecEnv  # noqa: E402

from baselines import datasets as ds  # noqa: E402
from baselines.controllers import CONTROLLERS  # noqa: E402
from baselines.evaluation import EVAL_ENV_KWARGS, run_episode  # noqa: E402
from baselines.rl.bc import (  # noqa: E402
    BCConfig,
    BCPolicy,
    Demonstrations,
    flatten_observation,
    load_demonstrations,
    split_episodes,
    train_bc,
)
from baselines.rl.demos import prefill_replay_buffer  # noqa: E402
from baselines.rl.training import TrainConfig, train  # noqa: E402

ENV = "ShapeServo/RigidBox-v1"
OBS_DIM, ACT_DIM = 36, 6


class PushOut:
    """Both grippers pushed along +x until the box leaves the view (a failure)."""

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.array([1, 0, 0, 1, 0, 0], dtype=np.float32), state


@pytest.fixture(autouse=True)
def one_thread():
    """Small fits run fastest (and alike) on one torch thread."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    """A RigidBox dataset: 2 FTSMC episodes cut at 20 steps (truncated) and one that fails (out of view)."""
    root = tmp_path_factory.mktemp("minari")
    env = gym.make(ENV, **EVAL_ENV_KWARGS)
    ftsmc = CONTROLLERS["FTSMC"].from_env(env)
    episodes = [ds.record_episode(env, ftsmc, 3000, max_steps=20), ds.record_episode(env, ftsmc, 3001, max_steps=20),
                ds.record_episode(env, PushOut(), 3002)]
    env.close()
    with ds.datasets_root(root):
        ds.write_dataset("shapeservo/rigidbox/test-v0", episodes, ENV, algorithm_name="test", ref_min_score=-1.0,
                         ref_max_score=0.0, description="test")
        data = minari.load_dataset("shapeservo/rigidbox/test-v0")
    return root, data


def linear_demos(n_episodes=20, steps=50, noise=0.0, seed=0):
    """Episodes of the expert ``a = W x + b (+ noise)``, ``x ~ U(-1, 1)^36``; returns (demos, W, b)."""
    rng = np.random.default_rng(seed)
    w = rng.normal(0, 0.05, (ACT_DIM, OBS_DIM))
    b = rng.uniform(-0.2, 0.2, ACT_DIM)
    obs = [rng.uniform(-1, 1, (steps, OBS_DIM)).astype(np.float32) for _ in range(n_episodes)]
    acts = [(o @ w.T + b + noise * rng.normal(size=(steps, ACT_DIM))).astype(np.float32) for o in obs]
    return Demonstrations(obs, acts), w, b


def test_a_linear_policy_matches_the_least_squares_solution():
    demos, w, b = linear_demos(noise=0.05)
    cfg = BCConfig(hidden=(), learning_rate=2e-2, batch_size=1000, max_epochs=300, val_fraction=0.0)  # full batch
    policy = BCPolicy(OBS_DIM, ACT_DIM, cfg).fit(demos)
    x, y = np.concatenate(demos.obs), np.concatenate(demos.actions)
    xa = np.hstack([x, np.ones((len(x), 1))])
    coef = np.linalg.lstsq(xa, y, rcond=None)[0]  # the minimiser of the MSE over linear policies
    test = np.random.default_rng(1).uniform(-1, 1, (200, OBS_DIM)).astype(np.float32)
    pred, _ = policy.predict(test)
    ols = np.hstack([test, np.ones((200, 1))]) @ coef
    assert np.max(np.abs(pred - ols)) < 1e-4
    assert np.max(np.abs(pred - (test @ w.T + b))) < 0.05  # and close to the expert itself
    assert policy.info["best_val_loss"] is None and policy.info["epochs"] == 300


def test_an_mlp_fits_the_expert_and_stops_early():
    demos, w, b = linear_demos()
    cfg = BCConfig(hidden=(32, 32), learning_rate=1e-2, batch_size=128, max_epochs=300, patience=3)
    policy = BCPolicy(OBS_DIM, ACT_DIM, cfg).fit(demos)
    info = policy.info
    assert len(info["val_episodes"]) == 4 and not set(info["val_episodes"]) & set(info["train_episodes"])
    assert info["best_val_loss"] < 1e-3
    assert info["epochs"] < 300 and info["epochs"] - info["best_epoch"] == 3  # stopped by the patience
    assert info["best_val_loss"] == min(h["val_loss"] for h in info["history"])


def test_fits_are_deterministic_under_a_seed():
    demos, _, _ = linear_demos(n_episodes=6, steps=30)
    cfg = BCConfig(hidden=(16,), max_epochs=5)
    a, b = (BCPolicy(OBS_DIM, ACT_DIM, cfg).fit(demos) for _ in range(2))
    torch.manual_seed(123)  # the global RNG does not matter
    c = BCPolicy(OBS_DIM, ACT_DIM, cfg).fit(demos)
    other = BCPolicy(OBS_DIM, ACT_DIM, BCConfig(hidden=(16,), max_epochs=5, seed=1)).fit(demos)
    for key, value in a.net.state_dict().items():
        assert torch.equal(value, b.net.state_dict()[key]) and torch.equal(value, c.net.state_dict()[key])
    assert not torch.equal(a.net.body[0].weight, other.net.body[0].weight)
    assert split_episodes(10, 0.2, 0) == split_episodes(10, 0.2, 0) != split_episodes(10, 0.2, 1)


def test_save_load_round_trip_gives_identical_actions(tmp_path):
    demos, _, _ = linear_demos(n_episodes=4, steps=20)
    policy = BCPolicy(OBS_DIM, ACT_DIM, BCConfig(hidden=(8,), max_epochs=3), name="BC-test").fit(demos)
    policy.save(tmp_path / "bc")
    loaded = BCPolicy.load(tmp_path / "bc")
    x = np.random.default_rng(0).uniform(-1, 1, (50, OBS_DIM)).astype(np.float32)
    np.testing.assert_array_equal(policy.predict(x)[0], loaded.predict(x)[0])
    assert loaded.config == policy.config and loaded.name == "BC-test" and loaded.info["epochs"] == 3
    assert json.loads((tmp_path / "bc" / "config.json").read_text())["obs_keys"] == [
        "observation", "achieved_goal", "desired_goal"]
    with pytest.raises(FileNotFoundError, match="path"):
        BCPolicy.load(tmp_path / "nothing")


def test_predict_shapes_batches_and_clips():
    env = gym.make(ENV)
    obs, _ = env.reset(seed=0)
    env.close()
    policy = BCPolicy(OBS_DIM, ACT_DIM, BCConfig(hidden=(8,)))
    with torch.no_grad():
        policy.net.body[-1].bias.fill_(5.0)  # far outside [-1, 1]
    action, state = policy.predict(obs, state="s")
    assert action.shape == (6,) and action.dtype == np.float32 and state == "s"
    np.testing.assert_array_equal(action, np.ones(6, dtype=np.float32))
    batch = {k: np.stack([v, v, v]) for k, v in obs.items()}
    actions, _ = policy.predict(batch)
    assert actions.shape == (3, 6) and np.all(np.abs(actions) <= 1)
    assert flatten_observation(obs).shape == (OBS_DIM,)


def test_bc_on_a_dataset_goes_through_the_harness(dataset):
    _, data = dataset
    demos = load_demonstrations(data)
    assert demos.transitions == 40 + len(data[2].actions) and demos.failed == [False, False, True]
    assert demos.sources == ["shapeservo/rigidbox/test-v0"]
    first = flatten_observation({k: v[0] for k, v in data[0].observations.items()})
    np.testing.assert_array_equal(demos.obs[0][0], first)
    policy = train_bc(data, BCConfig(hidden=(16,), max_epochs=3, val_fraction=0.5))
    assert policy.info["skipped_failed"] == 1 and policy.info["train_transitions"] == 20
    env = gym.make(ENV, **EVAL_ENV_KWARGS)
    record = run_episode(env, policy, 1000, policy_name="BC", max_steps=5)
    env.close()
    assert record.steps == 5 and record.policy == "BC" and record.velocities.shape == (5, 6)


@pytest.mark.parametrize(
    ("call", "error", "name"),
    [
        (lambda: BCConfig(hidden=(0,)), ValueError, "hidden"),
        (lambda: BCConfig(hidden=16), TypeError, "hidden"),
        (lambda: BCConfig(learning_rate=0.0), ValueError, "learning_rate"),
        (lambda: BCConfig(batch_size=1.5), TypeError, "batch_size"),
        (lambda: BCConfig(val_fraction=1.0), ValueError, "val_fraction"),
        (lambda: BCConfig(patience=0), ValueError, "patience"),
        (lambda: BCConfig(include_failed=1), TypeError, "include_failed"),
        (lambda: BCPolicy(0), ValueError, "obs_dim"),
        (lambda: BCPolicy(36, config={}), TypeError, "config"),
        (lambda: BCPolicy(36).fit([]), TypeError, "demos"),
        (lambda: BCPolicy(36).predict(np.zeros(35)), ValueError, "observation"),
        (lambda: BCPolicy(36).predict("obs"), TypeError, "observation"),
        (lambda: split_episodes(1, 0.2, 0), ValueError, "val_fraction"),
        (lambda: Demonstrations([np.zeros((3, 36))], []), ValueError, "obs and actions"),
        (lambda: prefill_replay_buffer(object(), "x"), TypeError, "buffer"),
        (lambda: TrainConfig(algo="ppo", env_id="RigidBox", steps=10, demos=("x",)), ValueError, "demos"),
        (lambda: TrainConfig(algo="sac", env_id="RigidBox", steps=10, demos="x"), TypeError, "demos"),
    ],
)
def test_bad_arguments_raise_with_their_name(call, error, name):
    with pytest.raises(error, match=name):
        call()


def her_buffer(size=1_000):
    venv = DummyVecEnv([lambda: gym.make(ENV, **EVAL_ENV_KWARGS)])
    return HerReplayBuffer(size, venv.observation_space, venv.action_space, env=venv)


def test_the_prefilled_buffer_holds_exactly_the_datasets_transitions(dataset):
    _, data = dataset
    buffer = her_buffer()
    stats = prefill_replay_buffer(buffer, data, env_id="RigidBox")
    total = 40 + len(data[2].actions)
    assert stats == {"datasets": ["shapeservo/rigidbox/test-v0"], "episodes": 3, "transitions": total,
                     "failed_episodes": 1}
    assert buffer.size() == data.total_steps == total
    pos = 0
    for ep in data.iterate_episodes():
        n = len(ep.actions)
        sl = slice(pos, pos + n)
        for key, value in ep.observations.items():
            np.testing.assert_array_equal(buffer.observations[key][sl, 0], value[:-1])
            np.testing.assert_array_equal(buffer.next_observations[key][sl, 0], value[1:])
        np.testing.assert_array_equal(buffer.actions[sl, 0], ep.actions)
        np.testing.assert_array_equal(buffer.rewards[sl, 0], ep.rewards.astype(np.float32))
        np.testing.assert_array_equal(buffer.dones[sl, 0], ep.terminations | ep.truncations)
        np.testing.assert_array_equal(buffer.timeouts[sl, 0], ep.truncations & ~ep.terminations)
        assert (buffer.ep_start[sl, 0] == pos).all() and (buffer.ep_length[sl, 0] == n).all()  # finished episodes
        pos += n
    assert buffer.dones[total - 1, 0] == 1 and buffer.timeouts[total - 1, 0] == 0  # the failure: a real termination
    assert buffer.timeouts[19, 0] == 1  # a cut episode: bootstrapped
    assert buffer.sample(16).observations["desired_goal"].shape == (16, 10)  # HER relabels them
    plain = DictReplayBuffer(500, buffer.observation_space, buffer.action_space)
    assert prefill_replay_buffer(plain, [data], include_failed=False)["transitions"] == 40 and plain.size() == 40
    with pytest.raises(ValueError, match="recorded on"):
        prefill_replay_buffer(her_buffer(), data, env_id="ElasticCable")
    with pytest.raises(ValueError, match="buffer_size"):
        prefill_replay_buffer(her_buffer(100), data)


def test_training_with_demos_records_them(dataset, tmp_path, monkeypatch):
    root, data = dataset
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(root))
    hp = {"learning_starts": 50, "batch_size": 16, "buffer_size": 1_000, "train_freq": 8, "gradient_steps": 1,
          "policy_kwargs": {"net_arch": [8, 8]}}
    config = TrainConfig(algo="sac_her", env_id="RigidBox", steps=80, out=tmp_path, vec_env="dummy", hyperparams=hp,
                         env_kwargs={"max_episode_steps": 50}, eval_freq=0, checkpoint_freq=0, progress=False,
                         demos=["shapeservo/rigidbox/test-v0"])
    assert config.demos == ("shapeservo/rigidbox/test-v0",)
    result = train(config)
    saved = json.loads(result.layout.config.read_text())
    assert saved["demos"]["transitions"] == data.total_steps and saved["demos"]["episodes"] == 3
    plain = TrainConfig(algo="sac_her", env_id="RigidBox", steps=80, out=tmp_path / "plain", vec_env="dummy",
                        hyperparams=hp, env_kwargs={"max_episode_steps": 50}, eval_freq=0, checkpoint_freq=0,
                        progress=False)
    assert "demos" not in json.loads(train(plain).layout.config.read_text())  # unchanged without demos


def test_the_bc_cli_builds_datasets_trains_scores_and_reports(tmp_path, capsys):
    from baselines.cli import main

    report = tmp_path / "bc.md"
    args = ["bc", "--objects", "RigidBox", "--episodes", "2", "--seeds", "1", "--max-steps", "8", "--epochs", "2",
            "--hidden", "8", "--val-fraction", "0.5", "--root", str(tmp_path / "minari"), "--out", str(tmp_path / "o"),
            "--report", str(report)]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "recording 1 dataset(s) of FTSMC" in out and "held BC" in out
    text = report.read_text()
    assert "`shapeservo bc --objects RigidBox" in text and "| RigidBox | 0/1 (0%) |" in text
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["results"][0]["dataset"]["episodes"] == 2 and summary["datasets"]["built"] == ["RigidBox"]
    assert BCPolicy.load(tmp_path / "o" / "RigidBox").config.hidden == (8,)
    beside = json.loads((tmp_path / "bc" / "summary.json").read_text())  # beside the report: what docs/rl.md quotes
    assert beside["results"] == summary["results"] and beside["figure"] == "bc/bc_losses.png"
    from baselines.rl.report import demos_lines

    section = "\n".join(demos_lines(beside, "bc/summary.json"))
    assert "| RigidBox | BC | 0/1 (0%) |" in section and "`shapeservo bc --objects RigidBox" in section
    page = report.read_text()
    report.unlink()
    assert main(["bc", "--from-json", str(tmp_path / "bc" / "summary.json"), "--report", str(report)]) == 0
    assert report.read_text() == page  # the same page again, from the saved numbers alone
    assert main(args) == 0 and "recording" not in capsys.readouterr().out  # the dataset is found the second time


def test_the_report_names_the_reused_models_only():
    from baselines.cli.bc import _reused_sentence

    fresh, old = {"name": "SAC+HER + demos", "reused": False}, {"name": "SAC+HER", "reused": True}
    assert _reused_sentence([fresh, dict(fresh, name="SAC+HER")]) == ""
    assert _reused_sentence([fresh, old]).startswith(" SAC+HER was trained by an earlier run")
    assert "The models were trained by an earlier run" in _reused_sentence([old, dict(old, name="x")])


def test_a_finished_rl_run_is_reused_only_for_the_same_steps_and_demos(tmp_path):
    from types import SimpleNamespace

    from baselines.cli.bc import _check_reusable

    config = tmp_path / "config.json"
    layout = SimpleNamespace(root=tmp_path, config=config)
    demos = {"datasets": ["shapeservo/elasticcable/ftsmc-v2"], "episodes": 30}
    config.write_text(json.dumps({"steps": 200, "demos": demos}))
    _check_reusable(layout, 200, ("shapeservo/elasticcable/ftsmc-v2",))  # the same run: reused
    stale = r"on demos \['shapeservo/elasticcable/ftsmc-v2'\], not 200 on \['shapeservo/elasticcable/ftsmc-v1'\]"
    with pytest.raises(ValueError, match=stale):
        _check_reusable(layout, 200, ("shapeservo/elasticcable/ftsmc-v1",))  # other demonstrations
    with pytest.raises(ValueError, match="holds a run of 200 steps"):
        _check_reusable(layout, 300, ("shapeservo/elasticcable/ftsmc-v2",))
    config.write_text(json.dumps({"steps": 200}))  # a run without demos
    _check_reusable(layout, 200, ())
    with pytest.raises(ValueError, match=r"on demos \[\], not 200"):
        _check_reusable(layout, 200, ("shapeservo/elasticcable/ftsmc-v2",))


def test_the_demos_run_folder_is_keyed_by_the_dataset(tmp_path, monkeypatch):
    import argparse

    import baselines.cli.bc as bc
    import baselines.rl.training as training

    roots = []

    def fake_train(config):
        roots.append(config.layout.root)
        raise RuntimeError("stop")  # only the folder is tested here

    monkeypatch.setattr(training, "train", fake_train)
    args = argparse.Namespace(out=tmp_path, rl_steps=10, train_seed=0, torch_threads=1, root=None, max_steps=None)
    with pytest.raises(RuntimeError, match="stop"):
        bc._rl_runs(args, "ElasticCable", "shapeservo/elasticcable/ftsmc-v2", [1000])
    assert roots == [tmp_path / "rl" / "demos" / "ftsmc-v2" / "sac_her" / "ElasticCable" / "seed0"]
