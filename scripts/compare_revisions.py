"""Time the same work on two revisions of this repository, alternated in one run, and check they give the same bits.

    python scripts/compare_revisions.py --base 146048f                 # the working tree against commit 146048f
    python scripts/compare_revisions.py --base HEAD~1 --rounds 5 --steps 120

For a change meant to make the code faster without changing a single number: ``--base`` is checked out into a
temporary ``git worktree``; then, ``--rounds`` times, one process per revision runs the workload below (old and new
alternated, so that both see the same hours of a host whose speed drifts). The workload is the main job's costliest
kind of episode: Oracle-J (``refresh=30``), Oracle-FTSMC and FTSMC on every object, ``--steps`` control steps on
reporting seeds 1000 and 1001 of the default goals, the controllers' Jacobian error against the quasi-static
oracle every 150 steps (as ``scripts/evaluate.py``). Each process prints a SHA-256 of every episode's errors,
velocities and Jacobian errors; the script reports the median wall time of each revision, their ratio, and
whether the digests agree (exit status 1 when they do not). Both revisions run in this interpreter's environment,
each with its own checkout first on ``PYTHONPATH``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# The workload, run as ``python -c`` in each checkout: only APIs that both revisions have.
WORKLOAD = """
import hashlib, json, sys, time
import gymnasium as gym
import shapeservo_gym  # noqa: F401  (registers the ids)
from baselines.controllers import CONTROLLERS
from baselines.controllers.oracles import ORACLES
from baselines.evaluation import run_episode
from baselines.suite import ORACLE_KWARGS

steps = int(sys.argv[1])
digest, t0 = hashlib.sha256(), time.perf_counter()
for oid in ["ElasticCable", "LinearSponge", "PlasticFolder", "NHBeam", "ArticulatedWallet", "RigidBox"]:
    env = gym.make(f"ShapeServo/{oid}-v1", terminate_on_success=False)
    for name in ["Oracle-J", "Oracle-FTSMC", "FTSMC"]:
        for seed in (1000, 1001):
            if name in ORACLES:
                policy = ORACLES[name].from_env(env, **ORACLE_KWARGS.get(name, {}))
            else:
                policy = CONTROLLERS[name].from_env(env)
            rec = run_episode(env, policy, seed, policy_name=name, oracle_every=150, max_steps=steps)
            digest.update(rec.errors.tobytes())
            digest.update(rec.velocities.tobytes())
            digest.update(repr(sorted(rec.jacobian_error.items())).encode())
    env.close()
print(json.dumps({"seconds": time.perf_counter() - t0, "digest": digest.hexdigest()}))
"""


def _run(checkout: Path, steps: int) -> dict:
    env = {**os.environ, "PYTHONPATH": str(checkout)}
    out = subprocess.run(
        [sys.executable, "-c", WORKLOAD, str(steps)], cwd=checkout, env=env, check=True, capture_output=True, text=True
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--base", required=True, help="the revision to compare the working tree with")
    parser.add_argument("--rounds", type=int, default=3, help="alternations (default 3)")
    parser.add_argument("--steps", type=int, default=240, help="control steps per episode (default 240)")
    args = parser.parse_args(argv)
    if args.rounds < 1 or args.steps < 1:
        parser.error("--rounds and --steps must be >= 1")
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp) / "base"
        subprocess.run(["git", "worktree", "add", "--detach", "-q", str(base), args.base], cwd=ROOT, check=True)
        try:
            times: dict[str, list[float]] = {"base": [], "work": []}
            digests: dict[str, set[str]] = {"base": set(), "work": set()}
            for r in range(args.rounds):
                for label, checkout in (("base", base), ("work", ROOT)):
                    result = _run(checkout, args.steps)
                    times[label].append(result["seconds"])
                    digests[label].add(result["digest"])
                    print(f"round {r + 1}: {label} {result['seconds']:.2f} s  {result['digest'][:16]}", flush=True)
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(base)], cwd=ROOT, check=False)
    old, new = statistics.median(times["base"]), statistics.median(times["work"])
    same = len(digests["base"] | digests["work"]) == 1
    print(f"median {args.base}: {old:.2f} s, working tree: {new:.2f} s, ratio {old / new:.2f}x")
    print("same bits" if same else "DIFFERENT results: the digests disagree")
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
