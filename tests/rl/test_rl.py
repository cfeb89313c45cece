"""RL baselines: train / save / load / predict for every algorithm, HER relabelling, resume, report.

Every run here is a few hundred steps with [16, 16] networks on 50-step episodes: it tests the plumbing,
not learning.
"""

import csv
import json
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import SAC, HerReplayBuffer

import shapeservo_gym
from baselines.evaluation import run_episode, task_seeds
from baselines.rl import (
    ALGO_NAMES,
    TrainConfig,
    get_hyperparams,
    load_agent,
    make_vec_env,
    resolve_env_id,
    train,
)
from baselines.rl.agent import AgentPolicy
from baselines.rl.callbacks import EVAL_COLUMNS, CheckpointSaver, TaskEvalCallback, TqdmProgress
from baselines.rl.envs import train_env_seed
from baselines.rl.hyperparams import check_algo
from baselines.rl.layout import RunLayout
from baselines.rl.training import algo_kwargs, make_action_noise

ENV = "ShapeServo/ElasticCable-v1"
EPISODE = 50  # max_episode_steps of the training envs in these tests
STEPS = 300
NET = {"net_arch": [16, 16]}
OFF = {"learning_starts": 100, "batch_size": 32, "buffer_size": 2_000, "train_freq": 4, "gradient_steps": 1}
TINY = {
    "ppo": {"n_envs": 2, "n_steps": 64, "batch_size": 64, "n_epochs": 2, "policy_kwargs": NET},
    "sac": {**OFF, "policy_kwargs": NET},
    "td3": {**OFF, "policy_kwargs": NET},
    "sac_her": {**OFF, "policy_kwargs": NET},
    "tqc_her": {**OFF, "policy_kwargs": {**NET, "n_critics": 2, "n_quantiles": 5}},
}
REPO = Path(__file__).resolve().parents[2]


def tiny_config(algo, out, **kwargs):
    defaults = dict(
        algo=algo,
        env_id="ElasticCable",
        steps=STEPS,
        seed=0,
        out=out,
        vec_env="dummy",
        hyperparams=TINY[algo],
        env_kwargs={"max_episode_steps": EPISODE},
        eval_freq=150,
        n_eval_seeds=2,
        eval_max_steps=5,
        checkpoint_freq=100,
        progress=False,
    )
    defaults.update(kwargs)
    return TrainConfig(**defaults)


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """One tiny run of every algorithm: algo -> TrainResult."""
    out = tmp_path_factory.mktemp("runs")
    return {algo: train(tiny_config(algo, out)) for algo in ALGO_NAMES}


# ---------------------------------------------------------------------------------------------- validation
def test_unknown_algo_or_env_raises_value_error(tmp_path):
    with pytest.raises(ValueError, match="^algo must be one of .*, got 'a2c'"):
        TrainConfig(algo="a2c", env_id="ElasticCable", steps=10, out=tmp_path)
    with pytest.raises(ValueError, match="unknown environment 'Rope'"):
        TrainConfig(algo="sac", env_id="Rope", steps=10, out=tmp_path)
    with pytest.raises(ValueError, match="^algo must be one of"):
        get_hyperparams("dqn", ENV)
    with pytest.raises(TypeError, match="^algo must be a str"):
        check_algo(None)
    with pytest.raises(ValueError, match="unknown environment"):
        get_hyperparams("sac", "ShapeServo/Rope-v1")
    with pytest.raises(ValueError, match="unknown hyperparameter"):
        algo_kwargs("sac", {**get_hyperparams("sac", ENV), "n_step": 3}, 6)
    with pytest.raises(ValueError, match="steps"):
        TrainConfig(algo="sac", env_id="ElasticCable", steps=0, out=tmp_path)


@pytest.mark.parametrize(
    ("kwargs", "error", "name"),
    [
        ({"steps": True}, TypeError, "steps"),
        ({"steps": 10.0}, TypeError, "steps"),
        ({"steps": 0}, ValueError, "steps"),
        ({"n_eval_seeds": 0}, ValueError, "n_eval_seeds"),
        ({"seed": -1}, ValueError, "seed"),
        ({"seed": "0"}, TypeError, "seed"),
        ({"eval_freq": -1}, ValueError, "eval_freq"),
        ({"checkpoint_freq": 1.5}, TypeError, "checkpoint_freq"),
        ({"n_envs": 0}, ValueError, "n_envs"),
        ({"n_envs": True}, TypeError, "n_envs"),
        ({"eval_max_steps": 0}, ValueError, "eval_max_steps"),
        ({"torch_threads": -1}, ValueError, "torch_threads"),
        ({"verbose": True}, TypeError, "verbose"),
        ({"resume": 1}, TypeError, "resume"),
        ({"progress": "no"}, TypeError, "progress"),
        ({"vec_env": "fork"}, ValueError, "vec_env"),
        ({"vec_env": None}, TypeError, "vec_env"),
    ],
)
def test_train_config_arguments_follow_the_rule(tmp_path, kwargs, error, name):
    with pytest.raises(error, match=f"^{name}"):
        TrainConfig(**{"algo": "sac", "env_id": "ElasticCable", "steps": 10, "out": tmp_path, **kwargs})


