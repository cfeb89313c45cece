"""Train PPO, SAC, TD3, SAC+HER or TQC+HER on one object, with evaluation, checkpoints, resume and TensorBoard.

:func:`train` is what ``scripts/train.py`` runs. A run lives in one folder
(:class:`~baselines.rl.layout.RunLayout`). Starting a run whose folder already holds a checkpoint is refused;
``resume=True`` continues it from its newest checkpoint (model, ``VecNormalize`` statistics, and for the
off-policy algorithms the replay buffer) up to the ``steps`` asked for, which may exceed the first budget. The
hyperparameters and env keyword arguments are those the run started with; they cannot change on resume.

Seeds: ``seed`` seeds Python, NumPy, torch and the action space (SB3's ``seed=``); the training envs are
reset from :func:`~baselines.rl.envs.train_env_seed`, away from the evaluation task seeds.
"""

from __future__ import annotations

import copy
import csv
import inspect
import json
import time
import warnings
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import HerReplayBuffer
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import CallbackList
from stable_baselines3.common.noise import ActionNoise, NormalActionNoise, OrnsteinUhlenbeckActionNoise
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from baselines.evaluation import task_seeds
from baselines.markdown import machine_description
from baselines.rl.agent import ALGOS, is_off_policy
from baselines.rl.callbacks import CheckpointSaver, TaskEvalCallback, TqdmProgress, truncate_eval_csv
from baselines.rl.envs import (
    VEC_ENV_KINDS,
    make_vec_env,
    normalize_vec_env,
    object_name,
    resolve_env_id,
    train_env_seed,
)
from baselines.rl.hyperparams import META_KEYS, check_algo, get_hyperparams, is_her
from baselines.rl.layout import RunLayout, vecnormalize_path
from shapeservo_gym.actions import ACTION_DIM
from shapeservo_gym.validation import check_bool, check_choice, check_int, check_real

NOISE_TYPES = ("normal", "ornstein-uhlenbeck")


def machine() -> str:
    """The machine of a training run: :func:`baselines.markdown.machine_description` with torch and SB3."""
    return machine_description("torch", "stable-baselines3")


@dataclass(frozen=True)
class TrainConfig:
    """One training run.

    Args:
        algo: one of :data:`~baselines.rl.hyperparams.ALGO_NAMES`.
        env_id: object name (``"ElasticCable"``) or registered id.
        steps: total env steps of the run (summed over the training envs).
        seed: the run's seed (also its folder name).
        out: root folder of the runs.
        n_envs: training envs (default: the hyperparameters').
        resume: continue the run in its folder from the newest checkpoint.
        eval_freq: env steps between evaluations on the task seeds (0: none); also at the start and end.
        n_eval_seeds: evaluation tasks, ``task_seeds(n_eval_seeds)``.
        eval_max_steps: cap on each evaluation episode (None: the env's 450-step limit).
        checkpoint_freq: env steps between checkpoints (0: only at the end and on Ctrl-C).
        vec_env: ``"auto"``, ``"dummy"`` or ``"subproc"``.
        hyperparams: overrides of the hyperparameter block (fresh runs only).
        env_kwargs: overrides of its ``env_kwargs`` for ``gym.make`` (fresh runs only).
        progress: show a progress bar.
        verbose: SB3 verbosity (1 prints its log tables).
        device: torch device.
        torch_threads: ``torch.set_num_threads`` (None or 0: torch's default). Small MLPs train fastest on one.
        demos: Minari dataset ids whose transitions pre-fill the replay buffer of a fresh off-policy run
            before learning (:func:`baselines.rl.demos.prefill_replay_buffer`; Minari's root is
            ``MINARI_DATASETS_PATH`` or ``~/.minari/datasets``). Empty: none, the run is unchanged.

    Raises:
        TypeError: if a field has the wrong type (a bool or a float for a count, a number for a flag).
        ValueError: if a count is out of range, or ``algo``, ``env_id`` or ``vec_env`` is unknown.

    """

    algo: str
    env_id: str
    steps: int
    seed: int = 0
    out: Path = Path("runs")
    n_envs: int | None = None
    resume: bool = False
    eval_freq: int = 10_000
    n_eval_seeds: int = 5
    eval_max_steps: int | None = None
    checkpoint_freq: int = 25_000
    vec_env: str = "auto"
    hyperparams: dict[str, Any] | None = None
    env_kwargs: dict[str, Any] | None = None
    progress: bool = True
    verbose: int = 0
    device: str = "cpu"
    torch_threads: int | None = 1
    demos: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        check_algo(self.algo)
        demos = () if self.demos is None else self.demos
        if not isinstance(demos, (tuple, list)) or not all(isinstance(d, str) for d in demos):
            raise TypeError(f"demos must be a tuple of dataset ids, got {type(demos).__name__} {demos!r}")
        object.__setattr__(self, "demos", tuple(demos))
        if self.demos and not is_off_policy(self.algo):
            raise ValueError(f"demos pre-fill a replay buffer: {self.algo} has none")
        object.__setattr__(self, "env_id", resolve_env_id(self.env_id))
        object.__setattr__(self, "out", Path(self.out))
        counts = {"steps": 1, "n_eval_seeds": 1, "seed": 0, "eval_freq": 0, "checkpoint_freq": 0, "verbose": 0}
        for name, low in counts.items():
            object.__setattr__(self, name, check_int(getattr(self, name), name, low=low))
        for name, low in (("n_envs", 1), ("eval_max_steps", 1), ("torch_threads", 0)):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, check_int(getattr(self, name), name, low=low))
        for name in ("resume", "progress"):
            object.__setattr__(self, name, check_bool(getattr(self, name), name))
        check_choice(self.vec_env, "vec_env", VEC_ENV_KINDS)

    @property
    def layout(self) -> RunLayout:
        """The run's folder."""
        return RunLayout.of(self.out, self.algo, object_name(self.env_id), self.seed)


