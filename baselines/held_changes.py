"""Which tasks a change fixed and broke: two evaluations' ``metrics.csv`` paired task by task on *held*.

A change of a controller default is judged on the same tasks before and after it. Per group (by default the
condition and the policy) a task is *fixed* when it is held after the change and not before, *broken* the other
way round; tasks in only one of the two runs are left out. The two-sided exact sign test on the changed tasks,
``p = min(1, 2 P[X <= min(fixed, broken)])`` with ``X ~ Binomial(fixed + broken, 1/2)``, says whether the
change moves more tasks one way than chance would. The pooled line also gives the share of the paired tasks that
changed, to be read against the churn of a null change: a change of the pseudo-inverse's damping by 0.1 % changed
4.9 % of 1152 tuning episodes (27 fixed, 29 broken; ``docs/design_notes.md``, "How large the churn is"). Used for the
held-out check of the stall rule (``docs/design_notes.md``):

    git show 564e3df:docs/results/metrics.csv > /tmp/before.csv
    python -m baselines.held_changes /tmp/before.csv docs/results/metrics.csv
"""

from __future__ import annotations

import argparse
import csv
import math
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from baselines.statistics import TASK_KEYS

#: The columns that group the comparison by default (one table row per condition and policy).
GROUP_KEYS = ("condition", "policy")


def sign_test_p(fixed: int, broken: int) -> float:
    """Two-sided exact sign test of ``fixed`` against ``broken`` changed tasks (1.0 when none changed)."""
    if fixed < 0 or broken < 0:
        raise ValueError(f"counts must be >= 0, got fixed={fixed!r}, broken={broken!r}")
    n = fixed + broken
    tail = sum(math.comb(n, i) for i in range(min(fixed, broken) + 1))
    return min(1.0, 2.0 * tail / 2**n)


def _held(value: Any) -> bool:
    if isinstance(value, bool):
        return value
    if value in ("True", "False"):
        return value == "True"
    raise ValueError(f"held must be True or False, got {value!r}")


def _by_task(rows: Iterable[dict[str, Any]], keys: Sequence[str]) -> dict[tuple, bool]:
    out: dict[tuple, bool] = {}
    for row in rows:
        task = tuple(row[k] for k in keys)
        if task in out:
            raise ValueError(f"task {task} appears twice")
        out[task] = _held(row["held"])
    return out


def held_changes(
    before: Iterable[dict[str, Any]], after: Iterable[dict[str, Any]], group_keys: Sequence[str] = GROUP_KEYS
) -> list[dict[str, Any]]:
    """Per group (sorted), on the tasks both runs have: ``n``, held before and after, fixed and broken."""
    keys = (*group_keys, *(k for k in ("policy", *TASK_KEYS) if k not in group_keys))
    a, b = _by_task(before, keys), _by_task(after, keys)
    groups: dict[tuple, dict[str, Any]] = {}
    for task in sorted(set(a) & set(b), key=repr):
        g = groups.setdefault(task[: len(group_keys)], {"n": 0, "held_before": 0, "held_after": 0,
                                                         "fixed": 0, "broken": 0})
        g["n"] += 1
        g["held_before"] += a[task]
        g["held_after"] += b[task]
        g["fixed"] += b[task] and not a[task]
        g["broken"] += a[task] and not b[task]
    return [dict(zip(group_keys, group)) | counts for group, counts in sorted(groups.items(), key=repr)]


def markdown(changes: list[dict[str, Any]], group_keys: Sequence[str] = GROUP_KEYS) -> str:
    """The table of :func:`held_changes` and the pooled sign test."""
    lines = [f"| {' | '.join(group_keys)} | tasks | held before | held after | fixed | broken |",
             "|" + "---|" * (len(group_keys) + 5)]
    for c in changes:
        cells = [str(c[k]) for k in group_keys]
        cells += [str(c["n"]), f"{c['held_before'] / c['n']:.1%}", f"{c['held_after'] / c['n']:.1%}",
                  str(c["fixed"]), str(c["broken"])]
        lines.append("| " + " | ".join(cells) + " |")
    fixed, broken = sum(c["fixed"] for c in changes), sum(c["broken"] for c in changes)
    n = sum(c["n"] for c in changes)
    changed = f" ({fixed + broken} of {n} paired tasks changed, {(fixed + broken) / n:.1%})" if n else ""
    lines += ["", f"Pooled: {fixed} fixed, {broken} broken{changed}, "
                  f"two-sided sign test p = {sign_test_p(fixed, broken):.3g}."]
    return "\n".join(lines)


def _read(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


def main(argv: Sequence[str] | None = None) -> None:
    """``python -m baselines.held_changes BEFORE.csv AFTER.csv [--by COLUMN ...]``: print the table."""
    parser = argparse.ArgumentParser(prog="python -m baselines.held_changes", description=__doc__.split("\n")[0])
    parser.add_argument("before", type=Path, help="metrics.csv of the run before the change")
    parser.add_argument("after", type=Path, help="metrics.csv of the run after it")
    parser.add_argument("--by", nargs="+", default=list(GROUP_KEYS), metavar="COLUMN",
                        help=f"columns to group by (default {' '.join(GROUP_KEYS)})")
    args = parser.parse_args(argv)
    print(markdown(held_changes(_read(args.before), _read(args.after), args.by), args.by))


if __name__ == "__main__":
    main()
