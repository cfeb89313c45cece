"""The held-rate misses of issue #11's targets, read over one or more evaluations' ``metrics.csv`` pooled.

The runs' rows are read back and concatenated; they must hold different tasks (a task, its condition, object,
policy and seed, twice is an error), such as the two sets of reporting tasks of the README. Then
:func:`baselines.suite.held_misses_section` reads every (object, policy) cell that misses a held-rate target over
all their tasks: its rate with the 95% Wilson interval, the target's limit oracle on the same tasks and the paired
difference to it (bootstrap 95% CI), and the reading *limit*, *gap resolved* or *cannot separate*. Both reporting
sets, 60 tasks per object and condition:

    python -m baselines.held_misses docs/results/metrics.csv docs/replication/metrics.csv
"""

from __future__ import annotations

import argparse
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from baselines.controllers import CONTROLLERS
from baselines.held_changes import _held, _read
from baselines.suite import held_misses_section
from shapeservo_gym import OBJECT_NAMES

#: What identifies one episode of a run (the rows of ``metrics.csv``).
EPISODE_KEYS = ("condition", "object", "policy", "seed")


def pooled_rows(runs: Iterable[Iterable[dict[str, Any]]]) -> list[dict[str, Any]]:
    """The rows of several runs as one, ``held`` as a bool; ``ValueError`` if an episode is in two runs."""
    rows, seen = [], set()
    for run in runs:
        for row in run:
            key = tuple(str(row[k]) for k in EPISODE_KEYS)
            if key in seen:
                raise ValueError(
                    f"episode {key} (condition, object, policy, seed) appears twice: pool runs of other tasks"
                )
            seen.add(key)
            rows.append({**row, "held": _held(row["held"])})
    return rows


def misses_markdown(rows: list[dict[str, Any]]) -> str:
    """The misses' table and its summary line, for the objects and controllers that ``rows`` have."""
    present = {r["object"] for r in rows}
    names = [n for n in OBJECT_NAMES if n in present]
    policies = {r["policy"] for r in rows}
    controllers = [c for c in CONTROLLERS if c in policies]
    lines = held_misses_section(rows, names, controllers, heading=False)
    return "\n".join(lines) if lines else "No cell misses a held-rate target."


def main(argv: Sequence[str] | None = None) -> None:
    """``python -m baselines.held_misses RUN.csv [RUN.csv ...]``: print the pooled misses."""
    parser = argparse.ArgumentParser(prog="python -m baselines.held_misses", description=__doc__.split("\n")[0])
    parser.add_argument("runs", type=Path, nargs="+", help="metrics.csv of each run (different tasks)")
    args = parser.parse_args(argv)
    rows = pooled_rows(_read(p) for p in args.runs)
    tasks = {(r["condition"], r["object"], r["seed"]) for r in rows}
    print(f"{len(rows)} episodes of {len(args.runs)} runs, {len(tasks)} tasks (condition, object, seed).\n")
    print(misses_markdown(rows))


if __name__ == "__main__":
    main()
