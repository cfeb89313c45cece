"""Golden rollouts: a SHA-256 of 100 seeded steps per env id (observations, rewards, contours, state).

The simulation is deterministic bit for bit on one machine, not across CPUs: numpy's SIMD kernels and the
BLAS build it dispatches to round differently on, say, an AVX-512 Xeon and an AVX2 EPYC (the wallet's
rollout differs between the two). So ``golden.json`` keeps one set of digests per machine,
``{"machines": {fingerprint: {env_id: digest}}}``, the fingerprint being the CPU model, the architecture
and numpy's SIMD level (:func:`machine_fingerprint`). A rollout must equal a recorded digest of its id;
one that equals none fails on a machine that is recorded and is skipped on one that is not (its numerics
are unknown: record them with ``--add``).

    python -m tests.envs.golden            # print this machine's fingerprint and digests
    python -m tests.envs.golden --add      # record this machine (numerics unchanged, a new CPU)
    python -m tests.envs.golden --write    # after a deliberate change of numerics, with a version bump of
                                           # the env ids: this machine only, the other machines dropped
"""

from __future__ import annotations

import hashlib
import json
import platform
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np

import shapeservo_gym
from baselines.markdown import cpu_model

GOLDEN_PATH = Path(__file__).with_name("golden.json")


def machine_fingerprint() -> str:
    """``"<CPU model> / <architecture> / numpy <SIMD levels found>"``, e.g. ``"AMD EPYC / x86_64 / numpy X86_V3"``."""
    try:
        from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__

        simd = ",".join(name for name in __cpu_dispatch__ if __cpu_features__.get(name)) or "baseline"
    except ImportError:  # another numpy layout
        simd = "unknown"
    return f"{cpu_model()} / {platform.machine()} / numpy {simd}"


def load_golden() -> dict[str, dict[str, str]]:
    """The recorded digests, ``{fingerprint: {env_id: digest}}``."""
    return json.loads(GOLDEN_PATH.read_text())["machines"]


def golden_verdict(env_id: str, digest: str, machines: dict[str, dict[str, str]], key: str) -> str:
    """``"match"`` if ``digest`` is a recorded digest of ``env_id`` (on any machine), else ``"changed"`` if
    machine ``key`` is recorded (its numerics moved), else ``"unrecorded"`` (a CPU whose numerics are unknown)."""
    if any(recorded.get(env_id) == digest for recorded in machines.values()):
        return "match"
    return "changed" if key in machines else "unrecorded"


def rollout_digest(env_id: str, seed: int = 123, steps: int = 100) -> str:
    """Hash of everything an episode produces, bit for bit."""
    h = hashlib.sha256()
    env = gym.make(env_id)
    obs, info = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        for key in sorted(obs):
            h.update(np.ascontiguousarray(obs[key]).tobytes())
        h.update(np.ascontiguousarray(info["contour"]).tobytes())
        h.update(np.float64(env.unwrapped.contour_distance()).tobytes())  # a per-step info key in v0
        obs, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, 6).astype(np.float32))
        h.update(np.float64(reward).tobytes())
        if terminated or truncated:
            obs, info = env.reset(seed=seed + 1)
    for value in env.unwrapped.get_state()["scene"].values():
        h.update(np.ascontiguousarray(np.asarray(value)).tobytes())
    env.close()
    return h.hexdigest()


def main() -> None:
    key = machine_fingerprint()
    digests = {env_id: rollout_digest(env_id) for env_id in shapeservo_gym.ENV_IDS}
    if "--write" in sys.argv or "--add" in sys.argv:
        machines = {} if "--write" in sys.argv else load_golden()
        machines[key] = digests
        GOLDEN_PATH.write_text(json.dumps({"machines": machines}, indent=2) + "\n")
        print(f"wrote {GOLDEN_PATH} for {key!r}")
    else:
        print(json.dumps({key: digests}, indent=2))


if __name__ == "__main__":
    main()