def test_train_config_keeps_python_ints():
    config = TrainConfig(algo="sac", env_id="ElasticCable", steps=np.int64(10), seed=np.int32(2), n_envs=np.int64(1))
    assert (config.steps, config.seed, config.n_envs) == (10, 2, 1)
    assert type(config.steps) is int and type(config.seed) is int and type(config.n_envs) is int


@pytest.mark.parametrize(
    ("call", "error", "name"),
    [
        (lambda: make_action_noise("uniform", 0.1, 6), ValueError, "noise_type"),
        (lambda: make_action_noise(1, 0.1, 6), TypeError, "noise_type"),
        (lambda: make_action_noise("normal", True, 6), TypeError, "noise_std"),
        (lambda: make_action_noise("normal", float("nan"), 6), ValueError, "noise_std"),
        (lambda: make_action_noise("normal", -0.1, 6), ValueError, "noise_std"),
        (lambda: make_action_noise("normal", 0.1, 6.0), TypeError, "n_actions"),
        (lambda: train_env_seed(True), TypeError, "seed"),
        (lambda: train_env_seed(-1), ValueError, "seed"),
        (lambda: train_env_seed(0, 1.0), TypeError, "start_timestep"),
        (lambda: make_vec_env(ENV, 0), ValueError, "n_envs"),
        (lambda: make_vec_env(ENV, 2.0), TypeError, "n_envs"),
        (lambda: make_vec_env(ENV, 1, vec_env="fork"), ValueError, "vec_env"),
        (lambda: TaskEvalCallback(None, [], -1, Path("eval.csv")), ValueError, "eval_freq"),
        (lambda: TaskEvalCallback(None, [], 10, Path("eval.csv"), max_steps=0), ValueError, "max_steps"),
        (lambda: TaskEvalCallback(None, [], 10, Path("eval.csv"), wall_offset="1"), TypeError, "wall_offset"),
        (lambda: CheckpointSaver(RunLayout(Path("run")), 1.5, False), TypeError, "save_freq"),
        (lambda: CheckpointSaver(RunLayout(Path("run")), -1, False), ValueError, "save_freq"),
        (lambda: CheckpointSaver(RunLayout(Path("run")), 10, 1), TypeError, "save_replay_buffer"),
        (lambda: TqdmProgress(disable=0), TypeError, "disable"),
    ],
)
def test_rl_helpers_arguments_follow_the_rule(call, error, name):
    with pytest.raises(error, match=f"^{name}"):
        call()


def test_env_ids_resolve_both_ways():
    for name, env_id in zip(shapeservo_gym.OBJECT_NAMES, shapeservo_gym.ENV_IDS):
        assert resolve_env_id(name) == resolve_env_id(env_id) == env_id


@pytest.mark.parametrize("algo", ALGO_NAMES)
def test_hyperparams_are_valid_for_every_id(algo):
    for env_id in shapeservo_gym.ENV_IDS:
        hp = get_hyperparams(algo, env_id)
        kwargs = algo_kwargs(algo, hp, 6)  # raises on a misspelled constructor argument
        assert kwargs["policy"] == "MultiInputPolicy"
        assert hp["n_envs"] >= 1
    hp = get_hyperparams(algo, ENV, {"learning_rate": 1e-5})
    hp["policy_kwargs"]["net_arch"] = "changed"
    assert get_hyperparams(algo, ENV)["policy_kwargs"]["net_arch"] != "changed"  # a fresh copy each time
    assert hp["learning_rate"] == 1e-5
    assert check_algo(algo) == algo


def test_training_env_seeds_avoid_the_task_seeds():
    seeds = {train_env_seed(s, t) + r for s in range(20) for t in (0, 25_000, 50_000) for r in range(8)}
    assert not seeds & set(task_seeds(100))
    assert train_env_seed(0, 0) == train_env_seed(0, 0) != train_env_seed(1, 0)


# ------------------------------------------------------------------------------------- train, save, load
@pytest.mark.parametrize("algo", ALGO_NAMES)
def test_train_save_load_predict(trained, algo):
    result = trained[algo]
    layout = result.layout
    assert result.timesteps >= STEPS
    assert layout.final_model.exists()
    assert (layout.root / "final_vecnormalize.pkl").exists()
    assert list(layout.tb_dir.glob(f"{algo}_1/events.out.tfevents.*"))
    assert list(layout.monitor_dir.glob("*.monitor.csv"))
    config = json.loads(layout.config.read_text())
    assert config["algo"] == algo and config["hyperparams"]["policy_kwargs"] == TINY[algo]["policy_kwargs"]
    assert layout.checkpoint_steps()[:3] == [100, 200, 300]
    buffers = sorted(layout.checkpoint_dir.glob("replay_buffer_*"))
    assert len(buffers) == (algo != "ppo")  # only the newest buffer is kept, and only off-policy has one

    agent = load_agent(layout.root, ENV)
    assert isinstance(agent, AgentPolicy) and agent.normalizer is not None
    assert not agent.normalizer.training
    env = gym.make(ENV)
    obs, _ = env.reset(seed=task_seeds(1)[0])
    action, state = agent.predict(obs, deterministic=True)
    assert action.shape == (6,) and env.action_space.contains(action.astype(np.float32))
    assert state is None
    again, _ = load_agent(layout.final_model).predict(obs, deterministic=True)  # a .zip path works too
    np.testing.assert_array_equal(action, again)

    record = run_episode(env, agent, task_seeds(1)[0], policy_name=agent.name, max_steps=8)
    env.close()
    assert record.steps <= 8 and len(record.errors) == record.steps + 1
    row = record.summary()
    assert row["policy"] == agent.name and np.isfinite(row["IAE"])


