"""Behaviour cloning (BC) on the controllers' Minari datasets: a small torch MLP with SB3's ``predict``.

The ``imitation`` library was the maintained candidate, but its latest release (1.0.1) pins
``gymnasium~=0.29`` and ``stable-baselines3~=2.2.1`` (this project uses gymnasium 1.4 and SB3 2.9), so the
policy is written here.

Model
    The input is the env's Dict observation flattened in the order :data:`OBS_KEYS` (``observation`` 16,
    ``achieved_goal`` 10, ``desired_goal`` 10: 36 numbers, as the env gives them), standardised per
    dimension, ``z = (x - mean) / max(std, STD_FLOOR)``, with the mean and standard deviation of the
    *training* split (the env already scales every entry to about [-1, 1], so the floor only keeps a
    near-constant entry from being blown up). An MLP (``hidden`` ReLU layers, linear output; ``hidden=()``
    is a linear model) maps ``z`` to the 6 normalised actions; :meth:`BCPolicy.predict` clips them to
    [-1, 1].

Training
    The mean squared error ``mean((a_hat - a)^2)`` over the dataset's ``(observation_t, action_t)`` pairs,
    Adam, mini-batches. The episodes (not the steps) are split into training and validation sets, so
    the validation loss measures new episodes; training stops when the validation loss has not improved for
    ``patience`` epochs and the weights of the best epoch are kept. Failed episodes (``infos["failure"] != 0``
    at their last step) are left out unless ``include_failed``. Everything random (the weights, the split, the
    batch order) comes from ``seed``: two fits with the same data and config give the same weights.

Saved as a folder: ``model.pt`` (the torch state dict, normalisation included) and ``config.json``.
"""

from __future__ import annotations

import copy
import json
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from shapeservo_gym.validation import check_bool, check_int, check_real

#: Observation keys, in the order they are concatenated.
OBS_KEYS = ("observation", "achieved_goal", "desired_goal")
#: Lower bound of the per-dimension standard deviation used to standardise the input.
STD_FLOOR = 0.01
#: ``config.json``'s format tag.
FORMAT = "shapeservo-bc-v1"
MODEL_FILE = "model.pt"
CONFIG_FILE = "config.json"


def flatten_observation(observation: Any) -> np.ndarray:
    """The Dict observation as one float32 array ``(..., 36)`` (keys :data:`OBS_KEYS`); an array passes as is.

    Raises:
        TypeError: ``observation`` is neither a dict nor an array.
        ValueError: a key of :data:`OBS_KEYS` is missing.
    """
    if isinstance(observation, dict):
        missing = [k for k in OBS_KEYS if k not in observation]
        if missing:
            raise ValueError(f"observation lacks the key(s) {missing}")
        parts = [np.asarray(observation[k], dtype=np.float32) for k in OBS_KEYS]
        return np.concatenate(parts, axis=-1)
    if isinstance(observation, (np.ndarray, list, tuple)):
        return np.asarray(observation, dtype=np.float32)
    raise TypeError(f"observation must be a dict of arrays or an array, got {type(observation).__name__}")


@dataclass(frozen=True)
class BCConfig:
    """Hyperparameters of a BC fit.

    Args:
        hidden: widths of the hidden ReLU layers (``()``: a linear model).
        learning_rate: Adam's step size.
        batch_size: transitions per gradient step.
        max_epochs: passes over the training split at most.
        patience: epochs without a lower validation loss before stopping.
        val_fraction: share of the episodes held out for validation, in [0, 1) (0: no early stopping).
        weight_decay: Adam's L2 weight decay.
        include_failed: also train on failed episodes.
        seed: seeds the weights, the split and the batch order.

    Raises:
        TypeError, ValueError: a field of the wrong type or out of range (the message names it).
    """

    hidden: tuple[int, ...] = (256, 256)
    learning_rate: float = 1e-3
    batch_size: int = 256
    max_epochs: int = 200
    patience: int = 10
    val_fraction: float = 0.2
    weight_decay: float = 0.0
    include_failed: bool = False
    seed: int = 0

    def __post_init__(self) -> None:
        if not isinstance(self.hidden, (tuple, list)):
            raise TypeError(f"hidden must be a tuple of ints, got {type(self.hidden).__name__} {self.hidden!r}")
        object.__setattr__(self, "hidden", tuple(check_int(h, "hidden", low=1) for h in self.hidden))
        object.__setattr__(self, "learning_rate", check_real(self.learning_rate, "learning_rate", low=0.0,
                                                             low_open=True))
        for name, low in (("batch_size", 1), ("max_epochs", 1), ("patience", 1), ("seed", 0)):
            object.__setattr__(self, name, check_int(getattr(self, name), name, low=low))
        object.__setattr__(self, "val_fraction", check_real(self.val_fraction, "val_fraction", low=0.0, high=1.0,
                                                            high_open=True))
        object.__setattr__(self, "weight_decay", check_real(self.weight_decay, "weight_decay", low=0.0))
        object.__setattr__(self, "include_failed", check_bool(self.include_failed, "include_failed"))

    def to_dict(self) -> dict[str, Any]:
        """Plain types (json)."""
        d = asdict(self)
        d["hidden"] = list(self.hidden)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> BCConfig:
        """Inverse of :meth:`to_dict`."""
        return cls(**{**d, "hidden": tuple(d["hidden"])})