@dataclass
class TrainResult:
    """What a call to :func:`train` did."""

    layout: RunLayout
    timesteps: int  #: the model's env steps after this call
    start_timestep: int  #: where this call started (0 for a fresh run)
    wall_s: float  #: wall time of this call's training (evaluations included)
    eval_wall_s: float  #: of which spent in the evaluation episodes
    steps_per_s: float = field(init=False)  #: env steps per second of this call, evaluations excluded

    def __post_init__(self) -> None:
        done = self.timesteps - self.start_timestep
        self.steps_per_s = done / max(self.wall_s - self.eval_wall_s, 1e-9)


def make_action_noise(noise_type: str | None, noise_std: float, n_actions: int) -> ActionNoise | None:
    """Exploration noise for TD3 from the ``noise_type`` / ``noise_std`` hyperparameters.

    Args:
        noise_type: one of :data:`NOISE_TYPES`, or None (no noise).
        noise_std: its standard deviation (>= 0), in units of the normalised action.
        n_actions: the action dimension (an int >= 1).

    Raises:
        TypeError: if ``noise_type`` is not a str or None, ``noise_std`` not a real number or ``n_actions``
            not an int.
        ValueError: if ``noise_type`` is unknown or a number out of range.
    """
    if noise_type is None:
        return None
    check_choice(noise_type, "noise_type", NOISE_TYPES)
    noise_std = check_real(noise_std, "noise_std", low=0.0)
    n_actions = check_int(n_actions, "n_actions", low=1)
    mean, sigma = np.zeros(n_actions), noise_std * np.ones(n_actions)
    if noise_type == "normal":
        return NormalActionNoise(mean, sigma)
    return OrnsteinUhlenbeckActionNoise(mean, sigma)


