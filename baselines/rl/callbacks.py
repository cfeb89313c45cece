"""Training callbacks: evaluation on the task seeds, resumable checkpoints, a tqdm progress bar.

The evaluation callback scores the current policy with the same harness and task seeds as the reference
controllers (:func:`baselines.evaluation.run_episode`, :func:`baselines.evaluation.task_seeds`), on its own
env, so training envs and their random streams are untouched. It is a learning curve, not model selection:
no "best model" is kept, since picking one on the task seeds would score it on the data it was picked on.
"""

from __future__ import annotations

import csv
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from tqdm import tqdm

from baselines.evaluation import run_episode
from baselines.rl.agent import AgentPolicy
from baselines.rl.layout import RunLayout
from shapeservo_gym.validation import check_bool, check_int, check_real

#: Columns of ``eval.csv`` (one row per evaluation episode). ``success`` is *reached* (inside the tolerance at
#: some step), ``held`` and ``T_max`` are :func:`shapeservo_gym.metrics.summarize_episode`'s (``T_max``: steps to
#: the first entry, the episode length when never); ``held`` and ``T_max`` are absent from runs logged before
#: they were added, whose training envs all ended at the first success (``T_max`` was then ``steps``).
EVAL_COLUMNS = (
    "timesteps", "wall_s", "task_seed", "success", "held", "T_max", "final_error", "IAE", "steps", "failure",
)


class TaskEvalCallback(BaseCallback):
    """Every ``eval_freq`` env steps (and at the start and end), run the task seeds and log the results.

    Logged (TensorBoard and stdout with ``verbose``): ``eval/success_rate`` (reached), ``eval/held_rate``,
    ``eval/final_error`` (mean final ``||e1||``), ``eval/IAE``, ``eval/episode_steps``; appended to ``csv_path``
    as :data:`EVAL_COLUMNS`. The episodes are those of ``eval_env``: with ``terminate_on_success=False`` (the
    goal-conditioned algorithms' training env) they run the full horizon, so *held* means what it means in the
    report; on the registered env they end at the first success, where *held* is rarely true.

    Args:
        eval_env: an un-vectorised env with the training env's id.
        seeds: the task seeds.
        eval_freq: env steps (summed over the training envs) between evaluations, an int >= 0; 0 disables
            them.
        csv_path: the ``eval.csv`` to append to (created with a header if absent).
        max_steps: cap on each evaluation episode, an int >= 1 (None: the env's own time limit).
        wall_offset: wall time (s, >= 0) of earlier segments of a resumed run, added to the ``wall_s`` column.
        verbose: SB3 verbosity.

    Raises:
        TypeError: if ``eval_freq`` or ``max_steps`` is not an int or ``wall_offset`` not a real number.
        ValueError: if one is out of range.

    """

    def __init__(
        self,
        eval_env: gym.Env,
        seeds: list[int],
        eval_freq: int,
        csv_path: Path,
        max_steps: int | None = None,
        wall_offset: float = 0.0,
        verbose: int = 0,
    ) -> None:
        super().__init__(verbose)
        self.eval_env = eval_env
        self.seeds = list(seeds)
        self.eval_freq = check_int(eval_freq, "eval_freq", low=0)
        self.csv_path = Path(csv_path)
        self.max_steps = None if max_steps is None else check_int(max_steps, "max_steps", low=1)
        self.wall_offset = check_real(wall_offset, "wall_offset", low=0.0)
        self._next_eval = 0
        self._last_eval: int | None = None
        self._t0 = 0.0
        self.eval_wall_s = 0.0  #: wall time spent in evaluation episodes (s)

    def _on_training_start(self) -> None:
        self._t0 = time.perf_counter()
        if not self.eval_freq:
            return
        self._next_eval = (self.num_timesteps // self.eval_freq) * self.eval_freq
        if self.num_timesteps == 0:
            self.evaluate()
        self._advance()

    def _advance(self) -> None:
        while self._next_eval <= self.num_timesteps:
            self._next_eval += self.eval_freq

    def _on_step(self) -> bool:
        if self.eval_freq and self.num_timesteps >= self._next_eval:
            self.evaluate()
            self._advance()
        return True

    def _on_training_end(self) -> None:
        if self.eval_freq and self._last_eval != self.num_timesteps:
            self.evaluate()

    def evaluate(self) -> dict[str, float]:
        """Run every task seed once with the current deterministic policy; log and append to the CSV."""
        t_start = time.perf_counter()
        policy = AgentPolicy(self.model, self.model.get_vec_normalize_env())
        rows = []
        for seed in self.seeds:
            record = run_episode(self.eval_env, policy, seed, policy_name="agent", max_steps=self.max_steps)
            summary = record.summary()
            rows.append(
                {
                    "timesteps": self.num_timesteps,
                    "wall_s": round(self.wall_offset + time.perf_counter() - self._t0, 3),
                    "task_seed": seed,
                    "success": int(record.success),
                    "held": int(record.held),
                    "T_max": int(summary["T_max"]),
                    "final_error": float(summary["final_error"]),
                    "IAE": float(summary["IAE"]),
                    "steps": record.steps,
                    "failure": record.failure or "",
                }
            )
        means = {
            "success_rate": float(np.mean([r["success"] for r in rows])),
            "held_rate": float(np.mean([r["held"] for r in rows])),
            "final_error": float(np.mean([r["final_error"] for r in rows])),
            "IAE": float(np.mean([r["IAE"] for r in rows])),
            "episode_steps": float(np.mean([r["steps"] for r in rows])),
        }
        for key, value in means.items():
            self.logger.record(f"eval/{key}", value)
        self.logger.record("time/total_timesteps", self.num_timesteps, exclude="tensorboard")
        self.logger.dump(self.num_timesteps)
        write_header = not self.csv_path.exists()
        with self.csv_path.open("a", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=EVAL_COLUMNS)
            if write_header:
                writer.writeheader()
            writer.writerows(rows)
        self._last_eval = self.num_timesteps
        self.eval_wall_s += time.perf_counter() - t_start
        return means


def truncate_eval_csv(path: Path, max_timesteps: int) -> None:
    """Drop rows of ``eval.csv`` after ``max_timesteps`` (a resumed run redoes them from its checkpoint).

    ``max_timesteps = -1`` drops every row (a fresh start).

    Raises:
        TypeError: if ``max_timesteps`` is not an int.
    """
    max_timesteps = check_int(max_timesteps, "max_timesteps")
    path = Path(path)
    if not path.exists():
        return
    with path.open(newline="") as fh:
        rows = [r for r in csv.DictReader(fh) if int(r["timesteps"]) <= max_timesteps]
    with path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=EVAL_COLUMNS)
        writer.writeheader()
        writer.writerows(rows)