def test_tqc_her_loads_with_its_replay_buffer_and_resumes(trained, tmp_path):
    from sb3_contrib import TQC

    layout = trained["tqc_her"].layout
    config = json.loads(layout.config.read_text())
    assert config["env_kwargs"] == {"terminate_on_success": False, "max_episode_steps": EPISODE}
    model_path, _, buffer_path = layout.checkpoint(layout.checkpoint_steps()[-1])
    venv = make_vec_env(ENV, 1, env_kwargs=config["env_kwargs"], vec_env="dummy", normalize=True)
    model = TQC.load(str(model_path), env=venv)
    with pytest.warns(UserWarning, match="last trajectory"):  # HER closes the episode the checkpoint cut
        model.load_replay_buffer(str(buffer_path))
    assert isinstance(model.replay_buffer, HerReplayBuffer) and model.replay_buffer.size() > 0
    assert model.policy_kwargs["n_quantiles"] == 5 and model.top_quantiles_to_drop_per_net == 2
    venv.close()
    # the same through train(): a fresh run, then resumed from its checkpoint with the buffer
    train(tiny_config("tqc_her", tmp_path, steps=200, eval_freq=0))
    again = train(tiny_config("tqc_her", tmp_path, steps=260, eval_freq=0, resume=True, hyperparams=None,
                              env_kwargs=None))
    assert (again.start_timestep, again.timesteps) == (200, 260)
    # and the agent goes through the harness on the protocol's env
    agent = load_agent(layout.root)
    assert agent.name == "TQC+HER"
    env = gym.make(ENV, terminate_on_success=False)
    record = run_episode(env, agent, task_seeds(1)[0], policy_name=agent.name, max_steps=6)
    env.close()
    assert record.steps == 6 and set(record.summary()) >= {"held", "reached", "IAE"}


def test_goal_conditioned_algorithms_train_to_hold_by_default():
    from baselines.rl.hyperparams import HER_ALGOS, HOLD_ENV_KWARGS, is_her

    assert HOLD_ENV_KWARGS == {"terminate_on_success": False}
    for algo in ALGO_NAMES:
        env_kwargs = get_hyperparams(algo, ENV).get("env_kwargs", {})
        assert is_her(algo) == (algo in HER_ALGOS) == (env_kwargs.get("terminate_on_success", True) is False)
    # an override replaces the whole dictionary: the old episodes back
    hp = get_hyperparams("sac_her", ENV, {"env_kwargs": {"terminate_on_success": True}})
    assert hp["env_kwargs"] == {"terminate_on_success": True}


def test_a_hold_trained_run_logs_held_and_full_length_evaluations(tmp_path):
    env = gym.make(ENV, terminate_on_success=False, max_episode_steps=EPISODE)
    from stable_baselines3.common.logger import configure

    model = SAC("MultiInputPolicy", make_vec_env(ENV, 1, vec_env="dummy"), policy_kwargs=dict(NET), seed=0)
    model.set_logger(configure(None, []))
    callback = TaskEvalCallback(env, task_seeds(1), 10, tmp_path / "eval.csv")
    callback.init_callback(model)
    callback.evaluate()
    with (tmp_path / "eval.csv").open() as fh:
        (row,) = list(csv.DictReader(fh))
    assert int(row["steps"]) == EPISODE  # no early end at a success: the training env of the HER algorithms
    assert row["held"] in ("0", "1") and int(row["T_max"]) >= 0


def test_read_eval_csv_takes_t_max_from_its_column_and_reads_old_logs(tmp_path):
    from baselines.rl.report import read_eval_csv

    old = tmp_path / "old.csv"
    old.write_text("timesteps,wall_s,task_seed,success,final_error,IAE,steps,failure\n"
                   "0,1,1000,1,0.01,0.5,40,\n0,1,1001,0,0.2,0.9,450,\n")
    (cell,) = read_eval_csv(old).values()
    assert cell["T_max"] == (40 + 450) / 2 and np.isnan(cell["held"]) and cell["success"] == 0.5
    new = tmp_path / "new.csv"
    with new.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=EVAL_COLUMNS)
        writer.writeheader()
        base = {"timesteps": 10, "wall_s": 1, "final_error": 0.01, "IAE": 0.5, "failure": ""}
        writer.writerow({**base, "task_seed": 1000, "success": 1, "held": 1, "T_max": 30, "steps": 450})
        writer.writerow({**base, "task_seed": 1001, "success": 0, "held": 0, "T_max": 451, "steps": 450})
    (cell,) = read_eval_csv(new).values()
    assert cell["T_max"] == (30 + 450) / 2 and cell["held"] == 0.5