def algo_kwargs(algo: str, hp: dict[str, Any], n_actions: int) -> dict[str, Any]:
    """Constructor keyword arguments of the SB3 class from a hyperparameter block; unknown keys raise."""
    kwargs = copy.deepcopy({k: v for k, v in hp.items() if k not in META_KEYS})  # SB3 edits policy_kwargs
    accepted = set(inspect.signature(ALGOS[algo].__init__).parameters) - {"self", "env"}
    unknown = sorted(set(kwargs) - accepted)
    if unknown:
        raise ValueError(f"unknown hyperparameter(s) for {algo}: {unknown}")
    if "policy" not in kwargs:
        raise ValueError(f"the hyperparameters of {algo} must name a policy (e.g. 'MultiInputPolicy')")
    noise = make_action_noise(hp.get("noise_type"), hp.get("noise_std", 0.1), n_actions)
    if noise is not None:
        kwargs["action_noise"] = noise
    if is_her(algo):
        kwargs["replay_buffer_class"] = HerReplayBuffer
    return kwargs


def check_her_learning_starts(
    hp: dict[str, Any], env_id: str, env_kwargs: dict[str, Any], algo: str = "sac_her"
) -> None:
    """HER samples only finished episodes: ``learning_starts`` must cover one full episode."""
    episode = env_kwargs.get("max_episode_steps") or gym.spec(env_id).max_episode_steps
    if episode is not None and hp.get("learning_starts", 100) < episode:
        raise ValueError(
            f"{algo} needs learning_starts >= the episode length ({episode}) so that an episode has ended "
            f"before the first update; got learning_starts={hp.get('learning_starts', 100)}"
        )


def _fresh_config(config: TrainConfig) -> dict[str, Any]:
    layout = config.layout
    if layout.final_model.exists() or layout.checkpoint_steps():
        raise FileExistsError(
            f"{layout.root} already holds a run; pass resume=True (--resume) to continue it, "
            "or choose another seed or output folder"
        )
    hp = get_hyperparams(config.algo, config.env_id, config.hyperparams)
    if config.n_envs is not None:
        hp["n_envs"] = config.n_envs
    env_kwargs = {**hp.pop("env_kwargs", {}), **(config.env_kwargs or {})}
    algo_kwargs(config.algo, hp, ACTION_DIM)  # unknown keys raise before anything is written
    if is_her(config.algo):
        check_her_learning_starts(hp, config.env_id, env_kwargs, config.algo)
    saved = {
        "algo": config.algo,
        "env_id": config.env_id,
        "seed": config.seed,
        "steps": config.steps,
        "hyperparams": hp,
        "env_kwargs": env_kwargs,
        "normalized": bool(hp.get("normalize")),
        "eval": {
            "freq": config.eval_freq,
            "seeds": task_seeds(config.n_eval_seeds),
            "max_steps": config.eval_max_steps,
        },
        "checkpoint_freq": config.checkpoint_freq,
        "train_env_seed": "baselines.rl.envs.train_env_seed(seed, start_timestep) + rank",
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
    }
    if config.demos:
        saved["demos"] = {"datasets": list(config.demos)}
    layout.root.mkdir(parents=True, exist_ok=True)
    layout.config.write_text(json.dumps(saved, indent=2))
    return saved


def _resumed_config(config: TrainConfig) -> dict[str, Any]:
    layout = config.layout
    if not layout.config.exists():
        raise FileNotFoundError(f"nothing to resume: {layout.config} does not exist")
    saved = json.loads(layout.config.read_text())
    for key in ("algo", "env_id", "seed"):
        if saved[key] != getattr(config, key):
            raise ValueError(f"{layout.root} was started with {key}={saved[key]!r}, not {getattr(config, key)!r}")
    if config.hyperparams or config.env_kwargs:
        raise ValueError("hyperparams and env_kwargs are fixed when a run starts; they cannot change on resume")
    if config.n_envs is not None and config.n_envs != saved["hyperparams"]["n_envs"]:
        raise ValueError(
            f"{layout.root} was started with n_envs={saved['hyperparams']['n_envs']}; a resumed run keeps it"
        )
    if config.demos and list(config.demos) != saved.get("demos", {}).get("datasets"):
        raise ValueError(f"{layout.root} was not started with demos={list(config.demos)}; a resumed run keeps its "
                         "replay buffer")
    saved["steps"] = config.steps
    layout.config.write_text(json.dumps(saved, indent=2))
    return saved