class CheckpointSaver(BaseCallback):
    """Every ``save_freq`` env steps and at the end: model, VecNormalize statistics and replay buffer.

    Files follow :class:`~baselines.rl.layout.RunLayout`. The replay buffer and statistics are written
    before the model, so a model file marks a complete checkpoint; only the newest replay buffer is kept
    (they are large), older models and statistics stay. :meth:`save` may also be called by hand (on Ctrl-C).

    Args:
        layout: the run folder.
        save_freq: env steps between checkpoints, an int >= 0 (0: only at the end).
        save_replay_buffer: also save the replay buffer (off-policy algorithms).
        verbose: SB3 verbosity; 1 prints each checkpoint's path.

    Raises:
        TypeError: if ``save_freq`` is not an int or ``save_replay_buffer`` not a bool.
        ValueError: if ``save_freq < 0``.
    """

    def __init__(self, layout: RunLayout, save_freq: int, save_replay_buffer: bool, verbose: int = 0) -> None:
        super().__init__(verbose)
        self.layout = layout
        self.save_freq = check_int(save_freq, "save_freq", low=0)
        self.save_replay_buffer = check_bool(save_replay_buffer, "save_replay_buffer")
        self._next_save = 0
        self._last_save: int | None = None

    def _on_training_start(self) -> None:
        self.layout.checkpoint_dir.mkdir(parents=True, exist_ok=True)
        if self.save_freq:
            self._next_save = (self.num_timesteps // self.save_freq + 1) * self.save_freq

    def _on_step(self) -> bool:
        if self.save_freq and self.num_timesteps >= self._next_save:
            self.save()
            while self._next_save <= self.num_timesteps:
                self._next_save += self.save_freq
        return True

    def _on_training_end(self) -> None:
        if self._last_save != self.num_timesteps:
            self.save()

    def save(self) -> Path:
        """Write the checkpoint at the current timestep; return the model path."""
        step = self.num_timesteps
        model_path, norm_path, buffer_path = self.layout.checkpoint(step)
        model_path.parent.mkdir(parents=True, exist_ok=True)
        if self.save_replay_buffer:
            self.model.save_replay_buffer(buffer_path)
        normalizer = self.model.get_vec_normalize_env()
        if normalizer is not None:
            normalizer.save(str(norm_path))
        self.model.save(model_path)
        for old in self.layout.checkpoint_steps():
            old_buffer = self.layout.checkpoint(old)[2]
            if old != step and old_buffer.exists():
                old_buffer.unlink()
        self._last_save = step
        if self.verbose:
            print(f"checkpoint: {model_path}")
        return model_path


class TqdmProgress(BaseCallback):
    """A plain tqdm progress bar over env steps (SB3's ``progress_bar=True`` also needs ``rich``).

    Args:
        disable: hide the bar.

    Raises:
        TypeError: if ``disable`` is not a bool.
    """

    def __init__(self, disable: bool = False) -> None:
        super().__init__()
        self.disable = check_bool(disable, "disable")
        self.bar: tqdm | None = None
        self._seen = 0

    def _on_training_start(self) -> None:
        total = self.locals["total_timesteps"] - self.model.num_timesteps
        self.bar = tqdm(total=total, unit="step", desc="training", disable=self.disable, mininterval=1.0)
        self._seen = self.num_timesteps

    def _on_step(self) -> bool:
        self.bar.update(self.num_timesteps - self._seen)
        self._seen = self.num_timesteps
        return True

    def _on_training_end(self) -> None:
        if self.bar is not None:
            self.bar.close()