def test_eval_log_has_the_task_seeds_at_start_during_and_end(trained):
    with trained["sac"].layout.eval_csv.open() as fh:
        rows = list(csv.DictReader(fh))
    assert tuple(rows[0]) == EVAL_COLUMNS
    steps = sorted({int(r["timesteps"]) for r in rows})
    assert steps == [0, 150, 300]
    assert {int(r["task_seed"]) for r in rows} == set(task_seeds(2))
    assert all(float(r["final_error"]) >= 0 for r in rows)


def test_load_agent_checks_its_arguments(trained, tmp_path):
    layout = trained["td3"].layout
    with pytest.raises(ValueError, match="trained on"):
        load_agent(layout.root, "RigidBox")
    with pytest.raises(ValueError, match="trained with 'td3'"):
        load_agent(layout.root, algo="sac")
    with pytest.raises(FileNotFoundError):
        load_agent(tmp_path / "nothing.zip", ENV, algo="sac")
    # a checkpoint loads with its own statistics
    model_path, norm_path, _ = layout.checkpoint(200)
    agent = load_agent(model_path)
    assert agent.normalizer is not None and norm_path.exists()


# --------------------------------------------------------------------------------------------- rewards, HER
@pytest.mark.parametrize("reward_type", ["dense", "sparse"])
def test_compute_reward_on_a_batch_equals_the_step_rewards(reward_type):
    env = gym.make(ENV, reward_type=reward_type)
    obs, _ = env.reset(seed=3)
    achieved, desired, rewards = [], [], []
    for _ in range(40):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        achieved.append(obs["achieved_goal"])
        desired.append(obs["desired_goal"])
        rewards.append(reward)
        if terminated or truncated:
            break
    batch = env.unwrapped.compute_reward(np.array(achieved), np.array(desired), [{}] * len(rewards))
    assert batch.shape == (len(rewards),)
    np.testing.assert_allclose(batch, rewards, rtol=1e-6, atol=1e-7)
    on_goal = env.unwrapped.compute_reward(np.array(achieved), np.array(achieved), {})
    np.testing.assert_allclose(on_goal, 0.0)  # a relabelled goal equal to the achieved one is a success
    env.close()


@pytest.mark.parametrize("reward_type", ["dense", "sparse"])
def test_her_relabels_with_the_env_compute_reward(reward_type):
    venv = make_vec_env(
        ENV, 1, env_kwargs={"reward_type": reward_type, "max_episode_steps": 30}, vec_env="dummy", normalize=True
    )
    model = SAC(
        "MultiInputPolicy",
        venv,
        replay_buffer_class=HerReplayBuffer,
        replay_buffer_kwargs={"n_sampled_goal": 4, "goal_selection_strategy": "future"},
        learning_starts=10_000,
        buffer_size=1_000,
        policy_kwargs=dict(NET),
        seed=0,
    )
    venv.seed(train_env_seed(0))
    model.learn(120)  # collect four episodes, no gradient step
    buffer = model.replay_buffer
    # HerReplayBuffer draws its indices from NumPy's global generator: reseed it to draw the same batch twice
    np.random.seed(1)  # noqa: NPY002
    raw = buffer.sample(256)  # no env: the stored (raw) observations
    np.random.seed(1)  # noqa: NPY002
    normed = buffer.sample(256, env=venv)  # as training sees them
    achieved = raw.next_observations["achieved_goal"].numpy()
    desired = raw.observations["desired_goal"].numpy()
    expected = venv.env_method("compute_reward", achieved, desired, [{}] * 256, indices=[0])[0]
    np.testing.assert_allclose(raw.rewards.numpy().ravel(), expected, rtol=1e-6, atol=1e-7)
    # normalisation happens after relabelling: same rewards, goals normalised with the running statistics
    np.testing.assert_array_equal(normed.rewards.numpy(), raw.rewards.numpy())
    np.testing.assert_allclose(
        normed.observations["desired_goal"].numpy(),
        venv.normalize_obs(
            {"desired_goal": desired, "achieved_goal": achieved, "observation": raw.observations["observation"].numpy()}
        )["desired_goal"],
        rtol=1e-5,
        atol=1e-5,
    )
    # SB3 puts the real transitions first, then the relabelled ones, whose desired goals are achieved goals
    # of the buffer; "future" may pick the transition's own next state, a success (reward exactly 0)
    n_real = 256 - int(buffer.her_ratio * 256)
    stored = buffer.next_observations["achieved_goal"][: buffer.size(), 0]
    for goal in desired[n_real:]:
        assert np.any(np.all(stored == goal, axis=1))
    assert np.any(raw.rewards.numpy()[n_real:] == 0.0)
    assert not np.any(np.all(stored == desired[0], axis=1))  # a real goal is the env's s_d, not relabelled
    venv.close()


