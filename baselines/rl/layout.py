"""Where a training run keeps its files: one folder per (algorithm, object, seed).

::

    <out>/<algo>/<Object>/seed<k>/
        config.json                 algorithm, env id, seed, budget, merged hyperparameters
        train.json                  wall time, throughput, machine, one entry per (re)start
        eval.csv                    periodic evaluation on the task seeds: one row per (timestep, task seed)
        final_model.zip             the model after the whole budget
        final_vecnormalize.pkl      its observation-normalisation statistics (when normalised)
        checkpoints/model_<n>_steps.zip, vecnormalize_<n>_steps.pkl, replay_buffer_<n>_steps.pkl
        monitor/<rank>.monitor.csv  SB3 Monitor episode logs of the training envs
        tb/<algo>_1/                TensorBoard event files
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

_CHECKPOINT = re.compile(r"^model_(\d+)_steps\.zip$")


def vecnormalize_path(model_path: Path) -> Path:
    """``.../final_model.zip`` -> ``.../final_vecnormalize.pkl``; ``model_<n>_steps.zip`` likewise."""
    model_path = Path(model_path)
    return model_path.with_name(model_path.name.replace("model", "vecnormalize", 1)).with_suffix(".pkl")


@dataclass(frozen=True)
class RunLayout:
    """The paths of one run folder (nothing is created until a writer asks)."""

    root: Path

    @classmethod
    def of(cls, out: Path, algo: str, object_name: str, seed: int) -> RunLayout:
        """The run folder ``out/algo/object_name/seed<seed>``."""
        return cls(Path(out) / algo / object_name / f"seed{seed}")

    @property
    def config(self) -> Path:
        """``config.json``."""
        return self.root / "config.json"

    @property
    def train_info(self) -> Path:
        """``train.json``."""
        return self.root / "train.json"

    @property
    def eval_csv(self) -> Path:
        """``eval.csv``."""
        return self.root / "eval.csv"

    @property
    def final_model(self) -> Path:
        """``final_model.zip``."""
        return self.root / "final_model.zip"

    @property
    def checkpoint_dir(self) -> Path:
        """``checkpoints/``."""
        return self.root / "checkpoints"

    @property
    def monitor_dir(self) -> Path:
        """``monitor/``."""
        return self.root / "monitor"

    @property
    def tb_dir(self) -> Path:
        """``tb/`` (TensorBoard)."""
        return self.root / "tb"

    def checkpoint(self, step: int) -> tuple[Path, Path, Path]:
        """(model, vecnormalize, replay buffer) paths of the checkpoint at ``step``."""
        d = self.checkpoint_dir
        return (
            d / f"model_{step}_steps.zip",
            d / f"vecnormalize_{step}_steps.pkl",
            d / f"replay_buffer_{step}_steps.pkl",
        )

    def checkpoint_steps(self) -> list[int]:
        """Steps of the saved checkpoint models, ascending."""
        if not self.checkpoint_dir.is_dir():
            return []
        return sorted(int(m.group(1)) for p in self.checkpoint_dir.iterdir() if (m := _CHECKPOINT.match(p.name)))

    def latest_checkpoint(self, need_replay_buffer: bool) -> int | None:
        """The newest complete checkpoint (with its replay buffer if ``need_replay_buffer``), or None."""
        for step in reversed(self.checkpoint_steps()):
            if not need_replay_buffer or self.checkpoint(step)[2].exists():
                return step
        return None


def find_runs(root: Path) -> list[RunLayout]:
    """Every run folder under ``root`` that has a ``config.json``, sorted by path."""
    root = Path(root)
    if not root.is_dir():
        return []
    return [RunLayout(p.parent) for p in sorted(root.glob("*/*/seed*/config.json"))]


#: What :func:`export_finished` copies of a finished run (the rest, checkpoints and TensorBoard logs, stays).
EXPORTED = ("config.json", "train.json", "eval.csv", "final_model.zip", "final_vecnormalize.pkl", "train.log")


def export_finished(src: Path, dst: Path) -> list[RunLayout]:
    """Copy the finished runs under ``src`` (those with a ``final_model.zip``) to ``dst``, without checkpoints.

    Each run keeps its folder (``<algo>/<Object>/seed<k>``) and gets the files of :data:`EXPORTED` that it has
    and its ``monitor/``: enough for ``shapeservo report`` and for loading the final model, a few MB instead of
    the checkpoints' replay buffers. Runs already in ``dst`` are copied again (a file is replaced only if it
    differs). Returns the exported runs' layouts under ``dst``, sorted by path.
    """
    import filecmp
    import shutil

    out = []
    for run in find_runs(src):
        if not run.final_model.exists():
            continue
        target = RunLayout(Path(dst) / run.root.relative_to(Path(src)))
        target.root.mkdir(parents=True, exist_ok=True)
        names = [n for n in EXPORTED if (run.root / n).exists()]
        if run.monitor_dir.is_dir():
            target.monitor_dir.mkdir(exist_ok=True)
            names += [f"monitor/{p.name}" for p in sorted(run.monitor_dir.iterdir()) if p.is_file()]
        for name in names:
            a, b = run.root / name, target.root / name
            if not b.exists() or not filecmp.cmp(a, b, shallow=False):
                shutil.copy2(a, b)
        out.append(target)
    return out
