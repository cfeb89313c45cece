"""The peer environment of the speed benchmark (SPEC section 11), measured in the same run as ours.

The closest peer is gym-pusht (Pymunk + Gymnasium; the PushT task of Diffusion Policy and LeRobot). It pins
Pymunk 6 while this suite needs Pymunk 7, so it lives in a side virtual environment, built once and cached
(:func:`peer_python`), and is timed by :mod:`baselines.peer_worker` in a child process that stays up for the
whole run (:class:`PeerProcess`), so its figures and ours alternate within minutes on the same host.

Cache: ``$SHAPESERVO_PEER_CACHE`` or ``~/.cache/shapeservo-gym/peers``, one folder per peer and version.
Building it needs the package index (PyPI) once; later runs use the cache.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import venv
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym

import shapeservo_gym  # noqa: F401  (registers the ids)
from baselines.benchmarking import FRESH_DRAWS
from baselines.markdown import md_table
from baselines.peer_worker import measure_rate, measure_reset
from shapeservo_gym.validation import check_bool, check_choice, check_int

__all__ = ["PEERS", "PeerProcess", "PeerSpec", "peer_comparison", "peer_markdown", "peer_python"]


@dataclass(frozen=True)
class PeerSpec:
    """A peer env: the pip requirement, the package to import, the id and its ``gym.make`` kwargs."""

    requirement: str
    package: str
    env_id: str
    kwargs: dict[str, Any] = field(default_factory=dict)


#: The peers the benchmark knows, by ``--peer`` name.
PEERS: dict[str, PeerSpec] = {
    "pusht": PeerSpec("gym-pusht==0.1.8", "gym_pusht", "gym_pusht/PushT-v0", {"obs_type": "state"}),
}

_WORKER = Path(__file__).with_name("peer_worker.py")


def _cache_root() -> Path:
    root = os.environ.get("SHAPESERVO_PEER_CACHE")
    return Path(root) if root else Path.home() / ".cache" / "shapeservo-gym" / "peers"


def peer_python(name: str, *, rebuild: bool = False, quiet: bool = True) -> Path:
    """The Python executable of the peer's virtual environment, building it first if it is not cached.

    Args:
        name: a key of :data:`PEERS`.
        rebuild: delete nothing, but reinstall the requirement even if the cache is marked complete.
        quiet: pass ``-q`` to pip.

    Raises:
        RuntimeError: the environment could not be built (pip's output is in the message).
    """
    spec = PEERS[check_choice(name, "peer", tuple(PEERS))]
    check_bool(rebuild, "rebuild")
    folder = _cache_root() / spec.requirement.replace("==", "-")
    python = folder / "bin" / "python"
    marker = folder / ".complete"
    if marker.exists() and python.exists() and not rebuild:
        return python
    venv.EnvBuilder(with_pip=True, clear=not python.exists()).create(folder)
    command = [str(python), "-m", "pip", "install", *(["-q"] if quiet else []), spec.requirement]
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"could not install {spec.requirement} into {folder}:\n{done.stdout}\n{done.stderr}")
    marker.write_text(spec.requirement + "\n")
    return python


class PeerProcess:
    """A running :mod:`baselines.peer_worker` for one peer: ``rate(...)`` and ``reset_ms(...)`` on request.

    Use as a context manager; the child ends on ``close()``. Episodes are truncated at ``max_episode_steps``
    (default 450, this suite's episode length, so that "resets included" compares like with like).
    """

    def __init__(self, name: str, *, max_episode_steps: int = 450, python: Path | None = None) -> None:
        self.spec = PEERS[check_choice(name, "peer", tuple(PEERS))]
        self.name = name
        self.max_episode_steps = check_int(max_episode_steps, "max_episode_steps", low=1)
        exe = python if python is not None else peer_python(name)
        args = [str(exe), str(_WORKER), self.spec.package, self.spec.env_id, json.dumps(self.spec.kwargs)]
        self._proc = subprocess.Popen(
            [*args, str(self.max_episode_steps)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
        )

    def _ask(self, **request: Any) -> dict[str, Any]:
        if self._proc.poll() is not None:
            raise RuntimeError(f"the {self.name} peer worker has exited (code {self._proc.returncode})")
        self._proc.stdin.write(json.dumps(request) + "\n")
        self._proc.stdin.flush()
        line = self._proc.stdout.readline()
        if not line:
            raise RuntimeError(f"the {self.name} peer worker exited without answering {request}")
        reply = json.loads(line)
        if "error" in reply:
            raise RuntimeError(f"{self.name} peer worker: {reply['error']}")
        return reply

    def rate(self, steps: int, include_resets: bool, seed: int = 0) -> float:
        """Env steps per second with random actions (the worker's ``rate`` command)."""
        steps = check_int(steps, "steps", low=1)
        flag = check_bool(include_resets, "include_resets")
        return float(self._ask(cmd="rate", steps=steps, include_resets=flag, seed=seed)["steps_per_s"])

    def reset_ms(self, n: int, seed: int = 0) -> float:
        """Mean milliseconds per seeded reset."""
        return float(self._ask(cmd="reset", n=check_int(n, "n", low=1), seed=seed)["reset_ms"])

    def versions(self) -> dict[str, str]:
        """The peer's package, Gymnasium, Pymunk, NumPy and Python versions."""
        return self._ask(cmd="info")

    def close(self) -> None:
        """Stop the worker; safe to call twice."""
        if self._proc.poll() is None:
            try:
                self._proc.stdin.write(json.dumps({"cmd": "quit"}) + "\n")
                self._proc.stdin.flush()
                self._proc.wait(timeout=10)
            except (OSError, subprocess.TimeoutExpired):
                self._proc.kill()

    def __enter__(self) -> PeerProcess:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def peer_comparison(
    env_ids: list[str],
    peer: str = "pusht",
    *,
    rounds: int = 3,
    steps: int = 1000,
    resets: int = 10,
    python: Path | None = None,
) -> dict[str, Any]:
    """Our ids against the peer, alternated: every figure with the peer's, measured just before it.

    For each round, each id and each of "resets excluded" / "resets included", the peer runs ``steps``
    random-action steps and then our id the same number (:func:`baselines.peer_worker.measure_rate` on both
    sides, episodes truncated at 450 steps on both); the ratio of the pair is one sample. Resets: the mean
    of ``resets`` seeded resets, ours and the peer's, per round. Returned figures are medians over the
    rounds (the ratios are medians of per-pair ratios, not ratios of medians). ``python``: the peer's
    interpreter (default: :func:`peer_python`, which builds the cached environment if needed).

    Returns:
        ``{"peer": {...versions, "env_id"}, "ids": {env_id: {"excl": {...}, "incl": {...}, "reset": {...}}}}``
        where each of ``excl``/``incl`` has ``ours``, ``peer``, ``ratio`` (medians) and ``ratios`` (all), and
        ``reset`` has ``ours_ms``, ``peer_ms`` and ``in_steps`` (our reset in our own steps, resets excluded).
    """
    rounds, steps = check_int(rounds, "rounds", low=1), check_int(steps, "steps", low=1)
    resets = check_int(resets, "resets", low=1)
    envs = {env_id: gym.make(env_id, **FRESH_DRAWS) for env_id in env_ids}  # every reset draws its task
    samples: dict[str, dict[str, list[tuple[float, float]]]] = {e: {"excl": [], "incl": [], "reset": []} for e in envs}
    with PeerProcess(peer, python=python) as proc:
        versions = proc.versions()
        proc.rate(200, False)  # warm-up
        for env in envs.values():
            measure_rate(env, 200, False, 0)
        for r in range(rounds):
            for env_id, env in envs.items():
                for key, include in (("excl", False), ("incl", True)):
                    theirs = proc.rate(steps, include, seed=r)
                    samples[env_id][key].append((measure_rate(env, steps, include, r), theirs))
                theirs = proc.reset_ms(resets, seed=100 * r)
                samples[env_id]["reset"].append((measure_reset(env, resets, 100 * r), theirs))
    for env in envs.values():
        env.close()
    out: dict[str, Any] = {"peer": {"name": peer, "env_id": PEERS[peer].env_id, **versions}, "ids": {}}
    for env_id, s in samples.items():
        row: dict[str, Any] = {}
        for key in ("excl", "incl"):
            ours, theirs = zip(*s[key])
            ratios = [a / b for a, b in s[key]]
            row[key] = {
                "ours": statistics.median(ours),
                "peer": statistics.median(theirs),
                "ratio": statistics.median(ratios),
                "ratios": ratios,
            }
        ours_ms, peer_ms = zip(*s["reset"])
        step_ms = [1e3 / a for a, _ in s["excl"]]
        row["reset"] = {
            "ours_ms": statistics.median(ours_ms),
            "peer_ms": statistics.median(peer_ms),
            "in_steps": statistics.median([m / st for m, st in zip(ours_ms, step_ms)]),
        }
        out["ids"][env_id] = row
    return out


def peer_markdown(result: dict[str, Any]) -> str:
    """The comparison as Markdown: ratios first (ours / peer, > 1 is faster than the peer)."""
    p = result["peer"]
    lines = [
        f"Against the peer {p['env_id']} ({p['name']}: gym-pusht {p.get('gym-pusht', '?')}, Pymunk "
        f"{p.get('pymunk', '?')}, its own virtual environment), measured alternately in this run: each of our "
        "figures is paired with the peer's, measured just before it, both with seeded random actions "
        "(`action_space.sample()`) and episodes truncated at 450 steps (`baselines.peer.peer_comparison`). "
        "Ratios are medians of the pairs' ratios (> 1: faster than the peer); steps/s are medians.",
        "",
    ]
    header = ["env id", "ratio, resets excluded", "ratio, resets included", "steps/s (peer), excluded",
              "steps/s (peer), included", "reset ms (peer)", "one reset, in our steps"]  # fmt: skip
    rows = []
    for env_id, r in result["ids"].items():
        ex, inc, rs = r["excl"], r["incl"], r["reset"]
        rows.append([
            env_id, f"**{ex['ratio']:.2f}x**", f"**{inc['ratio']:.2f}x**", f"{ex['ours']:.0f} ({ex['peer']:.0f})",
            f"{inc['ours']:.0f} ({inc['peer']:.0f})", f"{rs['ours_ms']:.1f} ({rs['peer_ms']:.2f})",
            f"{rs['in_steps']:.0f}",
        ])  # fmt: skip
    return "\n".join([*lines, md_table(header, rows)])


if __name__ == "__main__":  # build the cache: python -m baselines.peer pusht
    print(peer_python(sys.argv[1] if len(sys.argv) > 1 else "pusht", quiet=False))