# ------------------------------------------------------------------------------------------- resume, layout
def test_resume_continues_from_the_newest_checkpoint(tmp_path):
    first = train(tiny_config("sac", tmp_path, steps=200, eval_freq=100))
    assert first.timesteps == 200
    with pytest.raises(FileExistsError, match="--resume"):
        train(tiny_config("sac", tmp_path, steps=300))
    with pytest.raises(ValueError, match="fixed when a run starts"):
        train(tiny_config("sac", tmp_path, steps=300, resume=True))
    second = train(
        tiny_config("sac", tmp_path, steps=300, eval_freq=100, resume=True, hyperparams=None, env_kwargs=None)
    )
    assert (second.start_timestep, second.timesteps) == (200, 300)
    layout = second.layout
    assert json.loads(layout.config.read_text())["steps"] == 300
    info = json.loads(layout.train_info.read_text())
    assert [s["end_timestep"] for s in info["segments"]] == [200, 300]
    assert [p.name for p in layout.tb_dir.iterdir()] == ["sac_1"]  # one TensorBoard curve
    with layout.eval_csv.open() as fh:
        steps = [int(r["timesteps"]) for r in csv.DictReader(fh)]
    assert steps == sorted(steps) and sorted(set(steps)) == [0, 100, 200, 300]
    assert sorted(layout.checkpoint_dir.glob("replay_buffer_*")) == [layout.checkpoint(300)[2]]
    with pytest.raises(FileNotFoundError, match="nothing to resume"):
        train(tiny_config("td3", tmp_path, resume=True, hyperparams=None, env_kwargs=None))


def test_a_killed_segment_keeps_its_wall_time_and_the_curve_stays_continuous(tmp_path):
    first = train(tiny_config("sac", tmp_path, steps=200, eval_freq=100))
    layout = first.layout
    layout.train_info.unlink()  # as if the process had been killed after its checkpoint at 200 (no clean stop)
    with layout.eval_csv.open() as fh:
        lost = max(float(r["wall_s"]) for r in csv.DictReader(fh))
    assert lost > 0.0
    second = train(
        tiny_config("sac", tmp_path, steps=300, eval_freq=100, resume=True, hyperparams=None, env_kwargs=None)
    )
    assert (second.start_timestep, second.timesteps) == (200, 300)
    info = json.loads(layout.train_info.read_text())
    killed, resumed = info["segments"]
    assert (killed["start_timestep"], killed["end_timestep"], killed["killed"], killed["interrupted"]) == (
        0, 200, True, True
    )
    assert killed["wall_s"] == pytest.approx(lost, abs=1e-3)
    assert (resumed["start_timestep"], resumed["end_timestep"], resumed["interrupted"]) == (200, 300, False)
    assert info["total_wall_s"] == pytest.approx(killed["wall_s"] + resumed["wall_s"], abs=2e-3)
    with layout.eval_csv.open() as fh:
        walls = [float(r["wall_s"]) for r in csv.DictReader(fh)]
    assert walls == sorted(walls) and walls[-1] > lost  # the wall-time axis goes on from the killed segment
    from baselines.cli.study import finished_steps

    assert finished_steps(layout) == 300  # the killed segment does not count as finished


def test_record_lost_segment_only_adds_what_no_segment_covers(tmp_path):
    from baselines.rl.callbacks import EVAL_COLUMNS
    from baselines.rl.training import record_lost_segment

    layout = RunLayout.of(tmp_path, "sac", "ElasticCable", 0)
    layout.root.mkdir(parents=True)
    layout.train_info.write_text(json.dumps({"segments": [{"start_timestep": 0, "end_timestep": 100, "wall_s": 5.0}],
                                             "total_wall_s": 5.0}))  # fmt: skip
    with layout.eval_csv.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=EVAL_COLUMNS, restval="")
        writer.writeheader()
        for step, wall in ((0, 0.5), (100, 5.5), (200, 12.0), (300, 20.0)):
            writer.writerow({"timesteps": step, "wall_s": wall})
    assert record_lost_segment(layout, 100) == 0.0  # the recorded segment reaches the checkpoint
    assert len(json.loads(layout.train_info.read_text())["segments"]) == 1
    assert record_lost_segment(layout, 250) == pytest.approx(7.0)  # eval.csv at 200 (12 s) less the 5 s recorded
    info = json.loads(layout.train_info.read_text())
    assert info["segments"][-1]["start_timestep"] == 100 and info["segments"][-1]["end_timestep"] == 250
    assert info["total_wall_s"] == pytest.approx(12.0) and info["timesteps"] == 250
    assert record_lost_segment(layout, 250) == 0.0  # now covered


def test_her_needs_a_finished_episode_before_learning(tmp_path):
    with pytest.raises(ValueError, match="learning_starts >= the episode length"):
        train(tiny_config("sac_her", tmp_path, hyperparams={**TINY["sac_her"], "learning_starts": 20}))
    assert not RunLayout.of(tmp_path, "sac_her", "ElasticCable", 0).config.exists()