def _build_env(config: TrainConfig, saved: dict[str, Any], checkpoint: int | None) -> VecEnv:
    hp = saved["hyperparams"]
    layout = config.layout
    venv = make_vec_env(
        config.env_id,
        hp["n_envs"],
        env_kwargs=saved["env_kwargs"],
        monitor_dir=layout.monitor_dir,
        append_monitor=checkpoint is not None,
        vec_env=config.vec_env,
    )
    if not hp.get("normalize"):
        return venv
    norm_path = None if checkpoint is None else layout.checkpoint(checkpoint)[1]
    if norm_path is not None and norm_path.exists():
        venv = VecNormalize.load(str(norm_path), venv)
        venv.training = True
        return venv
    return normalize_vec_env(venv, hp["normalize"], hp.get("gamma", 0.99))


def _build_model(config: TrainConfig, saved: dict[str, Any], venv: VecEnv, checkpoint: int | None) -> BaseAlgorithm:
    layout = config.layout
    common = {"tensorboard_log": str(layout.tb_dir), "verbose": config.verbose}
    if checkpoint is None:
        kwargs = algo_kwargs(config.algo, saved["hyperparams"], venv.action_space.shape[0])
        model = ALGOS[config.algo](env=venv, seed=config.seed, device=config.device, **common, **kwargs)
        start_seed = train_env_seed(config.seed, 0)
    else:
        model_path, _, buffer_path = layout.checkpoint(checkpoint)
        model = ALGOS[config.algo].load(str(model_path), env=venv, device=config.device, **common)
        if is_off_policy(config.algo):
            with warnings.catch_warnings():
                # HER warns that it closes the episode the checkpoint cut: right, as learn() resets the envs.
                warnings.filterwarnings("ignore", message="The last trajectory in the replay buffer")
                model.load_replay_buffer(str(buffer_path))
        start_seed = train_env_seed(config.seed, model.num_timesteps)
        model.set_random_seed(start_seed)
    venv.seed(start_seed)
    return model


def _append_train_info(layout: RunLayout, segment: dict[str, Any]) -> float:
    """Add one (re)start to ``train.json``; return the total wall time of all segments."""
    info = json.loads(layout.train_info.read_text()) if layout.train_info.exists() else {"segments": []}
    info["segments"].append(segment)
    info["timesteps"] = segment["end_timestep"]
    info["total_wall_s"] = round(sum(s["wall_s"] for s in info["segments"]), 3)
    info["machine"] = segment["machine"]
    layout.train_info.write_text(json.dumps(info, indent=2))
    return info["total_wall_s"]


def record_lost_segment(layout: RunLayout, checkpoint: int) -> float:
    """Account for a segment that was killed outright (SIGKILL, the machine stopped): 0 when there was none.

    A clean stop (Ctrl-C) or the end of training appends its segment to ``train.json``; a killed process
    leaves only its checkpoints and its ``eval.csv`` rows. When the checkpoint a run resumes from lies past
    the last recorded segment, this appends the lost one (``start_timestep`` the end of the recorded
    ones, ``end_timestep`` the checkpoint, ``interrupted`` and ``killed`` true) with the wall time that
    ``eval.csv`` recorded for it: its last row at or before the checkpoint (its ``wall_s`` column counts from
    the run's start), less the recorded segments' total; a lower bound, short by the time between that
    evaluation and the checkpoint. Call it after ``eval.csv`` is truncated to the checkpoint. Returns the
    lost segment's wall time (s).
    """
    info = json.loads(layout.train_info.read_text()) if layout.train_info.exists() else {"segments": []}
    segments = info.get("segments", [])
    recorded_end = max((int(s["end_timestep"]) for s in segments), default=0)
    if checkpoint <= recorded_end:
        return 0.0
    recorded = sum(float(s["wall_s"]) for s in segments)
    walls = [0.0]
    if layout.eval_csv.exists():
        with layout.eval_csv.open(newline="") as fh:
            walls += [float(r["wall_s"]) for r in csv.DictReader(fh) if int(r["timesteps"]) <= checkpoint]
    lost = max(walls[-1] - recorded, 0.0)
    _append_train_info(
        layout,
        {
            "start_timestep": recorded_end,
            "end_timestep": checkpoint,
            "wall_s": round(lost, 3),
            "interrupted": True,
            "killed": True,
            "machine": machine(),
            "note": "killed without a clean stop; wall time up to its last evaluation (eval.csv), a lower bound",
        },
    )
    return lost


