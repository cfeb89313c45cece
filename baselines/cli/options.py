"""The options that several jobs share, defined once, and the argument types that give clear errors.

Each ``add_*`` function adds one option to a job's parser; its default and help sentence are the job's (the
jobs differ in what they default to), its flag, type and validation are the same everywhere:

- ``--objects``: object names or full env ids (``ElasticCable`` or ``ShapeServo/ElasticCable-v1``), stored
  as object names; an unknown one is an error that lists the known ones.
- ``--seeds``: a count of task seeds, an integer >= 1.
- ``--out``: the output folder; ``--report``: a Markdown report file.
- ``--workers``: processes, an integer >= 1.
- ``--no-progress``: no progress bar.
- ``--backend {local,ray}`` and ``--address ADDR`` (one group, :func:`add_backend`): where the jobs run, a process
  pool on this machine or Ray (a local Ray, or the cluster at ``--address``); checked by :func:`check_backend`.
"""

from __future__ import annotations

import argparse
import shlex
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import shapeservo_gym
from baselines.jobs import BACKENDS, RAY_EXTRA


def object_name(text: str) -> str:
    """Argument type: an object name or env id -> the object name (an error lists the known names)."""
    try:
        return shapeservo_gym.object_name(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc).removeprefix("env must be an object name or an env id: ")) from None


def int_in(low: int, high: int | None = None) -> Callable[[str], int]:
    """Argument type: an integer in ``[low, high]`` (``high=None``: no upper bound)."""
    what = f">= {low}" if high is None else f"in [{low}, {high}]"

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer {what}, got {text!r}") from None
        if value < low or (high is not None and value > high):
            raise argparse.ArgumentTypeError(f"expected an integer {what}, got {value}")
        return value

    parse.__name__ = f"integer {what}"
    return parse


positive_int = int_in(1)  #: argument type: an integer >= 1
non_negative_int = int_in(0)  #: argument type: an integer >= 0


def positive_float(text: str) -> float:
    """Argument type: a finite number > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}") from None
    if not (value > 0 and value < float("inf")):
        raise argparse.ArgumentTypeError(f"expected a finite number > 0, got {text}")
    return value


#: Most task seeds of a kind (reporting 1000+, tuning 2000+): :func:`baselines.evaluation.task_seeds` caps them.
MAX_SEEDS = 1000

_NAMES = ", ".join(shapeservo_gym.OBJECT_NAMES)


def add_objects(
    parser: argparse.ArgumentParser,
    default: list[str] | None,
    help: str,
    *,
    flags: tuple[str, ...] = ("--objects",),
    nargs: str = "+",
    dest: str | None = None,
) -> None:
    """``--objects NAME [NAME ...]`` (or other ``flags``): object names or ids, stored as object names."""
    kwargs: dict[str, Any] = {"dest": dest} if dest else {}
    parser.add_argument(
        *flags, nargs=nargs, type=object_name, default=default, metavar="OBJECT",
        help=f"{help}; object names or env ids: {_NAMES}", **kwargs,
    )


def add_seeds(
    parser: argparse.ArgumentParser, default: int, help: str, *, flag: str = "--seeds", high: int | None = None
) -> None:
    """``--seeds N``: a number of task or training seeds, ``1 <= N <= high``."""
    parser.add_argument(flag, type=int_in(1, high), default=default, metavar="N", help=f"{help} (default {default})")


def add_out(parser: argparse.ArgumentParser, default: str, help: str) -> None:
    """``--out DIR``: the output folder."""
    parser.add_argument("--out", type=Path, default=Path(default), metavar="DIR", help=f"{help} (default {default})")


def add_report(parser: argparse.ArgumentParser, default: str | None, help: str) -> None:
    """``--report FILE``: a Markdown report."""
    tail = f" (default {default})" if default else " (default: none)"
    parser.add_argument(
        "--report", type=Path, default=Path(default) if default else None, metavar="FILE", help=help + tail
    )


def add_workers(parser: argparse.ArgumentParser, default: int | None, help: str = "processes") -> None:
    """``--workers N``: processes, N >= 1."""
    tail = f" (default {default})" if default else " (default: all cores)"
    parser.add_argument("--workers", type=positive_int, default=default, metavar="N", help=help + tail)


def add_no_progress(parser: argparse.ArgumentParser) -> None:
    """``--no-progress``: no progress bar."""
    parser.add_argument("--no-progress", action="store_true", help="do not show a progress bar")


def add_backend(
    parser: argparse.ArgumentParser, what: str = "jobs", *, workers_flag: str = "--workers",
    ray_unit: str = "one Ray task per job",
) -> None:
    """The group ``--backend {local,ray}`` and ``--address ADDR``: where the ``what`` run (baselines/jobs.py);
    ``ray_unit`` says what Ray runs, one CPU each; a local Ray gets ``workers_flag`` CPUs.
    """
    group = parser.add_argument_group(
        "execution backend", f"where the {what} run: processes on this machine (local) or Ray (docs/ray.md)"
    )
    group.add_argument(
        "--backend", choices=BACKENDS, default="local",
        help=f"local: processes on this machine; ray: {ray_unit}, one CPU each (needs the {RAY_EXTRA!r} extra; "
        f"without --address, a local Ray on this machine with {workers_flag} CPUs) (default local)",
    )
    group.add_argument(
        "--address", default=None, metavar="ADDR",
        help="the Ray cluster to run on: auto, HOST:6379 or ray://HOST:10001 (--backend ray only; default: start "
        "a local Ray)",
    )


def check_backend(args: argparse.Namespace, parser: argparse.ArgumentParser) -> None:
    """Exit with a usage error when ``--address`` is given without ``--backend ray``, or is empty."""
    if args.address is not None and args.backend != "ray":
        parser.error("--address names a Ray cluster: it needs --backend ray")
    if args.address == "":
        parser.error("--address: expected a Ray address (auto, HOST:6379 or ray://HOST:10001), got ''")


def check_no_repeats(parser: argparse.ArgumentParser, lists: dict[str, list | None]) -> None:
    """Exit with a usage error when one of the list options (flag -> its values) names a value twice."""
    for flag, values in lists.items():
        if values is not None and len(set(values)) != len(values):
            parser.error(f"argument {flag}: a value is given twice: {' '.join(map(str, values))}")


@dataclass(frozen=True)
class Invocation:
    """How a job was called: the command prefix (``python scripts/evaluate.py`` or ``shapeservo evaluate``) and
    the arguments after it, so that a job can record the command that reproduces its outputs.
    """

    prefix: tuple[str, ...]
    argv: tuple[str, ...]

    def command(self) -> str:
        """The shell-quoted command line."""
        return shlex.join([*self.prefix, *self.argv])