def test_a_run_that_died_before_its_first_checkpoint_can_start_again(tmp_path):
    layout = RunLayout.of(tmp_path, "td3", "ElasticCable", 0)
    layout.root.mkdir(parents=True)
    layout.config.write_text("{}")
    layout.train_info.write_text('{"segments": [{"wall_s": 99.0}]}')
    result = train(tiny_config("td3", tmp_path, steps=120, eval_freq=0, checkpoint_freq=0))
    assert result.timesteps == 120
    assert len(json.loads(layout.train_info.read_text())["segments"]) == 1
    assert layout.checkpoint_steps() == [120]  # the end of training is always a checkpoint


def test_run_layout_paths(tmp_path):
    layout = RunLayout.of(tmp_path, "sac", "RigidBox", 3)
    assert layout.root == tmp_path / "sac" / "RigidBox" / "seed3"
    assert layout.latest_checkpoint(need_replay_buffer=False) is None
    layout.checkpoint_dir.mkdir(parents=True)
    for step in (10, 20):
        layout.checkpoint(step)[0].touch()
    layout.checkpoint(10)[2].touch()
    assert layout.latest_checkpoint(need_replay_buffer=False) == 20
    assert layout.latest_checkpoint(need_replay_buffer=True) == 10


# ------------------------------------------------------------------------------------------------ vec envs
def test_subproc_vec_env_with_normalisation():
    venv = make_vec_env(ENV, 2, vec_env="subproc", normalize=True)
    venv.seed(train_env_seed(0))
    obs = venv.reset()
    assert set(obs) == {"observation", "achieved_goal", "desired_goal"}
    assert obs["observation"].shape == (2, 16)
    obs, rewards, dones, infos = venv.step(np.zeros((2, 6), dtype=np.float32))
    raw = venv.get_original_obs()
    np.testing.assert_allclose(rewards, -np.linalg.norm(raw["achieved_goal"] - raw["desired_goal"], axis=1), rtol=1e-5)
    batch = venv.env_method("compute_reward", raw["achieved_goal"], raw["desired_goal"], {}, indices=[0])[0]
    np.testing.assert_allclose(batch, rewards, rtol=1e-5)
    venv.close()


# --------------------------------------------------------------------------------------------------- report
@pytest.mark.parametrize(
    ("agent", "controller", "verdict"),
    [
        ((1.0, 1.0), (1.0, 1.05), "matches"),
        ((0.95, 1.0), (1.0, 1.0), "matches"),
        ((0.6, 0.5), (1.0, 1.0), "trails"),  # fewer holds, whatever the IAE
        ((1.0, 2.0), (0.8, 1.0), "beats"),
        ((1.0, 0.5), (1.0, 1.0), "beats"),
        ((1.0, 1.5), (1.0, 1.0), "trails"),
    ],
)
def test_compare_agent_and_controller(agent, controller, verdict):
    from baselines.rl.report import compare

    assert compare(agent, controller) == verdict


def test_verdict_names_the_best_of_each_side():
    from baselines.rl.report import verdict_text

    def cell(held, iae, final=0.01):
        return {"held": (held, 0.0, 3), "IAE": (iae, 0.0, 3), "final_error": (final, 0.0, 3)}

    stats = {
        (ENV, "FTSMC"): cell(1.0, 0.5),
        (ENV, "RLS"): cell(0.5, 0.4),
        (ENV, "SAC"): cell(0.6, 0.9),
        (ENV, "PPO"): cell(0.0, 3.0),
    }
    runs = [{"algo": a, "timesteps": 200_000, "wall_s": 600.0, "env_kwargs": {}} for a in ("sac", "ppo")]
    text = verdict_text(stats, [ENV], ["FTSMC", "RLS"], ["SAC", "PPO"], runs)
    assert "FTSMC: 100%, 0.500, 0.0100" in text and "SAC: 60%, 0.900" in text and "trails the controllers |" in text
    assert "Against the best controller, the best agent trails on 1 of the 1 object. Cost: SAC" in text
    assert "SAC: 1 run of 200,000 env steps (444 episodes), median" in text
    assert "Reaching is not holding" not in text
    assert verdict_text(stats, [ENV], [], ["SAC"], runs).startswith("No verdict")
    # an agent holding as often as the controller but ending, on average, far from the target
    stats[(ENV, "SAC")] = cell(1.0, 0.5, final=0.08)
    text = verdict_text(stats, [ENV], ["FTSMC"], ["SAC"], runs, tolerance=0.03)
    assert "matches the controllers; reaches the target but does not hold it" in text
    assert "Reaching is not holding" in text and "SAC on ElasticCable (8.0x FTSMC's)" in text
    assert "never learned what to do after it" in text
    runs[0]["env_kwargs"] = {"terminate_on_success": False}
    assert "never learned" not in verdict_text(stats, [ENV], ["FTSMC"], ["SAC"], runs, tolerance=0.03)