@dataclass
class Demonstrations:
    """Per-episode ``(observation, action)`` arrays: ``obs[i]`` is ``(T_i, D)``, ``actions[i]`` ``(T_i, A)``.

    ``failed[i]`` marks a failed episode; ``sources`` names where they came from (dataset ids).
    """

    obs: list[np.ndarray]
    actions: list[np.ndarray]
    failed: list[bool] = field(default_factory=list)
    sources: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        if len(self.obs) != len(self.actions):
            raise ValueError(f"obs and actions must hold as many episodes, got {len(self.obs)} and "
                             f"{len(self.actions)}")
        if not self.failed:
            self.failed = [False] * len(self.obs)
        for i, (o, a) in enumerate(zip(self.obs, self.actions)):
            if o.ndim != 2 or a.ndim != 2 or len(o) != len(a) or len(o) == 0:
                raise ValueError(f"episode {i}: obs must be (T, D) and actions (T, A) with T >= 1, got "
                                 f"{o.shape} and {a.shape}")

    @property
    def transitions(self) -> int:
        """Steps over all episodes."""
        return int(sum(len(a) for a in self.actions))


def _datasets(datasets: Any) -> list[Any]:
    import minari

    items = [datasets] if isinstance(datasets, str) or not isinstance(datasets, Sequence) else list(datasets)
    if not items:
        raise ValueError("datasets must name at least one dataset")
    return [minari.load_dataset(d) if isinstance(d, str) else d for d in items]


def episode_failed(episode: Any) -> bool:
    """Whether a Minari episode ended on a failure (its last ``infos["failure"]`` is non-zero)."""
    infos = getattr(episode, "infos", None) or {}
    if "failure" in infos:
        return bool(np.asarray(infos["failure"])[-1] != 0)
    return bool(np.asarray(episode.terminations)[-1])


def load_demonstrations(datasets: Any) -> Demonstrations:
    """The ``(observation_t, action_t)`` pairs of every episode of Minari datasets (ids or loaded datasets).

    Each episode gives ``T`` pairs: its observations without the last one, and its ``T`` actions.
    """
    obs, actions, failed, sources = [], [], [], []
    for data in _datasets(datasets):
        for ep in data.iterate_episodes():
            obs.append(flatten_observation({k: ep.observations[k][:-1] for k in OBS_KEYS}))
            actions.append(np.asarray(ep.actions, dtype=np.float32))
            failed.append(episode_failed(ep))
        sources.append(data.spec.dataset_id)
    return Demonstrations(obs, actions, failed, sources)


def split_episodes(n: int, val_fraction: float, seed: int) -> tuple[list[int], list[int]]:
    """Episode indices ``(train, validation)``: a seeded permutation, ``round(val_fraction * n)`` (>= 1 if
    ``val_fraction > 0``) for validation, sorted.

    Raises:
        ValueError: fewer than 2 episodes with ``val_fraction > 0``.
    """
    n = check_int(n, "n", low=1)
    val_fraction = check_real(val_fraction, "val_fraction", low=0.0, high=1.0, high_open=True)
    if val_fraction == 0:
        return list(range(n)), []
    if n < 2:
        raise ValueError(f"val_fraction > 0 needs at least 2 episodes, got {n}")
    n_val = min(max(1, round(val_fraction * n)), n - 1)
    perm = np.random.default_rng(seed).permutation(n)
    return sorted(int(i) for i in perm[n_val:]), sorted(int(i) for i in perm[:n_val])