def previous_wall_s(layout: RunLayout) -> float:
    """Wall time (s) of the earlier segments of a run (0 for a fresh one)."""
    if not layout.train_info.exists():
        return 0.0
    return float(json.loads(layout.train_info.read_text()).get("total_wall_s", 0.0))


def train(config: TrainConfig) -> TrainResult:
    """Train (or resume) one run; write its folder; return what happened. Ctrl-C saves a checkpoint first."""
    layout = config.layout
    checkpoint = None
    if config.resume:
        saved = _resumed_config(config)
        checkpoint = layout.latest_checkpoint(need_replay_buffer=is_off_policy(config.algo))
    else:
        saved = _fresh_config(config)
    if config.torch_threads:
        torch.set_num_threads(config.torch_threads)
    truncate_eval_csv(layout.eval_csv, -1 if checkpoint is None else checkpoint)
    if checkpoint is None:  # a fresh start, possibly over a run that died before its first checkpoint
        layout.train_info.unlink(missing_ok=True)
    else:
        record_lost_segment(layout, checkpoint)
    wall_offset = previous_wall_s(layout)

    venv = _build_env(config, saved, checkpoint)
    eval_env = gym.make(config.env_id, **saved["env_kwargs"])
    try:
        model = _build_model(config, saved, venv, checkpoint)
        if checkpoint is None and config.demos:
            from baselines.rl.demos import prefill_replay_buffer

            saved["demos"] = prefill_replay_buffer(model.replay_buffer, config.demos, env_id=config.env_id)
            layout.config.write_text(json.dumps(saved, indent=2))
        start = model.num_timesteps
        saver = CheckpointSaver(layout, config.checkpoint_freq, save_replay_buffer=is_off_policy(config.algo))
        evaluator = TaskEvalCallback(
            eval_env,
            saved["eval"]["seeds"],
            config.eval_freq,
            layout.eval_csv,
            max_steps=config.eval_max_steps,
            wall_offset=wall_offset,
        )
        callbacks = CallbackList([TqdmProgress(disable=not config.progress), saver, evaluator])
        t0 = time.perf_counter()
        interrupted = False
        try:
            if config.steps > start:
                model.learn(
                    total_timesteps=config.steps - start,
                    callback=callbacks,
                    tb_log_name=config.algo,
                    reset_num_timesteps=checkpoint is None,
                )
        except KeyboardInterrupt:
            interrupted = True
            if saver.model is not None:
                saver.save()
        wall = time.perf_counter() - t0
        if not interrupted:
            model.save(layout.final_model)
            normalizer = model.get_vec_normalize_env()
            if normalizer is not None:
                normalizer.save(str(vecnormalize_path(layout.final_model)))
        result = TrainResult(layout, model.num_timesteps, start, wall, evaluator.eval_wall_s)
        _append_train_info(
            layout,
            {
                "start_timestep": start,
                "end_timestep": model.num_timesteps,
                "wall_s": round(wall, 3),
                "eval_wall_s": round(evaluator.eval_wall_s, 3),
                "env_steps_per_s": round(result.steps_per_s, 2),
                "n_envs": saved["hyperparams"]["n_envs"],
                "vec_env": type(venv.unwrapped).__name__,
                "torch_threads": torch.get_num_threads(),
                "machine": machine(),
                "interrupted": interrupted,
                "finished": datetime.now(timezone.utc).isoformat(timespec="seconds"),
            },
        )
    finally:
        venv.close()
        eval_env.close()
    if interrupted:
        raise KeyboardInterrupt(
            f"interrupted at {model.num_timesteps} steps; checkpoint saved in "
            f"{layout.checkpoint_dir}; continue with resume=True"
        )
    return result