_BC_SUMMARY = {  # the shape of shapeservo bc's summary.json, the fields the report quotes
    "command": "shapeservo bc --seeds 4", "finished": "2026-12-15T14:22:19+00:00", "controller": "FTSMC",
    "seeds": [1000, 1001, 1002, 1003],
    "results": [{"object": "NHBeam", "bc": {"n": 4, "held": 1, "final_contour_distance_median": 18.2},
                 "controller": {"n": 4, "held": 3, "final_contour_distance_median": 6.171}}],
    "rl": [{"name": "SAC+HER + demos", "object": "NHBeam", "steps": 20000, "n": 4, "held": 0,
            "final_contour_distance_median": 41.584}],
}


def test_report_scores_agents_beside_a_controller(trained, tmp_path):
    from baselines.rl.report import run_report

    runs_root = trained["sac"].layout.root.parents[2]
    report = tmp_path / "rl.md"
    demos = tmp_path / "bc_summary.json"
    demos.write_text(json.dumps(_BC_SUMMARY))
    result = run_report(runs_root, tmp_path / "rl", report, n_seeds=1, controllers=["RLS"], max_steps=6, progress=False,
                        demos=demos)
    policies = {row["policy"] for row in result["rows"]}
    assert policies == {"RLS", "PPO", "SAC", "TD3", "SAC+HER", "TQC+HER"}
    assert {row["seed"] for row in result["rows"]} == set(task_seeds(1))
    text = report.read_text()
    for needle in (
        "| SAC+HER |",
        "| TQC+HER |",
        "| RLS |",
        "Budget:",
        "Training machine",
        "capped at 6 steps",
        "learning_ElasticCable.png",
        "## Verdict",
        "the best agent",
        "- SAC: ",
        "`train_freq=4`",
        "## Learning from the controllers' demonstrations",
        "| NHBeam | BC | 1/4 (25%) | 18.20 | 3/4 (75%) | 6.17 |",
        "| NHBeam | SAC+HER + demos (20,000 env steps) | 0/4 (0%) | 41.58 | 3/4 (75%) | 6.17 |",
        "BC holds 1/4, FTSMC 3/4",
    ):
        assert needle in text
    from baselines.rl.report import render_report

    again = tmp_path / "again.md"
    render_report(tmp_path / "rl", again)
    assert again.read_text() == text  # the same page from the saved numbers alone
    summary = json.loads((tmp_path / "rl" / "run.json").read_text())["demos"]["summary"]
    summary["results"][0]["controller"]["held"] += 1  # a newer `shapeservo bc` run: FTSMC 4/4 on the NHBeam
    newer = tmp_path / "newer_summary.json"
    newer.write_text(json.dumps(summary))
    render_report(tmp_path / "rl", again, demos=newer)
    assert "BC holds 1/4, FTSMC 4/4" in again.read_text() and "FTSMC 3/4" not in again.read_text()
    assert json.loads((tmp_path / "rl" / "run.json").read_text())["demos"]["summary"] == summary
    render_report(tmp_path / "rl", again, demos=tmp_path / "missing.json")  # no such file: the saved one stays
    assert "FTSMC 4/4" in again.read_text()
    assert (tmp_path / "rl" / "learning_ElasticCable.png").stat().st_size > 0
    assert (tmp_path / "rl" / "errors_ElasticCable.png").stat().st_size > 0
    assert (tmp_path / "rl" / "metrics.csv").exists()
    # the agents are scored like the controllers: held first, on the protocol's env (no end at a success)
    assert all(isinstance(row["held"], bool) for row in result["rows"])
    assert "| policy | held | reached |" in text
    with pytest.raises(FileNotFoundError, match="no finished runs"):
        run_report(tmp_path / "empty", tmp_path / "x", None, controllers=[])
    for kwargs, error, name in (
        ({"algos": ["a2c"]}, ValueError, "algos"),
        ({"n_seeds": True}, TypeError, "n_seeds"),
        ({"workers": -1}, ValueError, "workers"),
        ({"max_steps": 0}, ValueError, "max_steps"),
        ({"progress": 0}, TypeError, "progress"),
        ({"controllers": ["PID"]}, ValueError, "controllers"),
    ):
        with pytest.raises(error, match=f"^{name}"):
            run_report(runs_root, tmp_path / "x", None, **kwargs)


def test_report_takes_several_roots_and_names_runs_of_one_algorithm_by_budget(trained, tmp_path):
    from baselines.rl.report import agent_label, run_report

    longer = train(tiny_config("sac", tmp_path / "long", steps=STEPS + 50))  # the same algorithm, a larger budget
    roots = [trained["sac"].layout.root.parents[2], tmp_path / "long"]
    report = tmp_path / "rl.md"
    result = run_report(roots, tmp_path / "rl", report, n_seeds=1, controllers=[], algos=["sac"], max_steps=4,
                        progress=False)  # fmt: skip
    short, long_ = f"SAC {STEPS / 1000:g}k", f"SAC {(STEPS + 50) / 1000:g}k"
    assert {row["policy"] for row in result["rows"]} == {short, long_}
    text = report.read_text()
    assert f"| {short} | ElasticCable | 0 |" in text and f"| {long_} | ElasticCable | 0 |" in text
    config = json.loads(longer.layout.config.read_text())
    assert agent_label(config) == "SAC" == agent_label(config, {"sac": {STEPS + 50}})
    assert agent_label({**config, "steps": 1_000_000}, {"sac": {200_000, 1_000_000}}) == "SAC 1M"