class _Net(nn.Module):
    def __init__(self, obs_dim: int, act_dim: int, hidden: tuple[int, ...]) -> None:
        super().__init__()
        self.register_buffer("obs_mean", torch.zeros(obs_dim))
        self.register_buffer("obs_std", torch.ones(obs_dim))
        layers: list[nn.Module] = []
        width = obs_dim
        for h in hidden:
            layers += [nn.Linear(width, h), nn.ReLU()]
            width = h
        layers.append(nn.Linear(width, act_dim))
        self.body = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.body((x - self.obs_mean) / self.obs_std)


class BCPolicy:
    """A behaviour-cloned policy: :meth:`fit` on :class:`Demonstrations`, then SB3's :meth:`predict`.

    Args:
        obs_dim: flattened observation size (36 for the registered envs).
        act_dim: action size (6).
        config: the :class:`BCConfig`.
        name: the policy's name in tables.

    Raises:
        TypeError, ValueError: a size that is not an int >= 1, a config that is not a :class:`BCConfig`.
    """

    def __init__(self, obs_dim: int, act_dim: int = 6, config: BCConfig | None = None, name: str = "BC") -> None:
        self.obs_dim = check_int(obs_dim, "obs_dim", low=1)
        self.act_dim = check_int(act_dim, "act_dim", low=1)
        config = BCConfig() if config is None else config
        if not isinstance(config, BCConfig):
            raise TypeError(f"config must be a BCConfig, got {type(config).__name__}")
        self.config = config
        self.name = name
        with torch.random.fork_rng(devices=[]):  # seeded weights, global RNG untouched
            torch.manual_seed(config.seed)
            self.net = _Net(self.obs_dim, self.act_dim, config.hidden)
        self.net.eval()
        self.info: dict[str, Any] = {}

    # ------------------------------------------------------------------------------------------ training
    def fit(self, demos: Demonstrations) -> BCPolicy:
        """Fit on ``demos`` (split by episode; early stopping on the validation MSE); returns ``self``.

        ``self.info`` then holds the per-epoch ``history`` (``train_loss``, ``val_loss``), ``best_epoch``,
        ``best_val_loss``, ``val_zero_loss`` (the validation MSE of the zero action, a reference), the episode
        split, the counts and ``wall_s``.

        Raises:
            TypeError: ``demos`` is not :class:`Demonstrations`.
            ValueError: sizes that do not match the policy, no episode left to train on.
        """
        if not isinstance(demos, Demonstrations):
            raise TypeError(f"demos must be Demonstrations, got {type(demos).__name__}")
        cfg = self.config
        t0 = time.perf_counter()
        keep = [i for i in range(len(demos.obs)) if cfg.include_failed or not demos.failed[i]]
        if not keep:
            raise ValueError("demos has no episode to train on (all failed; set include_failed=True)")
        for i in keep:
            if demos.obs[i].shape[1] != self.obs_dim or demos.actions[i].shape[1] != self.act_dim:
                raise ValueError(f"demos episode {i} has obs {demos.obs[i].shape[1]} / actions "
                                 f"{demos.actions[i].shape[1]} wide, the policy {self.obs_dim} / {self.act_dim}")
        train_pos, val_pos = split_episodes(len(keep), cfg.val_fraction, cfg.seed)
        train_ep, val_ep = [keep[i] for i in train_pos], [keep[i] for i in val_pos]

        def stack(idx: list[int]) -> tuple[torch.Tensor, torch.Tensor]:
            if not idx:
                return torch.zeros(0, self.obs_dim), torch.zeros(0, self.act_dim)
            x = np.concatenate([demos.obs[i] for i in idx]).astype(np.float32)
            y = np.concatenate([demos.actions[i] for i in idx]).astype(np.float32)
            return torch.from_numpy(x), torch.from_numpy(y)

        x_tr, y_tr = stack(train_ep)
        x_va, y_va = stack(val_ep)
        with torch.no_grad():
            self.net.obs_mean.copy_(x_tr.mean(0))
            self.net.obs_std.copy_(x_tr.std(0, unbiased=False).clamp_min(STD_FLOOR))
        history, best, best_epoch = self._epochs(x_tr, y_tr, x_va, y_va)
        self.info = {
            "history": history,
            "best_epoch": best_epoch,
            "best_val_loss": best if len(x_va) else None,
            "val_zero_loss": float(torch.mean(y_va**2)) if len(x_va) else None,  # the MSE of always acting 0
            "epochs": len(history),
            "train_episodes": train_ep,
            "val_episodes": val_ep,
            "skipped_failed": len(demos.obs) - len(keep),
            "train_transitions": int(len(x_tr)),
            "val_transitions": int(len(x_va)),
            "sources": list(demos.sources),
            "wall_s": time.perf_counter() - t0,
        }
        return self

    def _epochs(
        self, x_tr: torch.Tensor, y_tr: torch.Tensor, x_va: torch.Tensor, y_va: torch.Tensor
    ) -> tuple[list[dict[str, float]], float, int]:
        """Adam epochs with early stopping; leaves the best epoch's weights. Returns (history, best, best_epoch)."""
        cfg = self.config
        opt = torch.optim.Adam(self.net.parameters(), lr=cfg.learning_rate, weight_decay=cfg.weight_decay)
        gen = torch.Generator().manual_seed(cfg.seed)
        history, best, best_epoch, best_state = [], float("inf"), 0, None
        n = len(x_tr)
        for epoch in range(1, cfg.max_epochs + 1):
            self.net.train()
            perm, total = torch.randperm(n, generator=gen), 0.0
            for start in range(0, n, cfg.batch_size):
                idx = perm[start:start + cfg.batch_size]
                loss = torch.mean((self.net(x_tr[idx]) - y_tr[idx]) ** 2)
                opt.zero_grad()
                loss.backward()
                opt.step()
                total += loss.item() * len(idx)
            self.net.eval()
            row = {"epoch": epoch, "train_loss": total / n}
            if len(x_va):
                with torch.no_grad():
                    row["val_loss"] = float(torch.mean((self.net(x_va) - y_va) ** 2))
                if row["val_loss"] < best:
                    best, best_epoch, best_state = row["val_loss"], epoch, copy.deepcopy(self.net.state_dict())
            history.append(row)
            if len(x_va) and epoch - best_epoch >= cfg.patience:
                break
        if best_state is None:
            return history, float("nan"), len(history)
        self.net.load_state_dict(best_state)
        return history, best, best_epoch

    # ---------------------------------------------------------------------------------------- inference
    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """Action(s) for one observation dict (``(A,)``) or a batch (``(n, A)``), clipped to [-1, 1], float32.

        Raises:
            ValueError: the flattened observation is not ``obs_dim`` wide.
        """
        x = flatten_observation(observation)
        if x.ndim not in (1, 2) or x.shape[-1] != self.obs_dim:
            raise ValueError(f"observation must flatten to ({self.obs_dim},) or (n, {self.obs_dim}), got {x.shape}")
        with torch.no_grad():
            a = self.net(torch.from_numpy(np.ascontiguousarray(x)).reshape(-1, self.obs_dim)).numpy()
        a = np.clip(a, -1.0, 1.0).astype(np.float32)
        return (a[0] if x.ndim == 1 else a), state

    # ------------------------------------------------------------------------------------------- storage
    def save(self, path: str | Path) -> Path:
        """Write ``model.pt`` and ``config.json`` into the folder ``path``; returns it."""
        path = Path(path)
        path.mkdir(parents=True, exist_ok=True)
        torch.save(self.net.state_dict(), path / MODEL_FILE)
        meta = {"format": FORMAT, "obs_keys": list(OBS_KEYS), "obs_dim": self.obs_dim, "act_dim": self.act_dim,
                "name": self.name, "config": self.config.to_dict(), "info": self.info}
        (path / CONFIG_FILE).write_text(json.dumps(meta, indent=2))
        return path

    @classmethod
    def load(cls, path: str | Path) -> BCPolicy:
        """The policy saved in the folder ``path``.

        Raises:
            FileNotFoundError: no ``config.json`` or ``model.pt`` there.
            ValueError: not a BC policy folder.
        """
        path = Path(path)
        if not (path / CONFIG_FILE).exists() or not (path / MODEL_FILE).exists():
            raise FileNotFoundError(f"path {path} holds no {CONFIG_FILE} and {MODEL_FILE}")
        meta = json.loads((path / CONFIG_FILE).read_text())
        if meta.get("format") != FORMAT:
            raise ValueError(f"path {path}: {CONFIG_FILE} is not a {FORMAT} file")
        policy = cls(meta["obs_dim"], meta["act_dim"], BCConfig.from_dict(meta["config"]), name=meta["name"])
        policy.net.load_state_dict(torch.load(path / MODEL_FILE, weights_only=True))
        policy.net.eval()
        policy.info = meta.get("info", {})
        return policy


def train_bc(datasets: Any, config: BCConfig | None = None, name: str = "BC") -> BCPolicy:
    """Load Minari ``datasets`` (ids or datasets) and fit a :class:`BCPolicy` on them."""
    demos = load_demonstrations(datasets)
    policy = BCPolicy(demos.obs[0].shape[1], demos.actions[0].shape[1], config, name=name)
    return policy.fit(demos)