def test_report_scores_on_the_protocol_env(trained, monkeypatch):
    import baselines.rl.report as report
    from baselines.evaluation import EVAL_ENV_KWARGS

    made = []
    real_make = gym.make

    def spy(env_id, **kwargs):
        made.append(kwargs)
        return real_make(env_id, **kwargs)

    monkeypatch.setattr(report.gym, "make", spy)
    out = report._score_job(("agent", str(trained["tqc_her"].layout.root), ENV, task_seeds(1)[0], 4))
    assert made[0] == EVAL_ENV_KWARGS == {"terminate_on_success": False}
    assert out["row"]["policy"] == "TQC+HER" and "held" in out["row"] and out["row"]["steps"] == 4


def test_scripts_train_then_report(tmp_path):
    runs = tmp_path / "runs"
    train_cmd = [
        sys.executable,
        str(REPO / "scripts" / "train.py"),
        "--algo",
        "sac",
        "--env",
        "ElasticCable",
        "--steps",
        "150",
        "--out",
        str(runs),
        "--eval-freq",
        "100",
        "--eval-seeds",
        "1",
        "--eval-max-steps",
        "5",
        "--no-progress",
        "--set",
        'policy_kwargs={"net_arch": [16, 16]}',
        "learning_starts=50",
        "batch_size=16",
    ]
    done = subprocess.run(train_cmd, capture_output=True, text=True, cwd=REPO, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "final model:" in done.stdout and "tensorboard --logdir" in done.stdout
    bad = subprocess.run(train_cmd[:4] + ["--env", "Rope"], capture_output=True, text=True, cwd=REPO, timeout=120)
    assert bad.returncode != 0 and "unknown environment 'Rope'" in bad.stderr
    report_cmd = [
        sys.executable,
        str(REPO / "scripts" / "rl_report.py"),
        "--runs",
        str(runs),
        "--out",
        str(tmp_path / "rl"),
        "--report",
        str(tmp_path / "rl.md"),
        "--seeds",
        "1",
        "--max-steps",
        "5",
        "--controllers",
        "--no-progress",
    ]
    done = subprocess.run(report_cmd, capture_output=True, text=True, cwd=REPO, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "| SAC |" in (tmp_path / "rl.md").read_text()


def test_rl_study_runs_the_grid_then_skips_finished_runs(tmp_path):
    runs = tmp_path / "runs"
    cmd = [
        sys.executable,
        str(REPO / "scripts" / "rl_study.py"),
        "--algos",
        "sac",
        "--objects",
        "ElasticCable",
        "--seeds",
        "1",
        "--steps",
        "120",
        "--jobs",
        "1",
        "--out",
        str(runs),
        "--eval-freq",
        "0",
        "--eval-seeds",
        "1",
    ]
    done = subprocess.run(cmd, capture_output=True, text=True, cwd=REPO, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    layout = RunLayout.of(runs, "sac", "ElasticCable", 0)
    info = json.loads(layout.train_info.read_text())
    assert layout.final_model.exists() and info["timesteps"] >= 120 and len(info["segments"]) == 1
    assert "final model:" in (layout.root / "train.log").read_text()
    again = subprocess.run(cmd, capture_output=True, text=True, cwd=REPO, timeout=300)
    assert again.returncode == 0 and "seed 0: ok, 0.0 min" in again.stdout
    assert len(json.loads(layout.train_info.read_text())["segments"]) == 1  # skipped, not retrained


def test_every_agent_gets_a_colour_of_its_own_while_plotting():
    from baselines import reporting
    from baselines.rl.report import EXTRA_AGENT_COLORS, agent_colors

    labels = ["SAC+HER 200k", "SAC+HER 1M", "TQC+HER"]
    algos = {"SAC+HER 200k": "sac_her", "SAC+HER 1M": "sac_her", "TQC+HER": "tqc_her"}
    with agent_colors(labels, algos) as added:
        assert reporting.POLICY_COLORS["SAC+HER 200k"] == reporting.POLICY_COLORS["SAC+HER"]
        assert reporting.POLICY_COLORS["SAC+HER 1M"] == EXTRA_AGENT_COLORS[0]
        assert "TQC+HER" not in added  # its own entry already
        controllers = {reporting.POLICY_COLORS[c] for c in ("RLS", "LKF", "LSMC", "FTSMC")}
        assert len({reporting.POLICY_COLORS[lab] for lab in labels} | controllers) == len(labels) + 4
    assert "SAC+HER 1M" not in reporting.POLICY_COLORS and "SAC+HER 200k" not in reporting.POLICY_COLORS
